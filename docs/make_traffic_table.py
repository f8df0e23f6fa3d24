"""Regenerate the per-mode results table of docs/traffic.md (run from the repository root).

``python docs/make_traffic_table.py [--check] [--only NAME ...]``: every configuration
of the table (:data:`CONFIGS`, under ``networks/<name>/``) in every mode of the table
(:data:`MODES`: replay with SUMO's driver, replay, coupled) with
``run_traffic(cfg, mode=..., seed=42, driver=...)`` and ``compare_to_none``, one row
per truck, written between the markers :data:`BEGIN` and :data:`END` of
docs/traffic.md (nothing else of the file changes).

``--check`` regenerates in memory, writes nothing and exits 1 with a short summary of
the differing rows (and the largest change of any cell) if the file's table differs.
``--only NAME`` (repeatable; ``monaco``, ``monaco-traffic`` or ``monaco-traffic.sumocfg``)
runs only those configurations and prints their rows to stdout (with ``--check``:
compares them with the file's rows of the same configurations); it never writes.
Progress, one line per configuration and mode, goes to stderr.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DOC = ROOT / "docs" / "traffic.md"
BEGIN = "<!-- make_traffic_table: begin -->"
END = "<!-- make_traffic_table: end -->"
SEED = 42
#: the configurations of the table, in its order (each under networks/<name>/)
CONFIGS = ["monaco.sumocfg", "urban-delivery.sumocfg", "intercity-136km.sumocfg",
           "monaco-traffic.sumocfg", "urban-delivery-traffic.sumocfg",
           "intercity-136km-traffic.sumocfg"]
#: (label in the table, run_traffic mode, run_traffic driver), in the table's order
MODES = [("replay (--driver sumo)", "replay", "sumo"), ("replay", "replay", "model"),
         ("coupled", "coupled", "model")]
HEADER = ("| configuration | truck | mode | energy none → traffic [kWh] | Δ energy | "
          "friction share none → traffic | forced friction [kWh] | Δ time on road | "
          "Δ by cause [kWh]: stop-and-go / forced braking / speed / route / start-end speed / other |\n"
          "|---|---|---|---|---|---|---|---|---|")
CAUSES = ["delta_stop_go_kwh", "delta_forced_braking_kwh", "delta_speed_kwh",
          "delta_route_kwh", "delta_ends_kwh", "delta_other_kwh"]
COLUMNS = HEADER.splitlines()[0].strip("| ").split(" | ")


def config_path(name: str) -> Path:
    """``networks/<name without -traffic>/<name>``."""
    stem = name.removesuffix(".sumocfg")
    return ROOT / "networks" / stem.removesuffix("-traffic") / f"{stem}.sumocfg"


def format_row(cfg_name: str, label: str, r: dict) -> str:
    """One table row from a row of ``compare_to_none`` (the table's number formats)."""
    if r.get("status") != "ok":
        return (f"| {cfg_name} | {r['truck']} | {label} | {r.get('status')}: {r.get('error')} "
                "| | | | | |")
    # Δ time on road: the kernel's time on the realised trajectory against none
    # (time_on_road_*: waits and dwell excluded)
    t_n, t_t = r["time_on_road_none_s"], r["time_on_road_traffic_s"]
    causes = " / ".join(f"{r[k]:+.2f}" for k in CAUSES)
    return (f"| {cfg_name} | {r['truck']} | {label} | "
            f"{r['energy_none_kwh']:.1f} → {r['energy_traffic_kwh']:.1f} | "
            f"{r['energy_delta_pct']:+.1f} % | "
            f"{100 * r['friction_share_none']:.0f} % → {100 * r['friction_share_traffic']:.0f} % | "
            f"{r['friction_forced_kwh']:.2f} | {100 * (t_t - t_n) / t_n:+.1f} % | {causes} |")


def rows_for(cfg_name: str) -> list[str]:
    """The table's rows of one configuration, every mode, trucks in departure order."""
    import warnings

    from sumo_bridge.traffic import compare_to_none, run_traffic

    cfg = config_path(cfg_name)
    out = []
    for label, mode, driver in MODES:
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            runs = run_traffic(cfg, mode=mode, seed=SEED, driver=driver)
            table = compare_to_none(runs)
        rows = table.to_dict("records")
        out += [format_row(cfg_name, label, r) for r in rows]
        bad = [r["truck"] for r in rows if r.get("status") != "ok"]
        print(f"{cfg_name} {label}: {len(rows)} trucks{' (not ok: ' + ', '.join(bad) + ')' if bad else ''}"
              f", {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    return out


def table_region(text: str) -> tuple[int, int]:
    """Start and end offsets of the table between the markers in ``text``."""
    i, j = text.find(BEGIN), text.find(END)
    if i < 0 or j < i:
        raise SystemExit(f"make_traffic_table: error: {DOC}: markers {BEGIN} / {END} not found")
    return i + len(BEGIN), j


def _key(row: str) -> tuple[str, str, str]:
    cells = row.strip("| ").split(" | ")
    return cells[0], cells[1], cells[2]


def _numbers(cell: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+(?:\.\d+)?", cell.replace("--driver", ""))]


def compare(old_rows: list[str], new_rows: list[str]) -> list[str]:
    """Summary lines of the differences (empty if none): rows changed, largest change of a cell."""
    old = {_key(r): r for r in old_rows}
    new = {_key(r): r for r in new_rows}
    lines = [f"row missing: {' | '.join(k)}" for k in old if k not in new]
    lines += [f"row added: {' | '.join(k)}" for k in new if k not in old]
    changed, worst = 0, None            # worst: (|Δ|, column, key, old cell, new cell)
    for k in new:
        if k not in old or old[k] == new[k]:
            continue
        changed += 1
        oc, nc = old[k].strip("| ").split(" | "), new[k].strip("| ").split(" | ")
        for col, a, b in zip(COLUMNS, oc, nc, strict=False):
            if a == b:
                continue
            na, nb = _numbers(a), _numbers(b)
            d = (max(abs(x - y) for x, y in zip(na, nb, strict=True))
                 if na and len(na) == len(nb)
                 else math.inf)
            if worst is None or d > worst[0]:
                worst = (d, col, k, a, b)
    if changed:
        lines.append(f"{changed} of {len(new)} rows differ")
        d, col, k, a, b = worst
        lines.append(f"largest change: {' | '.join(k)}, column '{col}': {a} -> {b}")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="regenerate in memory; exit 1 if docs/traffic.md's table differs")
    ap.add_argument("--only", action="append", metavar="NAME",
                    help="only this configuration (repeatable); prints, never writes")
    args = ap.parse_args(argv)

    configs = CONFIGS
    if args.only:
        wanted = {n.removesuffix(".sumocfg") for n in args.only}
        configs = [c for c in CONFIGS if c.removesuffix(".sumocfg") in wanted]
        unknown = wanted - {c.removesuffix(".sumocfg") for c in configs}
        if unknown:
            ap.error(f"--only: not a configuration of the table: {', '.join(sorted(unknown))} "
                     f"(one of {', '.join(CONFIGS)})")
    t0 = time.perf_counter()
    rows = [row for c in configs for row in rows_for(c)]
    print(f"{len(rows)} rows in {time.perf_counter() - t0:.0f} s", file=sys.stderr)

    text = DOC.read_text(encoding="utf-8")
    a, b = table_region(text)
    old_rows = [ln for ln in text[a:b].splitlines() if ln.startswith("| ") and "|---" not in ln
                and not ln.startswith("| configuration |")]
    if args.only:
        old_rows = [r for r in old_rows if _key(r)[0] in configs]
    diff = compare(old_rows, rows)
    for line in diff:
        print(line, file=sys.stderr)
    if args.check:
        return 1 if diff else 0
    if args.only:
        print("\n".join(rows))
        return 0
    new = text[:a] + "\n" + HEADER + "\n" + "\n".join(rows) + "\n" + text[b:]
    if new != text:
        DOC.write_text(new, encoding="utf-8")
        print(f"wrote {DOC.relative_to(ROOT)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
