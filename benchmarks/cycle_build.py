"""Time to build an operating cycle from a SUMO route: read network + walk + resample.

Run: ``PYTHONPATH=. python benchmarks/cycle_build.py [--repeat N]``

Prints a table: network read (cold, first read in the process), route walk
(``route_polyline``), resampling (``cycle_from_polyline``) and the total, for
the shipped scenarios that exist (intercity 136 km, VECTO long haul, the
Monaco truck routes). Walk and resample are the best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sumo_bridge.cycle import cycle_from_polyline  # noqa: E402
from sumo_bridge.network import (  # noqa: E402
    clear_network_cache,
    load_network,
    read_vehicle_routes,
    route_polyline,
)


def _scenarios():
    nets = ROOT / "networks"
    for name, net, rou, add in [
        ("intercity-136km", "intercity-136km/intercity-136km.net.xml.gz",
         "intercity-136km/intercity-136km.rou.xml", "intercity-136km/intercity-136km.add.xml"),
        ("vecto-longhaul", "vecto-longhaul/vecto-longhaul.net.xml.gz",
         "vecto-longhaul/vecto-longhaul.rou.xml", None),
        ("monaco", "monaco/monaco.net.xml.gz", "monaco/monaco-trucks.rou.xml", None),
    ]:
        if (nets / net).exists() and (nets / rou).exists():
            adds = [nets / add] if add and (nets / add).exists() else []
            yield name, nets / net, nets / rou, adds


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    rows = []
    for name, net_path, rou, adds in _scenarios():
        clear_network_cache()
        t0 = time.perf_counter()
        net = load_network(net_path)
        t_read = time.perf_counter() - t0
        vehicles = read_vehicle_routes(rou, adds)
        picks = vehicles[:1] if name != "monaco" else vehicles[:3]
        for veh in picks:
            best_walk = best_res = float("inf")
            for _ in range(args.repeat):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    t1 = time.perf_counter()
                    pl = route_polyline(net, veh.edges)
                    t2 = time.perf_counter()
                    cyc = cycle_from_polyline(pl, stops=veh.stops)
                    t3 = time.perf_counter()
                best_walk = min(best_walk, t2 - t1)
                best_res = min(best_res, t3 - t2)
            rows.append((name, veh.id, cyc.length_m / 1000, len(pl.edges), len(pl.spans),
                         cyc.n_points, t_read, best_walk, best_res,
                         t_read + best_walk + best_res))
    head = ("scenario", "vehicle", "km", "edges", "lanes", "points", "read_s", "walk_s",
            "resample_s", "total_s")
    print(f"{head[0]:<16} {head[1]:<18} {head[2]:>7} {head[3]:>6} {head[4]:>6} {head[5]:>7} "
          f"{head[6]:>7} {head[7]:>7} {head[8]:>10} {head[9]:>8}")
    for r in rows:
        print(f"{r[0]:<16} {r[1][:18]:<18} {r[2]:7.2f} {r[3]:6d} {r[4]:6d} {r[5]:7d} "
              f"{r[6]:7.3f} {r[7]:7.4f} {r[8]:10.4f} {r[9]:8.3f}")
    if not rows:
        print("no shipped scenarios found under networks/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
