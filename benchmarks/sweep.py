"""Batch throughput: configurations per second of a 10,000-configuration BEV sweep.

Run: ``python benchmarks/sweep.py [--configs-only] [--no-dask] [--no-traffic]``
(from the repository root).

Static sweep: ``bev-80t`` on ``networks/intercity-136km`` (136 km, the
mission with its nodes: unloading and the 350 kW charger at 68 km), grid
``drive.pack_count`` 6..15 x ``drive.motor_count`` 3..12 x
``chassis.payload_kg`` 50,000..59,900 (step 100; the route unloads 50 t at 68 km) = 10,000 configurations of
the BEV truck (+ 100 payloads of the scenario's diesel truck, which has no drive),
chunks of 500, through :func:`sumo_bridge.batch.run_batch` with 1 worker (in
process, numba on all cores), 2 worker processes, and a dask
``LocalCluster`` of 2 processes. Times include the Parquet writes and the
summary outputs (CSV, Pareto); planning (scenario loading, case ids) is
reported separately.

Traffic: a ``replay`` batch and a ``coupled`` batch of the small traffic
scenarios (intercity-136km-traffic, urban-delivery-traffic; one
configuration each) with 2 workers: scenarios per minute.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _spec(traffic="none", scenarios=None, grid=None, chunk_size=500):
    from sumo_bridge.batch import parse_spec

    scenarios = scenarios or [str(ROOT / "networks/intercity-136km/intercity-136km.sumocfg")]
    grid = grid or {"drive.pack_count": {"from": 6, "to": 15}, "drive.motor_count": {"from": 3, "to": 12},
                    "chassis.payload_kg": {"from": 50000, "to": 59900, "step": 100}}
    return parse_spec({"name": f"bench-{traffic}", "scenarios": scenarios, "traffic": traffic,
                       "chunk_size": chunk_size, "grid": grid}, ROOT)


def _run(spec, label, tmp, **kw):
    from sumo_bridge.batch import plan_batch, run_batch

    out = Path(tmp) / label
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    plan = plan_batch(spec)
    t_plan = time.perf_counter() - t0
    t0 = time.perf_counter()
    rep = run_batch(spec, out, progress=False, plot=False, **kw)
    total = time.perf_counter() - t0
    return rep, t_plan, total, len(plan.units)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--no-traffic", action="store_true")
    args = ap.parse_args(argv)
    try:
        import distributed  # noqa: F401
        have_dask = not args.no_dask
    except ImportError:
        have_dask = False
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}")
    tmp = tempfile.mkdtemp(prefix="sweep-bench-")
    try:
        # warm-up (numba cache load / compile) in this process
        warm = _spec(grid={"drive.pack_count": [10]})
        _run(warm, "warm", tmp, workers=1)
        spec = _spec()
        print(f"\nstatic sweep: {spec.n_configurations} BEV configurations on intercity-136km "
              "(mission with nodes), chunks of 500")
        print(f"{'executor':<26}{'cases':>8}{'chunks':>8}{'plan s':>9}{'run s':>9}{'total s':>9}"
              f"{'configs/s':>11}{'feasible':>10}{'failed':>8}")
        runs = [("in-process (1 worker)", {"workers": 1}), ("process pool, 2 workers", {"workers": 2})]
        if have_dask:
            runs.append(("dask LocalCluster, 2", {"workers": 2, "dask_local": True}))
        ref = None
        for label, kw in runs:
            rep, t_plan, total, n_units = _run(spec, label.split()[0], tmp, **kw)
            res = rep.results
            feas = 0
            if "feasible" in res:
                feas = int((res["feasible"].fillna(False).astype(bool) & res["error"].isna()).sum())
            print(f"{label:<26}{rep.n_cases:>8}{n_units:>8}{t_plan:>9.2f}{rep.wall_s:>9.2f}{total:>9.2f}"
                  f"{rep.n_computed / rep.wall_s:>11.0f}{feas:>10}{rep.n_failed:>8}")
            frame = res.drop(columns=["unit_id"]).sort_values("case_id").reset_index(drop=True)
            if ref is None:
                ref = frame
            else:
                import pandas as pd

                pd.testing.assert_frame_equal(frame, ref)
        print("(results identical across executors)")
        if not args.no_traffic:
            scen = [str(ROOT / "networks/intercity-136km/intercity-136km-traffic.sumocfg"),
                    str(ROOT / "networks/urban-delivery/urban-delivery-traffic.sumocfg")]
            print("\ntraffic batch: intercity-136km-traffic + urban-delivery-traffic, 1 configuration, "
                  "2 workers")
            print(f"{'mode':<10}{'scenarios':>10}{'cases':>7}{'run s':>8}{'scenarios/min':>15}{'failed':>8}")
            for mode in ("replay", "coupled"):
                tspec = _spec(traffic=mode, scenarios=scen, grid={"drive.pack_count": [13]})
                rep, _, total, n_units = _run(tspec, mode, tmp, workers=2)
                print(f"{mode:<10}{n_units:>10}{rep.n_cases:>7}{rep.wall_s:>8.2f}"
                      f"{60.0 * n_units / rep.wall_s:>15.1f}{rep.n_failed:>8}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
