"""``truck-energy``: the command line, a thin layer over vehicle_model and sumo_bridge.

Every user error is one line on stderr (``truck-energy: error: ...``) and
exit status 2; a run with failed trucks exits 1 after reporting the rest.
An output that cannot be written is ``truck-energy: error: <path>: <reason>``
(exit 2). A closed stdout (``| head``) keeps the exit status the command
would have had. Anything unexpected is still one line (``internal error:
...``, exit 2); ``TRUCK_ENERGY_DEBUG=1`` shows its traceback. Python
warnings print as ``truck-energy: warning: ...`` lines, one per kind.

Importing this module and building the parser import neither numba nor
pandas (``truck-energy --help`` is fast): the commands import lazily.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

from sumo_bridge.cli_common import (
    PROG,
    WarningLines,
    add_battery_life,
    check_options,
    file_stem,
    os_error_message,
    resolve_vehicle_option,
    set_status,
    writing,
)
from vehicle_model.errors import InputError

__all__ = ["main", "build_parser", "add_battery_life"]

#: environment variable: show the traceback of an internal error
DEBUG_ENV = "TRUCK_ENERGY_DEBUG"


def _add_evaluate(sub):
    p = sub.add_parser(
        "evaluate", help="evaluate trucks on a cycle file, a SUMO route or a SUMO scenario",
        description="Evaluate trucks. Sources: --cycle FILE (.csv|.vdri); -n NET with --route or "
                    "--from/--to; -c SCENARIO.sumocfg; or -n NET -r ROUTES [-a ADDITIONALS].")
    src = p.add_argument_group("source")
    src.add_argument("--cycle", metavar="FILE", help="distance-based cycle (.csv or VECTO .vdri)")
    src.add_argument("-n", "--net-file", metavar="NET", help="SUMO network (.net.xml[.gz])")
    src.add_argument("--route", metavar="EDGES", help='route as "E1 E2 ..." (with -n)')
    src.add_argument("--from", dest="from_edge", metavar="EDGE", help="route start edge (with -n)")
    src.add_argument("--to", dest="to_edge", metavar="EDGE", help="route end edge (with -n)")
    src.add_argument("-r", "--route-files", metavar="FILES", help="SUMO route file(s), comma-separated")
    src.add_argument("-a", "--additional-files", metavar="FILES",
                     help="SUMO additional file(s) (charging stations), comma-separated")
    src.add_argument("-c", "--configuration-file", metavar="CFG",
                     help="SUMO .sumocfg scenario, or the name of a shipped one (truck-energy scenarios)")
    p.add_argument("--vehicle", metavar="V", help="preset name or vehicle TOML file; with a "
                   "scenario: evaluate every vehicle of the truck vClasses (--vclass) with it")
    p.add_argument("--vclass", metavar="LIST", help="scenario: the vClasses --vehicle maps, "
                   "comma-separated (default truck,trailer,delivery)")
    p.add_argument("--vehicle-map", metavar="MAP", help="scenario: KEY=PRESET[,KEY=PRESET...], KEY a "
                   "vType id (wins) or a vClass, e.g. lkw=bev-40t,trailer=conventional-80t")
    p.add_argument("--soc-initial", type=float, metavar="SOC",
                   help="state of charge at departure, 0..1 (default: the pack's soc_max, or the scenario's "
                        "truck_energy.soc_initial)")
    life = p.add_argument_group("battery service life (Eq. 33 extrapolated; electric trucks)")
    life.add_argument("--trips-per-day", type=float, default=1.0, metavar="N", help="trips a day")
    life.add_argument("--days-per-year", type=float, default=250.0, metavar="N", help="operating days a year")
    life.add_argument("--service-years", type=float, default=10.0, metavar="N", help="service life [years]")
    life.add_argument("--no-night-charging", action="store_true",
                      help="do not charge to SoC_max every night (default: charge)")
    p.add_argument("--step", type=float, default=10.0, metavar="M",
                   help="distance grid step [m] (up to 1.5x on stretches above 60 km/h)")
    p.add_argument("--lane-index", type=int, metavar="K",
                   help="lane index for -n routes, 0 = rightmost (default: the rightmost lane allowing trucks)")
    p.add_argument("--traffic", choices=["none", "replay", "coupled"], default="none",
                   help="traffic mode for scenarios: none (static), replay (SUMO's trajectory), coupled "
                        "(the powertrain limits fed back into SUMO)")
    p.add_argument("--driver", choices=["model", "sumo"], default="model",
                   help="who drives the evaluated trucks in traffic runs: model (the model's driver; SUMO "
                        "says what is safe; default) or sumo (SUMO's driver with the scenario's vType)")
    p.add_argument("--seed", type=int, default=None, metavar="N",
                   help="SUMO random seed for traffic runs (default: the configuration's <seed>, else SUMO's)")
    p.add_argument("--sumo-args", metavar="ARGS", help='more SUMO options for traffic runs, e.g. '
                   '"--step-length 0.5 --time-to-teleport 60" (they win over the configuration)')
    p.add_argument("--sumo-log", metavar="FILE", help="keep SUMO's log (its console output) of a traffic run")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("-o", "--output", metavar="PATH",
                   help="trace file (.csv/.parquet) for one truck, or an output directory for "
                        "scenarios (summary.csv, nodes.csv, traces/*.parquet)")
    p.add_argument("--plot", nargs="?", const="", metavar="PATH",
                   help="write PNG figures (to PATH, or into the output directory, else the current one)")
    p.add_argument("--html", nargs="?", const="", metavar="PATH",
                   help="write one self-contained HTML report (default: <name>.html in the output "
                        "directory, else the current one; traffic mode and seed in the name)")
    p.set_defaults(func=_run_evaluate, check_args=lambda args: _check_evaluate_sources(p, args))


def _check_evaluate_sources(parser, args) -> None:
    """The sources of ``evaluate`` exclude each other (argparse error, exit 2)."""
    route = args.route is not None or args.from_edge is not None or args.to_edge is not None
    scenario = args.configuration_file is not None or args.route_files is not None
    if args.cycle is not None and (route or scenario or args.net_file or args.additional_files):
        parser.error("--cycle FILE is a source of its own: not with -c, -n, -r, -a, --route, --from/--to")
    if route and scenario:
        parser.error("--route/--from/--to (one route on -n NET) cannot be combined with a scenario "
                     "(-c CFG or -r ROUTES)")
    if args.route is not None and (args.from_edge is not None or args.to_edge is not None):
        parser.error("give either --route \"E1 E2 ...\" or --from EDGE --to EDGE, not both")
    if (args.from_edge is None) != (args.to_edge is None):
        parser.error("--from and --to go together")
    if route and args.net_file is None:
        parser.error("--route/--from/--to need -n NET")
    if args.additional_files is not None and not scenario:
        parser.error("-a ADDITIONALS goes with -c CFG or -n NET -r ROUTES")
    if args.lane_index is not None and not route:
        parser.error("--lane-index goes with -n NET --route/--from (a scenario's routes use SUMO's lanes)")
    if (args.vclass or args.vehicle_map) and not scenario:
        parser.error("--vclass and --vehicle-map go with a scenario (-c CFG or -n NET -r ROUTES)")
    if args.traffic == "none" and (args.sumo_args or args.sumo_log):
        parser.error("--sumo-args and --sumo-log go with --traffic replay|coupled")
    if args.traffic == "none" and getattr(args, "driver", "model") != "model":
        parser.error("--driver goes with --traffic replay|coupled")
    if args.traffic != "none" and not scenario:
        parser.error(f"--traffic {args.traffic} needs a SUMO scenario (-c CFG or -n NET -r ROUTES)")
    if not (args.cycle or route or scenario):
        parser.error("give a source: --cycle FILE, -n NET --route \"E1 E2 ...\" (or --from/--to), "
                     "-c SCENARIO.sumocfg, or -n NET -r ROUTES")


def _configuration(value):
    """``-c``: a .sumocfg path, or the name of a shipped scenario (sumo_bridge.resources)."""
    if value is None:
        return value
    from sumo_bridge.resources import resolve_configuration

    return str(resolve_configuration(value))


def output_path(value, args, name: str, suffix: str) -> Path:
    """Where ``--plot`` / ``--html`` [PATH] of a cycle or route writes.

    PATH given: PATH (a folder: ``<name><suffix>`` in it; no suffix: ``suffix``
    added); else the trace file's (``-o``) name with ``suffix``; else
    ``<name><suffix>`` in the current folder (name: the cycle file's stem or
    the route's name, made a safe file name).
    """
    if value:
        path = Path(value)
        if path.is_dir():
            return path / f"{file_stem(name)}{suffix}"
        return path if path.suffix else path.with_suffix(suffix)
    if args.output:
        return Path(args.output).with_suffix(suffix)
    return Path(f"{file_stem(name)}{suffix}")


def _check_html_path(path: Path) -> Path:
    if path.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"--html {path}: the report is an .html file")
    return path


def _run_evaluate(args) -> int:
    check_options(args)
    if args.configuration_file or args.route_files:
        from sumo_bridge.scenario_cli import run_scenario_evaluate

        args.configuration_file = _configuration(args.configuration_file)
        return run_scenario_evaluate(args)
    if not args.vehicle:
        raise InputError("evaluate: --vehicle NAME|FILE.toml is required for a cycle or route")
    if args.output and Path(args.output).suffix not in (".csv", ".parquet"):
        raise InputError(f"{args.output}: a trace file must end in .csv or .parquet")
    vehicle = resolve_vehicle_option(args.vehicle)
    from vehicle_model.cycle import OperatingCycle

    if args.cycle:
        try:
            cycle = OperatingCycle.from_file(args.cycle, step_m=args.step)
        except InputError as exc:
            msg = str(exc)          # every message names the file
            raise InputError(msg if str(args.cycle) in msg else f"{args.cycle}: {msg}") from None
        name = Path(args.cycle).stem
        source = str(cycle.source or args.cycle)
    else:
        from sumo_bridge.cycle import cycle_from_route

        edges = args.route.split() if args.route else None
        cycle = cycle_from_route(args.net_file, edges, from_edge=args.from_edge,
                                 to_edge=args.to_edge, lane_index=args.lane_index, step_m=args.step)
        name = cycle.name
        source = f"{args.net_file}: {args.route or f'{args.from_edge} .. {args.to_edge}'}"
    plot = output_path(args.plot, args, name, ".png") if args.plot is not None else None
    html = _check_html_path(output_path(args.html, args, name, ".html")) if args.html is not None else None
    if plot is not None:
        from sumo_bridge.plot_style import check_figure_path

        check_figure_path(plot)
    from sumo_bridge.reports import format_summary, plot_result, to_json, trace_metadata, write_trace
    from vehicle_model.simulate import simulate

    result = simulate(vehicle, cycle, soc_initial=args.soc_initial)
    add_battery_life(result._data, vehicle, args)       # into the result's own dict: the page shows it too
    summary = result.to_dict()
    if args.output:
        write_trace(result.trace, args.output, trace_metadata(
            vehicle, source=source, step_m=cycle.step_m, soc_initial=summary.get("soc_initial"),
            truck=name, cycle=cycle.name))
    if plot is not None:
        plot_result(result, plot, cycle=cycle, vehicle=vehicle)
    if html is not None:
        from sumo_bridge.report_html import truck_section, write_report

        section = truck_section(vehicle, result, cycle=cycle, truck_id=cycle.name)
        with writing(html):
            write_report(html, title=f"{cycle.name}: {vehicle.name}", trucks=[section],
                         meta={"cycle": source, "vehicle": vehicle.name, "step": f"{cycle.step_m:g} m",
                               "SoC at departure": None if summary.get("soc_initial") is None else
                               f"{100 * summary['soc_initial']:.1f} %"})
    from sumo_bridge.cli_common import flush_warnings

    flush_warnings()
    if args.json:
        print(to_json(summary))
    else:
        print(format_summary(summary))
        written = [p for p in (args.output, plot, html) if p is not None]
        if written:
            print()
            print("written: " + "; ".join(str(p) for p in written))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from sumo_bridge.cli_help import HelpFormatter, add_examples

    parser = argparse.ArgumentParser(
        prog="truck-energy", formatter_class=HelpFormatter,
        description="Fuel, electricity, trip time, charging and battery wear of heavy trucks on "
                    "SUMO routes and driving cycles.",
        epilog="'truck-energy COMMAND --help' shows a command's options and examples; docs: the README.")
    parser.add_argument("--version", action=_Version, help="print the installed version and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    from sumo_bridge import batch_cli, cli_cycle, regress, resources, vehicles_cli

    vehicles_cli.add_parser(sub)
    _add_evaluate(sub)
    cli_cycle.add_parser(sub)
    batch_cli.add_parser(sub)
    from sumo_bridge.optimize import cli as optimize_cli

    optimize_cli.add_parser(sub)
    regress.add_parser(sub)
    resources.add_parser(sub)
    add_examples(sub)
    return parser


class _Version(argparse.Action):
    """``--version``: ``sumo-truck-energy X`` from ``importlib.metadata`` (read only when asked)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from sumo_bridge.cli_common import DIST, tool_version

        print(f"{DIST} {tool_version()}")
        parser.exit()


def _error(message: str) -> None:
    try:
        print(f"{PROG}: error: {' '.join(str(message).split())}", file=sys.stderr, flush=True)
    except (OSError, ValueError):     # stderr closed as well
        pass


def _quiet_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so that the exit flush cannot fail."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass


class _ClosedPipeGuard:
    """stdout that survives a closed pipe: the command runs on and returns its own exit status.

    When the reader of a pipe goes away (``truck-energy ... | head -1``), the
    first failing write points stdout at /dev/null and the rest of the
    output is dropped, so that the command still writes its files and
    returns 1 for failed trucks or cases, never 0 because its stdout closed.
    """

    def __init__(self, stream):
        self._stream = stream
        self.broken = False

    def _closed(self):
        self.broken = True
        _quiet_stdout()

    def write(self, text):
        if not self.broken:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._closed()
        return len(text)

    def flush(self):
        if not self.broken:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._closed()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _call(args) -> int:
    """Run the sub-command; every failure becomes one line and its exit status."""
    try:
        code = set_status(args, int(args.func(args) or 0))
        sys.stdout.flush()
        return code
    except InputError as exc:
        _error(str(exc))
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # output piped into e.g. `head` that closed early: keep the status the command set
        # before it printed (1 for failed trucks/cases), never turn a failure into 0
        _quiet_stdout()
        return int(getattr(args, "exit_status", 0) or 0)
    except OSError as exc:          # fallback: the output points wrap their OSErrors with the path
        where = exc.filename if exc.filename is not None else "output"
        _error(f"{where}: {os_error_message(exc)}")
        return 2
    except MemoryError:
        _error("out of memory (try a larger --step or fewer trucks/configurations)")
        return 2
    except Exception as exc:        # noqa: BLE001 - last resort: one line, never a traceback
        if os.environ.get(DEBUG_ENV):
            raise
        _error(f"internal error: {type(exc).__name__}: {exc} (please report; run with "
               f"{DEBUG_ENV}=1 for the traceback)")
        return 2


def main(argv=None) -> int:
    """Entry point of ``truck-energy``; returns the exit status (0 ok, 1 failed trucks, 2 error)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    check = getattr(args, "check_args", None)
    if check is not None:
        check(args)
    lines = WarningLines()
    stdout = sys.stdout
    with warnings.catch_warnings():
        warnings.showwarning = lines.show
        WarningLines.active = lines
        sys.stdout = _ClosedPipeGuard(stdout)
        try:
            code = _call(args)
        finally:
            sys.stdout = stdout
            WarningLines.active = None
            lines.flush()
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
