"""Traffic modes at scale: ``truck-energy evaluate --traffic replay|coupled`` against a plain ``sumo`` run.

    PYTHONPATH=. python benchmarks/traffic_scale.py [--cars 3000] [--trucks 300] [--grid 10] [--dir DIR]
        [--repeat N] [--against TREE]

A generated scenario: ``netgenerate --grid`` (``--grid`` x ``--grid`` junctions,
200 m apart, two lanes, traffic lights), SUMO's own ``randomTrips.py`` for
``--cars`` passenger cars and ``--trucks`` trucks (half ``conventional-40t-vecto``,
half ``bev-40t``, routed by ``duarouter``) departing over one hour. Timed end to
end in fresh processes, whole commands included (network read, cycles, SUMO, the
comparison with ``none``, the tables):

* ``sumo -c grid.sumocfg --end T`` (plain SUMO, the same configuration, to the
  end time ``T`` the traffic run reached: it stops when the last truck is done);
* ``truck-energy evaluate -c grid.sumocfg --traffic none | replay | coupled``.

The ratios replay / sumo and coupled / sumo are the issue-13 targets (<= 1.2, <= 1.5).
``--repeat N`` times each command N times in interleaved rounds (the best counts);
``--against TREE`` (another checkout, e.g. ``git archive <commit> | tar -x -C TREE``)
times its ``truck-energy`` commands in the same rounds, for a before/after on a shared
machine. The load average is printed before and after (other processes share the cores).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

VTYPES = """<routes>
    <vType id="truck_diesel" vClass="truck" sigma="0" speedDev="0" length="16.5" maxSpeed="25" accel="1.0"
           decel="3.0" emergencyDecel="7.0" minGap="2.5">
        <param key="truck_energy.vehicle" value="conventional-40t-vecto"/>
    </vType>
    <vType id="truck_bev" vClass="truck" sigma="0" speedDev="0" length="16.5" maxSpeed="25" accel="1.0"
           decel="3.0" emergencyDecel="7.0" minGap="2.5">
        <param key="truck_energy.vehicle" value="bev-40t"/>
        <param key="truck_energy.soc_initial" value="0.8"/>
    </vType>
</routes>
"""


def _tools_dir() -> Path:
    import sumo

    return Path(sumo.__file__).resolve().parent / "tools"


def _run(cmd, cwd, **kw):
    res = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, **kw)
    if res.returncode not in (0, 1):
        sys.exit(f"failed ({res.returncode}): {' '.join(map(str, cmd))}\n{res.stderr[-2000:]}")
    return res


def build(folder: Path, grid: int, cars: int, trucks: int, hours: float = 1.0) -> Path:
    """Write ``grid.net.xml``, the demand and ``grid.sumocfg`` into ``folder``; returns the config."""
    from sumolib import checkBinary

    folder.mkdir(parents=True, exist_ok=True)
    net = folder / "grid.net.xml"
    _run([checkBinary("netgenerate"), "--grid", "--grid.number", grid, "--grid.length", 200,
          "--default.lanenumber", 2, "--default.speed", 13.89, "--tls.guess", "true", "--no-turnarounds",
          "true", "-o", net], folder)
    end = 3600.0 * hours
    rt = _tools_dir() / "randomTrips.py"
    _run([sys.executable, rt, "-n", net, "-o", folder / "cars.trips.xml", "-r", folder / "cars.rou.xml",
          "--seed", 1, "-b", 0, "-e", end, "-p", end / cars, "--prefix", "car", "--fringe-factor", 5,
          "--min-distance", 600, "--validate"], folder)
    (folder / "truck_types.add.xml").write_text(VTYPES)
    files = []
    for i, kind in enumerate(("diesel", "bev")):
        n = trucks // 2 + (trucks % 2 if i == 0 else 0)
        trips = folder / f"trucks_{kind}.trips.xml"
        _run([sys.executable, rt, "-n", net, "-o", trips, "--seed", 2 + i, "-b", 0, "-e", end, "-p", end / n,
              "--prefix", f"{kind}_", "--fringe-factor", 5, "--min-distance", 1000, "--vclass", "truck",
              "--trip-attributes", f'type="truck_{kind}" departSpeed="0"'], folder)
        rou = folder / f"trucks_{kind}.rou.xml"
        _run([checkBinary("duarouter"), "-n", net, "--route-files", trips, "--additional-files",
              folder / "truck_types.add.xml" if i == 0 else _only_type(folder, kind), "-o", rou,
              "--ignore-errors", "--no-step-log", "--no-warnings"], folder)
        files.append(rou.name)
    cfg = folder / "grid.sumocfg"
    cfg.write_text(f"""<configuration>
    <input>
        <net-file value="{net.name}"/>
        <route-files value="cars.rou.xml,{','.join(files)}"/>
    </input>
    <time><begin value="0"/><end value="{end + 1800:g}"/></time>
    <random_number><seed value="42"/></random_number>
