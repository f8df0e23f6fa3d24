"""``truck-energy evaluate -c SCENARIO.sumocfg`` (or ``-n NET -r ROUTES [-a ADDS]``).

Prints one table row per truck (:func:`sumo_bridge.reports.format_table`) and
below it the mission nodes of every truck; ``--json`` prints one JSON object
instead (:func:`sumo_bridge.scenario_outputs.json_document`, the same schema
with or without traffic). ``-o OUTDIR``, ``--plot [DIR]`` and ``--html
[PATH]`` write files (:mod:`sumo_bridge.scenario_outputs`); the formats are in
docs/formats.md.

Traffic modes: the trucks the static loader reported as broken are left out
of the SUMO run (:func:`sumo_bridge.traffic.run_traffic` ``exclude``), since
SUMO refuses a route file with one broken vehicle; the others and the
background traffic are simulated.

Exit status: 0 when every truck was evaluated (an infeasible mission is a
result, not an error); 1 when a truck failed (one line
``truck-energy: error: <truck>: <message>`` per kind of failure on stderr,
``<n> trucks (<id>, <id>, <id>, ...): <message>`` for trucks that failed
alike (:func:`grouped`), printed before the tables; the others are
reported; the table lists the first :data:`TABLE_FAILURES` failed trucks,
``--json`` and ``-o`` all); 2 for a bad scenario (raised as
:class:`InputError`, printed by :func:`sumo_bridge.cli.main`), which
includes every truck failing to load for one reason (a misspelt preset in
their vType, a stopping place missing from the additional files: one line).
"""

from __future__ import annotations

import sys

from sumo_bridge.cli_common import add_battery_life, flush_warnings, set_status
from sumo_bridge.scenario import TruckEvaluation, evaluate_scenario, load_scenario
from sumo_bridge.scenario_outputs import (
    Run,
    check_outputs,
    figure_names,
    file_names,
    html_path,
    json_document,
    nodes_frame,
    remove_stale,
    summary_frame,
    summary_row,
    truck_summary,
    write_figures,
    write_html,
    write_outputs,
)
from vehicle_model.errors import InputError

__all__ = ["run_scenario_evaluate", "summary_row", "summary_frame", "nodes_frame", "format_nodes",
           "truck_summary", "file_names"]


def _split(value) -> list[str]:
    if not value:
        return []
    if isinstance(value, (list, tuple)):
        value = ",".join(value)
    return [v.strip() for v in value.split(",") if v.strip()]


#: the nodes table's columns (labels, units: sumo_bridge.report_html.columns.COLUMNS)
NODE_COLUMNS = ("id", "distance_m", "arrival_time_s", "soc_arrival", "soc_departure", "charger_power_kw",
                "charging_time_s", "dwell_time_s", "mass_delta_kg", "mass_kg")


def format_nodes(ev: TruckEvaluation) -> str:
    """The nodes of one truck as a small table: node id, position [km], arrival [h:mm after
    departure], SoC at arrival and departure [%] and charger power [kW] (trucks with a battery),
    charging and dwell time [min], freight change and mass after the node [t]."""
    from sumo_bridge.tables import Column, format_table

    s = ev.result.to_dict()
    head = f"nodes of {ev.id} ({s.get('vehicle')})"
    nodes = s["nodes"]
    if not nodes:
        return f"{head}: none"
    rows = [{**n, "kind": s.get("kind")} for n in nodes]
    cols = [Column("id", "node", text=True), *NODE_COLUMNS[1:]]
    return head + "\n" + format_table(rows, cols, indent=2)


def _table_row(ev: TruckEvaluation) -> dict:
    s = truck_summary(ev)
    if not ev.ok:
        return {"truck": s["truck"], "vehicle": s.get("vehicle", ""), "feasible": "ERROR"}
    return s


