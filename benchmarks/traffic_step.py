"""SUMO's own step rate vs. our per-step work (replay recording, coupled control), same run.

    PYTHONPATH=. python benchmarks/traffic_step.py [--steps 3000]

For urban-delivery and monaco with background traffic (``*-traffic.sumocfg``):
(1) bare libsumo ``simulationStep`` loop, (2) ``run_traffic(mode="replay")``,
(3) ``run_traffic(mode="coupled")``, each for the same number of steps
(``--end``); timed is the step loop only (``TruckRun.loop_wall_s``; the bare loop
also counts vehicles per step). The overhead is (t_mode - t_bare) / t_bare.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = {"urban-delivery": ROOT / "networks/urban-delivery/urban-delivery-traffic.sumocfg",
             "monaco": ROOT / "networks/monaco/monaco-traffic.sumocfg"}


def bare(cfg, end_s):
    import libsumo
    from sumolib import checkBinary

    libsumo.start([checkBinary("sumo"), "-c", str(cfg), "--seed", "42", "--no-step-log", "true",
                   "--no-warnings", "true", "--collision.action", "warn", "--collision.check-junctions",
                   "true", "--duration-log.disable", "true", "--end", str(end_s)])
    veh_steps = 0
    t0 = time.perf_counter()
    try:
        while libsumo.simulation.getTime() < end_s and libsumo.simulation.getMinExpectedNumber() > 0:
            libsumo.simulationStep()
            veh_steps += libsumo.vehicle.getIDCount()
        dt = time.perf_counter() - t0
    finally:
        libsumo.close()
    return dt, veh_steps


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=3000, help="simulated seconds (1 s steps)")
    args = ap.parse_args()
    from sumo_bridge.traffic import run_traffic

    warnings.simplefilter("ignore")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}")
    print(f"{'scenario':16} {'mode':8} {'wall s':>8} {'steps/s':>9} {'veh-steps/s':>12} {'overhead':>9}")
    for name, cfg in SCENARIOS.items():
        run_traffic(cfg, mode="coupled", end_s=20)          # warm up (numba, network cache)
        t_bare, vs = bare(cfg, args.steps)
        print(f"{name:16} {'sumo':8} {t_bare:8.2f} {args.steps / t_bare:9.0f} {vs / t_bare:12.0f} {'-':>9}")
        for mode in ("replay", "coupled"):
            runs = run_traffic(cfg, mode=mode, end_s=args.steps)
            t = next(iter(runs.values())).loop_wall_s        # the step loop only (no set-up)
            print(f"{name:16} {mode:8} {t:8.2f} {args.steps / t:9.0f} {vs / t:12.0f} "
                  f"{100 * (t - t_bare) / t_bare:8.1f}%")


if __name__ == "__main__":
    main()
