"""``truck-energy evaluate -c SCENARIO.sumocfg`` (or ``-n NET -r ROUTES [-a ADDS]``).

Prints one table row per truck (:func:`sumo_bridge.reports.format_table`) and
below it the mission nodes of every truck; ``--json`` prints the per-truck
summaries instead. ``-o OUTDIR`` writes ``summary.csv``, ``nodes.csv`` and
``traces/<truck>.parquet``; ``--plot [DIR]`` one PNG per truck (into DIR, else
OUTDIR, else the current directory). The formats are in docs/formats.md.

Exit status: 0 when every truck was evaluated (an infeasible mission is a
result, not an error); 1 when a truck failed (one line
``truck-energy: error: <truck>: <message>`` each on stderr, the others are
reported); 2 for a bad scenario (raised as :class:`InputError`, printed by
:func:`sumo_bridge.cli.main`).
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

import pandas as pd

from sumo_bridge.scenario import TruckEvaluation, evaluate_scenario, load_scenario
from vehicle_model.errors import InputError

__all__ = ["run_scenario_evaluate", "summary_row", "summary_frame", "nodes_frame", "format_nodes",
           "truck_summary"]


def _split(value) -> list[str]:
    if not value:
        return []
    if isinstance(value, (list, tuple)):
        value = ",".join(value)
    return [v.strip() for v in value.split(",") if v.strip()]


def _safe_name(truck: str) -> str:
    """A file name for a SUMO vehicle id (ids may contain ``/``, ``:``, ``#`` ...)."""
    return re.sub(r"[^A-Za-z0-9._+-]", "_", truck) or "truck"


def truck_summary(ev: TruckEvaluation) -> dict:
    """The JSON summary of one truck: ``truck``, ``vtype``, ``depart_s`` and the mission summary.

    A failed truck has ``truck``, ``vtype``, ``vehicle`` (when known) and ``error``.
    """
    c = ev.case
    head = {"truck": c.id, "vtype": c.vtype, "depart_s": c.depart_s}
    if not ev.ok:
        if c.vehicle is not None:
            head["vehicle"] = c.vehicle.name
        head["error"] = ev.error
        return head
    return {**head, **ev.result.summary}


def summary_row(ev: TruckEvaluation) -> dict:
    """One flat row of ``summary.csv``: scalars only, energy terms as ``energy_<term>_j``."""
    s = truck_summary(ev)
    row = {k: v for k, v in s.items() if k not in ("nodes", "energy_breakdown_j")}
    for term, value in (s.get("energy_breakdown_j") or {}).items():
        row[f"energy_{term}_j"] = value
    row.setdefault("error", None)
    return row


def summary_frame(evaluations) -> pd.DataFrame:
    """``summary.csv`` as a DataFrame (one row per truck).

    Columns: ``truck, vtype, depart_s, vehicle, kind, error`` first, then the
    mission summary fields (union over the trucks), the ``energy_<term>_j``
    columns last.
    """
    df = pd.DataFrame([summary_row(ev) for ev in evaluations])
    head = [c for c in ("truck", "vtype", "depart_s", "vehicle", "kind", "error") if c in df.columns]
    energy = [c for c in df.columns if c.startswith("energy_") and c.endswith("_j")]
    rest = [c for c in df.columns if c not in head and c not in energy]
    return df[head + rest + energy]


def nodes_frame(evaluations) -> pd.DataFrame:
    """``nodes.csv`` as a DataFrame: a ``truck`` column and the mission node fields."""
    rows = []
    for ev in evaluations:
        if ev.ok:
            rows.extend({"truck": ev.id, **n} for n in ev.result.summary["nodes"])
    cols = ["truck", "id", "distance_m", "arrival_time_s", "soc_arrival", "charger_power_kw",
            "charging_time_s", "dwell_time_s", "departure_time_s", "soc_departure", "mass_delta_kg",
            "mass_kg"]
    return pd.DataFrame(rows, columns=cols if not rows else None)


def _clock(seconds) -> str:
    h, rem = divmod(int(round(float(seconds))), 3600)
    m, s = divmod(rem, 60)
    return f"{h:d}:{m:02d}:{s:02d}"


def _pct(v) -> str:
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.1f}"