_COMPARISON_COLS = [
    ("truck", "truck", "{}"), ("status", "status", "{}"),
    ("energy_none_kwh", "energy none kWh", "{:.1f}"), ("energy_traffic_kwh", "traffic kWh", "{:.1f}"),
    ("energy_delta_pct", "Δ energy %", "{:+.1f}"), ("trip_time_none_s", "trip none h", "{:.2f}", 1 / 3600),
    ("trip_time_traffic_s", "traffic h", "{:.2f}", 1 / 3600), ("time_delta_s", "Δ time min", "{:+.1f}", 1 / 60),
    ("stops_none", "stops none", "{:.0f}"), ("stops_traffic", "stops traffic", "{:.0f}"),
    ("wait_time_s", "waiting min", "{:.1f}", 1 / 60),
    ("friction_share_none", "friction % none", "{:.0f}", 100.0),
    ("friction_share_traffic", "friction % traffic", "{:.0f}", 100.0),
    ("friction_forced_kwh", "forced friction kWh", "{:.2f}"),
    ("speed_shortfall_max_mps", "max shortfall km/h", "{:.1f}", 3.6),
]

#: the second table: the energy difference traffic - none by cause (sumo_bridge.traffic.energy_causes)
_CAUSE_COLS = [
    ("truck", "truck", "{}"), ("energy_delta_kwh", "Δ energy kWh", "{:+.2f}"),
    ("delta_stop_go_kwh", "stop-and-go", "{:+.2f}"), ("delta_forced_braking_kwh", "forced braking", "{:+.2f}"),
    ("delta_speed_kwh", "speed (aero)", "{:+.2f}"), ("delta_route_kwh", "route", "{:+.2f}"),
    ("delta_ends_kwh", "start/end speed", "{:+.2f}"),
    ("delta_other_kwh", "other", "{:+.2f}"),
]


def format_comparison(df) -> str:
    """The traffic-vs-none tables as fixed-width text (energy = fuel LHV + battery).

    The first table compares energy, trip time, stops, waiting, the friction
    brake's share of the braking energy and the friction-brake energy that
    traffic forced; the second splits each truck's energy difference into its
    causes (stop-and-go, forced braking, speed, route, other; docs/traffic.md).
    """
    from sumo_bridge.reports import format_table

    rows = [{k: (None if isinstance(v, float) and v != v else v) for k, v in r.items()}
            for r in df.to_dict(orient="records")]
    cols = [c for c in _COMPARISON_COLS if c[0] in df.columns]
    text = format_table(rows, columns=cols)
    if "delta_stop_go_kwh" in df.columns:
        for r in rows:
            e0, e1 = r.get("energy_none_kwh"), r.get("energy_traffic_kwh")
            r["energy_delta_kwh"] = None if e0 is None or e1 is None else e1 - e0
        causes = format_table(rows, columns=[c for c in _CAUSE_COLS if c[0] in df.columns or
                                             c[0] == "energy_delta_kwh"])
        text += "\n\nenergy difference traffic - none by cause [kWh] (docs/traffic.md):\n" + causes
    return text


