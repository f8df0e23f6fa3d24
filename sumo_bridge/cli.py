"""``truck-energy``: the command line, a thin layer over vehicle_model and sumo_bridge.

Every user error is one line on stderr (``truck-energy: error: ...``) and
exit status 2; a run with failed trucks exits 1 after reporting the rest.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vehicle_model.errors import InputError

__all__ = ["main"]


def _add_vehicles(sub):
    p = sub.add_parser("vehicles", help="list the vehicle presets, or show one",
                       description="List presets with key figures; 'vehicles show NAME' prints "
                                   "every parameter in SI.")
    p.add_argument("action", nargs="?", choices=["list", "show"], default="list")
    p.add_argument("name", nargs="?", help="preset name or vehicle TOML file (for 'show')")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_run_vehicles)


def _vehicle_figures(v) -> dict:
    from vehicle_model.params import kind_of

    d = {"name": v.name, "kind": kind_of(v), "mass_t": v.mass_kg / 1000,
         "payload_t": v.chassis.payload_kg / 1000}
    if getattr(v, "engine", None) is not None:
        d["engine_kw"] = v.engine.power_max_w / 1000
    if getattr(v, "drive", None) is not None:
        dr = v.drive
        d["motors_kw"] = f"{dr.motor_count} x {dr.machine.power_max_w / 1000:.0f}"
        d["battery_kwh"] = dr.energy_capacity_j / 3.6e6
    return d


def _run_vehicles(args) -> int:
    from sumo_bridge.reports import to_json
    from vehicle_model.vehicle_io import (
        load_preset,
        preset_names,
        read_sources,
        resolve_vehicle,
        vehicle_to_dict,
    )

    if args.action == "show":
        if not args.name:
            raise InputError("vehicles show: give a preset name or a TOML file")
        v = resolve_vehicle(args.name)
        data = vehicle_to_dict(v)
        if args.json:
            print(to_json(data))
        else:
            from vehicle_model.vehicle_io import preset_path

            src = {}
            if not args.name.endswith(".toml"):
                src = read_sources(preset_path(args.name))
            _print_tree(data, src)
        return 0
    rows = [_vehicle_figures(load_preset(n)) for n in preset_names()]
    if args.json:
        print(to_json(rows))
        return 0
    print(f"{'preset':<24}{'kind':<18}{'mass t':>8}{'payload t':>11}{'engine kW':>11}"
          f"{'motors kW':>12}{'battery kWh':>13}")
    for r in rows:
        print(f"{r['name']:<24}{r['kind']:<18}{r['mass_t']:>8.2f}{r['payload_t']:>11.2f}"
              f"{r.get('engine_kw', float('nan')):>11.0f}{r.get('motors_kw', ''):>12}"
              f"{r.get('battery_kwh', float('nan')):>13.1f}".replace("nan", "  -"))
    return 0


def _print_tree(data, src, indent=""):
    for k, v in data.items():
        if isinstance(v, dict):
            print(f"{indent}[{k}]")
            _print_tree(v, src.get(k, {}) if isinstance(src, dict) else {}, indent + "  ")
        else:
            note = src.get(k) if isinstance(src, dict) else None
            note = f"   # {note}" if isinstance(note, str) else ""
            print(f"{indent}{k} = {v}{note}")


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
    src.add_argument("-c", "--configuration-file", metavar="CFG", help="SUMO .sumocfg scenario")
    p.add_argument("--vehicle", metavar="V", help="preset name or vehicle TOML file; with a "
                   "scenario: evaluate every vClass truck with it")
    p.add_argument("--soc-initial", type=float, help="initial state of charge [-]")
    life = p.add_argument_group("battery service life (Eq. 33 extrapolated; electric trucks)")
    life.add_argument("--trips-per-day", type=float, default=1.0, metavar="N", help="(1)")
    life.add_argument("--days-per-year", type=float, default=250.0, metavar="N", help="(250)")
    life.add_argument("--service-years", type=float, default=10.0, metavar="N", help="(10)")
    life.add_argument("--no-night-charging", action="store_true",
                      help="do not charge to SoC_max every night (default: charge)")
    p.add_argument("--step", type=float, default=10.0, metavar="M", help="distance step [m] (10)")
    p.add_argument("--lane-index", type=int, help="lane index for -n routes")
    p.add_argument("--traffic", choices=["none", "replay", "coupled"], default="none",
                   help="traffic mode for scenarios (default none)")
    p.add_argument("--seed", type=int, default=42, help="SUMO random seed for traffic runs")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("-o", "--output", metavar="PATH",
                   help="trace file (.csv/.parquet) for one truck, or an output directory for "
                        "scenarios (summary.csv, nodes.csv, traces/*.parquet)")
    p.add_argument("--plot", nargs="?", const="", metavar="PATH",
                   help="write PNG figures (to PATH, or into the output directory)")
    p.set_defaults(func=_run_evaluate)


def _run_evaluate(args) -> int:
    from sumo_bridge.reports import format_summary, plot_result, to_json, write_trace
    from vehicle_model.cycle import OperatingCycle
    from vehicle_model.simulate import simulate
    from vehicle_model.vehicle_io import resolve_vehicle

    if args.configuration_file or args.route_files:
        from sumo_bridge.scenario_cli import run_scenario_evaluate

        return run_scenario_evaluate(args)
    if args.cycle:
        cycle = OperatingCycle.from_file(args.cycle, step_m=args.step)
    elif args.net_file:
        from sumo_bridge.cycle import cycle_from_route

        edges = args.route.split() if args.route else None
        if not edges and not (args.from_edge and args.to_edge):
            raise InputError("evaluate -n: give --route \"E1 E2 ...\" or --from E --to E")
        cycle = cycle_from_route(args.net_file, edges, from_edge=args.from_edge,
                                 to_edge=args.to_edge, lane_index=args.lane_index, step_m=args.step)
    else:
        raise InputError("evaluate: give --cycle FILE, -n NET --route ..., or -c SCENARIO.sumocfg")
    if not args.vehicle:
        raise InputError("evaluate: --vehicle NAME|FILE.toml is required for a cycle or route")
    vehicle = resolve_vehicle(args.vehicle)
    result = simulate(vehicle, cycle, soc_initial=args.soc_initial)
    add_battery_life(result.summary, vehicle, args)
    if args.output:
        write_trace(result.trace, args.output)
    if args.plot is not None:
        path = args.plot or str(Path(args.output or ".").with_suffix("")) + ".png"
        plot_result(result, path)
    if args.json:
        print(to_json(result.summary))
    else:
        print(format_summary(result.summary))
        if args.output:
            print(f"  trace written to {args.output}")
    return 0


def add_battery_life(summary: dict, vehicle, args) -> None:
    """Add the service-life battery figures to an electric truck's summary (CLI options)."""
    from vehicle_model.battery import ServiceLife, battery_life

    drive = getattr(vehicle, "drive", None)
    if drive is None or summary.get("soh_loss") is None:
        return
    life = ServiceLife(trips_per_day=args.trips_per_day, days_per_year=args.days_per_year,
                       years=args.service_years, night_charging=not args.no_night_charging)
    summary.update(battery_life(summary, drive, life))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="truck-energy",
        description="Fuel, electricity, trip time, charging and battery wear of heavy trucks on "
                    "SUMO routes and driving cycles.")
    parser.add_argument("--version", action="version", version="sumo-truck-energy 0.1.0")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_vehicles(sub)
    _add_evaluate(sub)
    from sumo_bridge import batch_cli, cli_cycle, regress

    cli_cycle.add_parser(sub)
    batch_cli.add_parser(sub)
    regress.add_parser(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.func(args)
    except InputError as exc:
        print(f"truck-energy: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("truck-energy: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:            # output piped into e.g. `head`: stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