def format_nodes(ev: TruckEvaluation) -> str:
    """The nodes of one truck as a small fixed-width table.

    Columns: node id, position [km], arrival time [h:mm:ss after departure],
    SoC at arrival and departure [%], charging time [min], dwell time [min],
    mass after the node [t].
    """
    s = ev.result.summary
    head = f"nodes of {ev.id} ({s.get('vehicle')})"
    nodes = s["nodes"]
    if not nodes:
        return f"{head}: none"
    heads = ["node", "km", "arrival", "SoC arr %", "SoC dep %", "charge min", "dwell min", "mass t"]
    rows = [[n["id"], f"{n['distance_m'] / 1000:.2f}", _clock(n["arrival_time_s"]),
             _pct(n["soc_arrival"]), _pct(n["soc_departure"]), f"{n['charging_time_s'] / 60:.1f}",
             f"{n['dwell_time_s'] / 60:.1f}", f"{n['mass_kg'] / 1000:.2f}"] for n in nodes]
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(heads)]

    def line(cells):
        return "  " + "  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                                for i, (c, w) in enumerate(zip(cells, widths, strict=True))).rstrip()

    return "\n".join([head, line(heads), "  " + "  ".join("-" * w for w in widths),
                      *(line(r) for r in rows)])


def _table_row(ev: TruckEvaluation) -> dict:
    s = truck_summary(ev)
    if not ev.ok:
        return {"truck": s["truck"], "vehicle": s.get("vehicle", ""), "feasible": "ERROR"}
    row = dict(s)
    if row.get("kind") == "battery_electric":
        for k in ("fuel_l", "fuel_l_per_100km"):
            row.pop(k, None)
    if row.get("kind") == "conventional":
        row.pop("charging_time_s", None)
    return row


_COMPARISON_COLS = [
    ("truck", "truck", "{}"), ("status", "status", "{}"),
    ("energy_none_kwh", "energy none kWh", "{:.1f}"), ("energy_traffic_kwh", "traffic kWh", "{:.1f}"),
    ("energy_delta_pct", "Δ energy %", "{:+.1f}"), ("trip_time_none_s", "trip none h", "{:.2f}", 1 / 3600),
    ("trip_time_traffic_s", "traffic h", "{:.2f}", 1 / 3600), ("time_delta_s", "Δ time min", "{:+.1f}", 1 / 60),
    ("stops_none", "stops none", "{:.0f}"), ("stops_traffic", "stops traffic", "{:.0f}"),
    ("wait_time_s", "waiting min", "{:.1f}", 1 / 60),
    ("speed_shortfall_max_mps", "max shortfall km/h", "{:.1f}", 3.6),
]


def format_comparison(df) -> str:
    """The traffic-vs-none table as fixed-width text (energy = fuel LHV + battery)."""
    from sumo_bridge.reports import format_table

    rows = [{k: (None if isinstance(v, float) and v != v else v) for k, v in r.items()}
            for r in df.to_dict(orient="records")]
    cols = [c for c in _COMPARISON_COLS if c[0] in df.columns]
    return format_table(rows, columns=cols)


def _traffic(args, scenario):
    """Run the scenario in SUMO (``--traffic replay|coupled``) and put the realised cycles in.

    Returns ``(scenario, comparison)``: the scenario whose trucks drive the
    cycles SUMO produced (a failed SUMO truck keeps its error), and the
    per-truck table against ``--traffic none`` (None for ``none``).
    """
    mode = getattr(args, "traffic", "none") or "none"
    if mode == "none":
        return scenario, None
    from dataclasses import replace

    from sumo_bridge.traffic import compare_to_none, run_traffic

    ok = [c for c in scenario.trucks if c.error is None]
    if not ok:
        return scenario, None
    runs = run_traffic(
        scenario.configuration_file, [c.id for c in ok], mode=mode, seed=getattr(args, "seed", 42),
        vehicles={c.id: c.vehicle for c in ok}, cycles={c.id: c.cycle for c in ok},
        soc_initial={c.id: c.soc_initial for c in ok},
        net_file=scenario.net_file, route_files=scenario.route_files,
        additional_files=scenario.additional_files)
    trucks = []
    for case in scenario.trucks:
        run = runs.get(case.id)
        if case.error is not None or run is None:
            trucks.append(case)
        elif not run.ok or run.cycle is None:
            trucks.append(replace(case, error=f"{case.id}: SUMO {mode} run: {run.status}"
                                              f"{': ' + run.error if run.error else ''}"))
        else:
            trucks.append(replace(case, cycle=run.cycle))
    comparison = compare_to_none(runs)
    return replace(scenario, trucks=tuple(trucks)), comparison