def _traffic(args, scenario, trace=False):
    """Run the scenario in SUMO (``--traffic replay|coupled``) and put the realised cycles in.

    Returns ``(scenario, comparison, missions)``: the scenario whose trucks
    drive the cycles SUMO produced (a failed SUMO truck keeps its error; a
    truck that was broken already is left out of the SUMO run and says so),
    the per-truck table against ``--traffic none`` (None for ``none``) and
    truck id -> the traffic mission the table evaluated (with traces if
    ``trace``; :func:`_evaluate` reuses them). The SUMO options the command
    line overrides are listed on stderr.
    """
    mode = getattr(args, "traffic", "none") or "none"
    if mode == "none":
        return scenario, None, {}
    from dataclasses import replace

    from sumo_bridge.traffic import compare_to_none, run_traffic

    if not any(c.error is None for c in scenario.trucks):
        return scenario, None, {}
    extra = _sumo_args(args)
    info: dict = {}
    runs = run_traffic(scenario=scenario, mode=mode, seed=getattr(args, "seed", None), extra_args=extra,
                       sumo_log=getattr(args, "sumo_log", None), info=info,
                       driver=getattr(args, "driver", None) or "model")   # (leaves out undefined vTypes)
    for text in info.get("overridden", []):
        print(f"truck-energy: note: SUMO run: overridden by the command line: {text}", file=sys.stderr)
    for line in _run_notes(runs):
        print(f"truck-energy: note: SUMO {mode} run: {line}", file=sys.stderr)
    trucks = []
    for case in scenario.trucks:
        run = runs.get(case.id)
        if case.error is not None:
            trucks.append(replace(case, error=f"{case.error} (left out of the SUMO {mode} run)"))
        elif run is None:
            trucks.append(case)
        elif not run.ok or run.cycle is None:
            trucks.append(replace(case, error=f"SUMO {mode} run: {run.status}"
                                              f"{': ' + run.error if run.error else ''}"))
        else:
            trucks.append(replace(case, cycle=run.cycle))
    comparison = compare_to_none({k: r for k, r in runs.items() if r.status != "error"}, trace=trace)
    missions = {k: r.mission_traffic for k, r in runs.items() if r.mission_traffic is not None}
    return replace(scenario, trucks=tuple(trucks)), comparison, missions


def _sumo_args(args) -> list[str]:
    import shlex

    try:
        return shlex.split(getattr(args, "sumo_args", None) or "")
    except ValueError as exc:
        raise InputError(f"--sumo-args: {exc}") from None


def _sumo_args_window(args) -> dict:
    """``begin_s``/``end_s`` of a traffic run's ``--sumo-args "--end T"``: the window of the
    trucks evaluated, as a configuration's ``<end>`` (the SUMO run stops there too,
    :func:`sumo_bridge.traffic_run.run_traffic`); before, the static window kept every truck and
    the run went on past T (libsumo ignores --end)."""
    if (getattr(args, "traffic", "none") or "none") == "none":
        return {}
    from sumo_bridge.sumocfg import command_line_window

    return command_line_window(_sumo_args(args))


def _evaluate(scenario, soc_initial, trace, missions) -> list[TruckEvaluation]:
    """:func:`evaluate_scenario`, each traffic cycle simulated once: a truck whose traffic mission
    the comparison with ``none`` ran on the same cycle, vehicle and start SoC (with a trace if
    ``trace``) keeps that result; stops with ``until`` are evaluated again (their dwell
    iteration is evaluate_scenario's)."""
    from dataclasses import replace

    def reusable(case):
        m = missions.get(case.id)
        soc = soc_initial if soc_initial is not None else case.soc_initial
        return (m is not None and case.error is None and m.cycle is case.cycle and m.vehicle is case.vehicle
                and m.vehicle is not None and soc == case.soc_initial and (m.trace is not None or not trace)
                and not (case.until_s and case.depart_s is not None))
    keep = {c.id: TruckEvaluation(c, missions[c.id], None) for c in scenario.trucks if reusable(c)}
    rest = [c for c in scenario.trucks if c.id not in keep]
    done = {}
    if rest:
        evs = evaluate_scenario(replace(scenario, trucks=tuple(rest)), soc_initial=soc_initial, trace=trace)
        done = {ev.id: ev for ev in evs}
    return [keep[c.id] if c.id in keep else done[c.id] for c in scenario.trucks]


#: failed trucks listed in the summary table (the others are counted; --json and -o list all)
TABLE_FAILURES = 20


