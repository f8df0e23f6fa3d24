"""Shared builders for tests (plain functions, no fixtures magic)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from vehicle_model import OperatingCycle, load_preset

ROOT = Path(__file__).resolve().parents[1]
VECTO = ROOT / "vehicle_model" / "data" / "vecto"


def constant_cycle(speed_mps=20.0, length_m=10_000.0, grade=0.0, step_m=10.0):
    """Constant reference speed on a constant grade, no anticipation, no stops."""
    n = int(round(length_m / step_m)) + 1
    d = np.arange(n) * step_m
    return OperatingCycle.from_arrays(d, np.full(n, speed_mps), np.full(n, grade),
                                      step_m=None, anticipate=False, name="constant")


def climb_cycle(speed_mps=22.22, flat_m=3000.0, climb_m=5000.0, grade=0.06, after_m=6000.0,
                step_m=10.0):
    """Flat, a long constant climb, flat again; v_ref constant (starts moving)."""
    length = flat_m + climb_m + after_m
    n = int(round(length / step_m)) + 1
    d = np.arange(n) * step_m
    g = np.where((d >= flat_m) & (d < flat_m + climb_m), grade, 0.0)
    return OperatingCycle.from_arrays(d, np.full(n, speed_mps), g, step_m=None, anticipate=False,
                                      name="climb")


def vecto_cycle(name, step_m=10.0):
    return OperatingCycle.from_vdri(VECTO / f"{name}.vdri", step_m=step_m)


def with_chassis(vehicle, **kw):
    return replace(vehicle, chassis=replace(vehicle.chassis, **kw))


def preset(name):
    return load_preset(name)