def run_scenario_evaluate(args) -> int:
    """Evaluate every truck of a SUMO scenario (see module docstring); returns the exit status.

    Parameters
    ----------
    args : argparse.Namespace
        From ``truck-energy evaluate``: ``configuration_file``, ``net_file``,
        ``route_files``, ``additional_files`` (comma-separated), ``vehicle``,
        ``soc_initial``, ``step`` [m], ``traffic``, ``seed``, ``json``,
        ``output`` (directory), ``plot`` (None, "" or a directory).
    """
    scenario = load_scenario(
        configuration_file=args.configuration_file, net_file=args.net_file,
        route_files=_split(args.route_files), additional_files=_split(args.additional_files),
        vehicle=args.vehicle, step_m=args.step)
    scenario, comparison = _traffic(args, scenario)
    evaluations = evaluate_scenario(scenario, soc_initial=args.soc_initial)
    failed = [ev for ev in evaluations if not ev.ok]
    if hasattr(args, "trips_per_day"):
        from sumo_bridge.cli import add_battery_life

        for ev in evaluations:
            if ev.ok:
                add_battery_life(ev.result.summary, ev.case.vehicle, args)

    outdir = Path(args.output) if args.output else None
    written = []
    if outdir is not None:
        if outdir.suffix in (".csv", ".parquet"):
            raise InputError(f"-o {outdir}: a scenario writes a directory (summary.csv, nodes.csv, "
                             "traces/), not one file")
        (outdir / "traces").mkdir(parents=True, exist_ok=True)
        summary_frame(evaluations).to_csv(outdir / "summary.csv", index=False)
        nodes_frame(evaluations).to_csv(outdir / "nodes.csv", index=False)
        for ev in evaluations:
            if ev.ok and ev.result.trace is not None:
                ev.result.trace.to_parquet(outdir / "traces" / f"{_safe_name(ev.id)}.parquet")
        if comparison is not None:
            comparison.to_csv(outdir / "traffic_comparison.csv", index=False)
        written.append(str(outdir))
    if args.plot is not None:
        from sumo_bridge.reports import plot_result

        plot_dir = Path(args.plot) if args.plot else (outdir or Path("."))
        for ev in evaluations:
            if ev.ok and ev.result.trace is not None:
                s = ev.result.summary
                title = (f"{ev.id}: {s.get('vehicle')} on {scenario.name} "
                         f"({s['distance_m'] / 1000:.1f} km, trip {s['trip_time_s'] / 3600:.2f} h"
                         f"{'' if s['feasible'] else ', INFEASIBLE'})")
                drive = getattr(ev.case.vehicle, "drive", None)
                window = (drive.pack.soc_min, drive.pack.soc_max) if drive is not None else None
                plot_result(ev.result, plot_dir / f"{_safe_name(ev.id)}.png",
                            nodes=s["nodes"], title=title, soc_window=window)
        written.append(f"figures in {plot_dir}")

    if args.json:
        from sumo_bridge.reports import to_json

        out = [truck_summary(ev) for ev in evaluations]
        if comparison is not None:
            out = {"trucks": out, "traffic_comparison": comparison.to_dict(orient="records")}
        print(to_json(out))
    else:
        from sumo_bridge.reports import format_table

        print(f"scenario {scenario.name}: {len(evaluations)} truck(s)")
        print(format_table([_table_row(ev) for ev in evaluations]))
        for ev in evaluations:
            if ev.ok:
                print()
                print(format_nodes(ev))
        if comparison is not None:
            print()
            print(f"traffic ({args.traffic}, seed {args.seed}) against --traffic none:")
            print(format_comparison(comparison))
        if written:
            print()
            print("written: " + "; ".join(written))
    for ev in failed:
        print(f"truck-energy: error: {ev.id}: {ev.error}", file=sys.stderr)
    return 1 if failed else 0