def grouped(items, *, numbers: bool = False, shown: int = 3) -> list[str]:
    """Per-truck messages ``[(truck id, message), ...]`` as one line per kind, in first-seen order.

    Two messages are of one kind when they are identical once the truck's
    own id is taken out (a stop id ``'<truck>.stop0'`` included) and, with
    ``numbers``, every number. A kind of one truck is ``"<truck>: <message>"``;
    of several ``"<n> trucks (<id>, <id>, <id>, ...): <the first's message>"``, and when
    their numbers differ ``"... <the first's message> (<first id>'s figures)"``: the line
    does not claim the first's figures for all (an outside trial read "61 trucks ...: SUMO
    drove another route ... (42 edges)", 42 being the first truck's count).
    """
    import re

    groups: dict = {}
    for vid, msg in items:
        bare = re.sub(rf"(?<![\w.]){re.escape(vid)}(?!\w)", "<truck>", msg) if vid else msg
        key = re.sub(r"\d+(\.\d+)?", "#", bare) if numbers else bare
        groups.setdefault(key, []).append((vid, msg, bare))
    lines = []
    for members in groups.values():
        ids = [vid for vid, _m, _b in members]
        if len(ids) == 1:
            lines.append(f"{ids[0]}: {members[0][1]}")
        else:
            names = ", ".join(ids[:shown]) + (", ..." if len(ids) > shown else "")
            whose = f" ({ids[0]}'s figures)" if len({b for _v, _m, b in members}) > 1 else ""
            lines.append(f"{len(ids)} trucks ({names}): {members[0][1]}{whose}")
    return lines


def _run_notes(runs) -> list[str]:
    """The traffic runs' notes (a reroute, another route than the router's), one line per kind
    (numbers aside, :func:`grouped`)."""
    return grouped([(vid, note) for vid, run in runs.items() if run.status == "ok"   # else its error says it
                    for note in run.notes], numbers=True)


def _notes(scenario) -> list[str]:
    """One line per kind of remark of the loading (aggregated over the trucks, :func:`grouped`)."""
    lines = []
    for why, n in scenario.skipped.items():
        o = scenario.options
        window = f" [{o.begin_s or 0:g}, {'end' if o.end_s is None or o.end_s < 0 else f'{o.end_s:g}'}) s"
        lines.append(f"{n} truck(s) {why}{window if 'window' in why else ''}: not evaluated")
    undefined = scenario.undefined_note()
    if undefined:
        lines.append(undefined)
    lines += grouped([(c.id, note) for c in scenario.trucks if c.error is None for note in c.notes])
    return lines


def _error_lines(evaluations) -> list[str]:
    """One line per kind of failure (:func:`grouped`, numbers aside: 73 trucks still on the road
    at a run's end are one line, not 73; each truck's own figures are in the table, the CSV and
    the JSON), messages on one line each."""
    return grouped([(ev.id, " ".join(str(ev.error).split())) for ev in evaluations if not ev.ok],
                   numbers=True)


def _bad_input(scenario) -> str | None:
    """The one line when every truck of the scenario failed to load for one reason (exit 2):
    a mistake in the input, not a result. None otherwise."""
    cases = scenario.trucks
    if not cases or any(c.error is None or c.internal for c in cases):
        return None
    lines = grouped([(c.id, " ".join(c.error.split())) for c in cases])
    return lines[0] if len(lines) == 1 else None


