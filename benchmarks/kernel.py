"""Kernel throughput: evaluations per second on the 136 km intercity route at 10 m.

Run: ``python benchmarks/kernel.py [--repeat N]`` (from the repository root).

For 1, 100 and 1000 configurations of each powertrain kind (payload and
power varied so that no two are alike) it times ``simulate_many`` (one
compiled, parallel call; summaries only) and, in the same run, the floor:
a bare road-load-only numba loop over the same cycle, batched and parallel
in the same way (``kernel.road_load_floor_batch``), and the scalar reference batch
(``kernel.run_batch``, ``run_one`` per vehicle; ``simulate_many`` uses the vectorised
``kernel_batch.run_batch_fast``, bit-identical to it). Also ``simulate`` (one
vehicle with its trace) and, when installed, FASTSim 3 on the same speed
trace (time domain, 1 Hz).
Compilation is excluded (a warm-up call first); the best of ``--repeat``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sumo_bridge.cycle import cycle_from_route  # noqa: E402
from vehicle_model import kernel as K  # noqa: E402
from vehicle_model import load_preset, simulate, simulate_many  # noqa: E402
from vehicle_model.road_load import aero_coefficient_kgpm  # noqa: E402
from vehicle_model.simulate import (  # noqa: E402
    _cycle_arrays,
    _pack_many,
    _run_batch_arrays,
    _summaries,
    _validate_many,
    pack_parameters,
)

ROUTE = ("depot townA_urban townA_rural_exit motorway_M1 valley_road mountain_pass motorway_M2 "
         "townB_rural_entry townB_urban_west service_68km townB_urban_east townB_rural_exit "
         "motorway_M3 hill_road ridge_road motorway_M4 townC_urban destination").split()


def intercity_cycle(step_m=10.0):
    net = ROOT / "networks" / "intercity-136km" / "intercity-136km.net.xml.gz"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return cycle_from_route(net, ROUTE, step_m=step_m, max_speed_mps=80 / 3.6)


def configurations(name, n):
    base = load_preset(name)
    rng = np.random.default_rng(0)
    out = []
    for _ in range(n):
        v = replace(base, chassis=replace(base.chassis,
                                          payload_kg=base.chassis.payload_kg * rng.uniform(0.5, 1.0)))
        if getattr(v, "engine", None) is not None:
            v = replace(v, engine=replace(v.engine, power_max_w=v.engine.power_max_w
                                          * rng.uniform(0.8, 1.2)))
        if getattr(v, "drive", None) is not None:
            v = replace(v, drive=replace(v.drive, pack_count=int(rng.integers(max(1, v.drive.pack_count
                                                                                    - 2),
                                                                                v.drive.pack_count + 3))))
        out.append(v)
    return out


def best(fn, repeat):
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    return min(t)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--sizes", default="1,100,1000")
    args = ap.parse_args(argv)
    sizes = [int(x) for x in args.sizes.split(",")]
    cyc = intercity_cycle()
    step, v_ref, sin_t, cos_t, _ = _cycle_arrays(cyc)
    print(f"# kernel benchmark: {cyc.length_m / 1000:.1f} km route, {cyc.n_points} points at "
          f"{cyc.step_m:.0f} m; {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, numba threads {K.numba_threads()}")
    print(f"{'kind':<16}{'N':>6}{'kernel s':>11}{'eval/s':>11}{'floor eval/s':>14}{'ratio':>8}"
          f"{'run_one-batch eval/s':>22}")
    rows = []
    for name in ("conventional-40t-vecto", "bev-40t", "hybrid-80t"):
        for n in sizes:
            vehicles = configurations(name, n)
            simulate_many(vehicles[:1], cyc)                      # compile / load cache
            t_k = best(lambda vs=vehicles: simulate_many(vs, cyc), args.repeat)
            masses = np.array([v.mass_kg for v in vehicles])
            c = vehicles[0].chassis
            K.road_load_floor_batch(masses[:1], c.rolling_resistance, aero_coefficient_kgpm(c), step,
                                    v_ref, sin_t, cos_t)
            t_f = best(lambda m=masses, c=c: K.road_load_floor_batch(
                m, c.rolling_resistance, aero_coefficient_kgpm(c), step, v_ref, sin_t, cos_t),
                args.repeat)
            # the scalar reference path (kernel.run_batch: run_one per vehicle, prange)
            params = np.stack([pack_parameters(v, None, float(v_ref[0])) for v in vehicles])
            dmass = cyc.mass_delta_profile_kg()
            K.run_batch(params[:1], step, v_ref, sin_t, cos_t, dmass, True)
            t_r = best(lambda p=params, dm=dmass: K.run_batch(p, step, v_ref, sin_t, cos_t, dm, True),
                       args.repeat)
            rows.append((name, n, t_k, n / t_k, n / t_f, t_f / t_k, n / t_r))
            print(f"{name.split('-')[0]:<16}{n:>6}{t_k:>11.4f}{n / t_k:>11.0f}{n / t_f:>14.0f}"
                  f"{t_f / t_k:>8.2f}{n / t_r:>22.0f}")
            if n == max(sizes):
                # where simulate_many's time goes (each part timed alone)
                arrays = _cycle_arrays(cyc)
                v0, socs = float(v_ref[0]), [None] * n
                t_v = best(lambda vs=vehicles, a=arrays: _validate_many(vs, cyc, a[4]), args.repeat)
                t_p = best(lambda vs=vehicles, ss=socs, u=v0: _pack_many(vs, ss, u), args.repeat)
                pk = _pack_many(vehicles, socs, v0)
                t_b = best(lambda p=pk, a=arrays: _run_batch_arrays(p, a), args.repeat)
                raw = _run_batch_arrays(pk, arrays)
                t_s = best(lambda vs=vehicles, r=raw, ss=socs: _summaries(vs, cyc, r, ss), args.repeat)
                print(f"{'':<16}{'':>6}  parts: validate {t_v * 1e3:.1f} ms, pack {t_p * 1e3:.1f} ms, "
                      f"kernel {t_b * 1e3:.1f} ms, summaries {t_s * 1e3:.1f} ms")
    v = load_preset("bev-40t")
    simulate(v, cyc)
    t_one = best(lambda: simulate(v, cyc), args.repeat)
    print(f"simulate() of one bev-40t with its trace: {t_one * 1e3:.1f} ms")
    try:
        import fastsim  # noqa: F401
    except ImportError:
        print("FASTSim: not installed (pip install fastsim to compare)")
    return rows


if __name__ == "__main__":
    main()
