"""Batch throughput: configurations per second of a 10,000-configuration BEV sweep.

Run: ``python benchmarks/sweep.py [--no-dask] [--no-traffic] [--repeat N]``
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

The aim of issue 14 is checked in the same process: one bare
:func:`vehicle_model.simulate_many` pass of the same 10,000 BEV configurations on
the same route (the mission's cycle, no legs, no outputs; best of 3) against the
in-process batch end to end (planning, kernel, outputs; best of ``--repeat``), and
against ``truck-energy batch`` run as a new process (process start and imports
included), both as the ratio to the bare pass (aim: at most 3x).

Traffic: a ``replay`` batch and a ``coupled`` batch of the small traffic
scenarios (intercity-136km-traffic, urban-delivery-traffic; one
configuration each) with 2 workers: scenarios per minute.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import subprocess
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


def _bare_pass(spec, repeat: int = 3) -> tuple[float, int]:
    """Best time of one bare ``simulate_many`` pass of the spec's BEV configurations on its route [s]."""
    from sumo_bridge.batch import apply_config, plan_batch
    from vehicle_model import simulate_many

    units = [u for u in plan_batch(spec).units if u.items and getattr(u.items[0]["vehicle"], "drive", None)]
    vehicles = [apply_config(it["vehicle"], it["config"]) for u in units for it in u.items]
    cycle = units[0].cycle
    simulate_many(vehicles[:10], cycle)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        simulate_many(vehicles, cycle)
        best = min(best, time.perf_counter() - t0)
    return best, len(vehicles)


def _spec_toml(path: Path) -> Path:
    """The static sweep as a spec file for the CLI (the grid of :func:`_spec`)."""
    scenario = ROOT / "networks/intercity-136km/intercity-136km.sumocfg"
    path.write_text(f"""name = "bench-none"
scenarios = ["{scenario}"]
traffic = "none"
chunk_size = 500
[grid]
"drive.pack_count" = {{from = 6, to = 15}}
"drive.motor_count" = {{from = 3, to = 12}}
"chassis.payload_kg" = {{from = 50000, to = 59900, step = 100}}
""")
    return path


def _cli_run(spec_file: Path, out: Path) -> float:
    """Wall time of ``truck-energy batch SPEC --workers 1`` as a new process [s]."""
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-c", "import sys; from sumo_bridge.cli import main; sys.exit(main())", "batch",
           str(spec_file), "-o", str(out), "--workers", "1", "--no-progress", "--no-plot"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
    return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--no-traffic", action="store_true")
    ap.add_argument("--repeat", type=int, default=1, help="in-process runs (the best is reported)")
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
        best_inline = None
        for label, kw in runs:
            for _ in range(max(1, args.repeat) if kw.get("workers") == 1 else 1):
                rep, t_plan, total, n_units = _run(spec, label.split()[0], tmp, **kw)
                if kw.get("workers") == 1:
                    best_inline = total if best_inline is None else min(best_inline, total)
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
        bare, n_bev = _bare_pass(spec)
        cli = min(_cli_run(_spec_toml(Path(tmp) / "bench.toml"), Path(tmp) / "cli") for _ in range(2))
        print(f"\none bare simulate_many pass of the {n_bev} BEV configurations on the route: {bare:.2f} s")
        print(f"in-process batch end to end (best of {max(1, args.repeat)}): {best_inline:.2f} s = "
              f"{best_inline / bare:.1f}x the bare pass (aim: at most 3x)")
        print(f"truck-energy batch --workers 1, a new process (best of 2): {cli:.2f} s = "
              f"{cli / bare:.1f}x the bare pass")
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