</configuration>
""")
    return cfg


def _only_type(folder: Path, kind: str) -> Path:
    """A vType file with the one truck type (duarouter copies every vType it reads into its output)."""
    text = VTYPES
    keep = re.search(rf'<vType id="truck_{kind}".*?</vType>', text, re.S).group(0)
    path = folder / f"type_{kind}.add.xml"
    path.write_text(f"<routes>\n    {keep}\n</routes>\n")
    return path


def _wall(cmd, cwd, env=None) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    res = _run(cmd, cwd, env=env)
    return time.perf_counter() - t0, res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=int, default=10)
    ap.add_argument("--cars", type=int, default=3000)
    ap.add_argument("--trucks", type=int, default=300)
    ap.add_argument("--dir", default=None, help="scenario folder (default: a temporary one)")
    ap.add_argument("--repeat", type=int, default=1, help="timed rounds of each command (the best counts)")
    ap.add_argument("--against", default=None, help="another checkout whose truck-energy is timed alongside")
    args = ap.parse_args()
    from sumolib import checkBinary

    folder = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix="traffic-scale-"))
    cfg = build(folder, args.grid, args.cars, args.trucks)
    trees = {"": ROOT}
    if args.against is not None:
        trees = {" (this)": ROOT, " (against)": Path(args.against).resolve()}
    envs = {k: dict(os.environ, PYTHONPATH=str(t) + os.pathsep + os.environ.get("PYTHONPATH", ""))
            for k, t in trees.items()}
    te = [sys.executable, "-m", "sumo_bridge.cli", "evaluate", "-c", cfg.name, "--json"]
    for env in envs.values():      # warm up (numba caches, the network cache)
        _run([*te, "--traffic", "coupled", "--sumo-args", "--end 300"], folder, env=env)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}; scenario {folder} ({args.grid}x{args.grid} grid, "
          f"{args.cars} cars, {args.trucks} trucks); load average {_load()}")
    times, ends = {}, {}
    for _ in range(args.repeat):                       # interleaved rounds: the load hits all alike
        for mode in ("none", "replay", "coupled"):
            for tag, env in envs.items():
                t, res = _wall([*te, "--traffic", mode], folder, env=env)
                times[mode, tag] = min(t, times.get((mode, tag), t))
                if mode != "none":
                    ends[mode] = _end_time(res.stdout)
        for mode in ("replay", "coupled"):
            t, _res = _wall([checkBinary("sumo"), "-c", cfg.name, "--end", f"{ends[mode]:g}", "--no-step-log",
                             "true", "--duration-log.disable", "true"], folder)
            times[mode, "sumo"] = min(t, times.get((mode, "sumo"), t))
    print(f"{'run':40} {'end s':>7} {'wall s':>8} {'ratio':>6}")
    for tag in envs:
        print(f"{'truck-energy --traffic none' + tag:40} {'-':>7} {times['none', tag]:8.2f} {'-':>6}")
    for mode in ("replay", "coupled"):
        t_sumo = times[mode, "sumo"]
        print(f"{'sumo -c (same end)':40} {ends[mode]:7.0f} {t_sumo:8.2f} {'1.00':>6}")
        for tag in envs:
            t_mode = times[mode, tag]
            print(f"{'truck-energy --traffic ' + mode + tag:40} {ends[mode]:7.0f} {t_mode:8.2f} "
                  f"{t_mode / t_sumo:6.2f}")
    print(f"load average {_load()}")


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "-"


def _end_time(stdout: str) -> float:
    """The simulation time a traffic run reached: the last evaluated truck's arrival [s] (the run
    stops there when the configuration writes no outputs)."""
    import json

    doc = json.loads(stdout)
    depart = {t["truck"]: t.get("depart_s") or 0.0 for t in doc["trucks"]}
    ends = [depart[r["truck"]] + r["sumo_trip_time_s"] for r in doc["traffic_comparison"]
            if r.get("sumo_trip_time_s") is not None]
    return float(max(ends))


if __name__ == "__main__":
    main()
