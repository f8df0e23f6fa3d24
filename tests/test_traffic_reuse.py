"""The CLI simulates each traffic cycle once (issue 13, cost at scale): the comparison's traffic
mission is the truck's evaluation, reused only when the cycle, vehicle and start SoC are the same."""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import pytest

from sumo_bridge.scenario import evaluate_scenario, load_scenario
from sumo_bridge.scenario_cli import _evaluate
from sumo_bridge.traffic import compare_to_none, run_traffic

URBAN = Path(__file__).resolve().parents[1] / "networks" / "urban-delivery" / "urban-delivery-traffic.sumocfg"


@pytest.fixture(scope="module")
def replayed():
    """The urban-delivery scenario replayed, its trucks on their traffic cycles (as the CLI does)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = load_scenario(URBAN)
        runs = run_traffic(scenario=scn, mode="replay", seed=7)
        table = compare_to_none(runs)
    trucks = tuple(replace(c, cycle=runs[c.id].cycle) if runs[c.id].ok else c for c in scn.trucks)
    return replace(scn, trucks=trucks), runs, table


def _summary(ev):
    return ev.result.to_dict()


def test_the_comparison_keeps_the_traffic_mission_it_tabulated(replayed):
    _scn, runs, table = replayed
    for vid, run in runs.items():
        assert run.ok, run.error
        m = run.mission_traffic
        assert m is not None and m.cycle is run.cycle and m.vehicle is run.vehicle and m.trace is None
        row = table.set_index("truck").loc[vid]
        assert m.to_dict()["trip_time_s"] == row["trip_time_traffic_s"]


def test_reused_missions_equal_a_fresh_evaluation(replayed):
    scn, runs, _table = replayed
    missions = {k: r.mission_traffic for k, r in runs.items()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fresh = evaluate_scenario(scn, trace=False)
        reused = _evaluate(scn, None, False, missions)
    assert [ev.id for ev in reused] == [ev.id for ev in fresh]
    for a, b in zip(reused, fresh, strict=True):
        assert a.result is missions[a.id]                 # not simulated a second time
        assert _summary(a) == _summary(b)


def test_other_inputs_are_evaluated_again(replayed):
    """Another start SoC (``--soc-initial``) or a trace the comparison did not build: no reuse."""
    scn, runs, _table = replayed
    missions = {k: r.mission_traffic for k, r in runs.items()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        other_soc = _evaluate(scn, 0.55, False, missions)
        fresh_soc = evaluate_scenario(scn, soc_initial=0.55, trace=False)
        traced = _evaluate(scn, None, True, missions)
    assert all(c.soc_initial != 0.55 for c in scn.trucks)
    for a, b in zip(other_soc, fresh_soc, strict=True):
        assert a.result is not missions[a.id]
        assert _summary(a) == _summary(b)
    for ev in traced:
        assert ev.result is not missions[ev.id] and ev.result.trace is not None