def _table_rows(evaluations) -> tuple[list[dict], int]:
    """The summary table's rows: every evaluated truck and the first :data:`TABLE_FAILURES`
    failed ones; and how many failed ones are left out."""
    rows, failed = [], 0
    for ev in evaluations:
        if not ev.ok:
            failed += 1
            if failed > TABLE_FAILURES:
                continue
        rows.append(_table_row(ev))
    return rows, max(failed - TABLE_FAILURES, 0)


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
    from sumo_bridge.truck_select import TRUCK_VCLASSES

    outdir, plot_dir = check_outputs(args)
    scenario = load_scenario(
        configuration_file=args.configuration_file, net_file=args.net_file,
        route_files=_split(args.route_files), additional_files=_split(args.additional_files),
        vehicle=args.vehicle, step_m=args.step, vehicle_map=getattr(args, "vehicle_map", None),
        vclasses=tuple(_split(getattr(args, "vclass", None))) or TRUCK_VCLASSES, **_sumo_args_window(args))
    flush_warnings()
    bad = _bad_input(scenario)
    if bad is not None:
        raise InputError(bad)
    for line in _notes(scenario):
        print(f"truck-energy: note: {line}", file=sys.stderr)
    mode = getattr(args, "traffic", "none") or "none"
    seed = getattr(args, "seed", None)
    if mode == "none":
        seed = None
    elif seed is None:
        seed = scenario.options.seed
    run = Run(traffic=mode, seed=seed, step_m=args.step, vehicle=args.vehicle, soc_initial=args.soc_initial)
    # traces only for the outputs that show them (-o, --plot, --html): a table or --json needs
    # the summaries alone (building 300 traces cost more than the SUMO run, docs/traffic.md)
    traces = outdir is not None or plot_dir is not None or getattr(args, "html", None) is not None
    if args.soc_initial is not None:
        # every truck departs at --soc-initial: in the SUMO run (the coupled driver's limits),
        # the comparison with none and the evaluation alike
        from dataclasses import replace

        scenario = replace(scenario, trucks=tuple(replace(c, soc_initial=float(args.soc_initial))
                                                  for c in scenario.trucks))
    scenario, comparison, missions = _traffic(args, scenario, trace=traces)
    evaluations = _evaluate(scenario, args.soc_initial, traces, missions)
    failed = [ev for ev in evaluations if not ev.ok]
    status = set_status(args, 1 if failed else 0)
    # the failures first (stderr), so that a closed stdout cannot hide them
    flush_warnings()
    for line in _error_lines(failed):
        print(f"truck-energy: error: {line}", file=sys.stderr, flush=True)
    if hasattr(args, "trips_per_day"):
        for ev in evaluations:
            if ev.ok:
                add_battery_life(ev.result._data, ev.case.vehicle, args)     # into the result's own dict

    stems = file_names([ev.id for ev in evaluations])
    figures = figure_names(evaluations, stems, run) if plot_dir is not None else {}
    in_outdir = outdir is not None and plot_dir is not None and plot_dir.resolve() == outdir.resolve()
    written, notes, outputs = [], [], []
    files, earlier = [], set()
    if outdir is not None:
        files, earlier = write_outputs(outdir, evaluations, comparison, stems, scenario=scenario, run=run,
                                       figure_files=figures if in_outdir else None)
        written.append(str(outdir))
        outputs += files
    if plot_dir is not None:
        pngs = write_figures(plot_dir, evaluations, figures, scenario=scenario, run=run)
        files += pngs
        outputs += pngs
        written.append(f"figures in {plot_dir}")
    if getattr(args, "html", None) is not None:
        page = write_html(html_path(args.html, outdir, scenario, run), scenario, evaluations, comparison, run)
        files.append(page)
        outputs.append(page)
        written.append(str(page))
    if earlier:
        n = remove_stale(earlier, files)
        if n:
            notes.append(f"removed {n} file(s) of an earlier run from {outdir}")
    renamed = {vid: stem for vid, stem in stems.items() if stem != vid}
    if renamed and (outdir is not None or plot_dir is not None):
        notes.append("file names of vehicle ids: " + ", ".join(f"{vid!r} -> {stem}"
                                                                for vid, stem in renamed.items()))

    flush_warnings()
    if args.json:
        from sumo_bridge.reports import to_json

        for note in notes:        # stdout is the JSON document
            print(f"truck-energy: {note}", file=sys.stderr)
        print(to_json(json_document(scenario, evaluations, comparison, run, outputs)))
    else:
        from sumo_bridge.reports import format_table

        print(f"scenario {scenario.name}: {len(evaluations)} truck(s), {run.label}")
        rows, hidden = _table_rows(evaluations)
        print(format_table(rows))
        if hidden:
            print(f"... {hidden} more failed (see the errors above)")
        for ev in evaluations:
            if ev.ok and ev.result.to_dict()["nodes"]:
                print()
                print(format_nodes(ev))
        if comparison is not None:
            print()
            print(f"{run.label} against --traffic none:")
            print(format_comparison(comparison))
        if written or notes:
            print()
        if written:
            print("written: " + "; ".join(written))
        for note in notes:
            print(note)
    return status
