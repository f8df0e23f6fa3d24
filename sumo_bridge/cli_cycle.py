"""``truck-energy cycle``: build the operating cycle of a SUMO route, write CSV (+ PNG).

Example::

    truck-energy cycle -n net.net.xml.gz --route "E1 E2 E3" -o cycle.csv --plot cycle.png
    truck-energy cycle -n net.net.xml.gz --from E1 --to E9
"""

from __future__ import annotations

import time

from sumo_bridge.cli_common import check_options, flush_warnings, make_parent, writing
from vehicle_model.errors import InputError

__all__ = ["CSV_COLUMNS", "add_parser", "run"]

#: columns of the cycle CSV, in order
CSV_COLUMNS = ["distance_m", "elevation_m", "grade", "speed_limit_mps", "curvature_1pm",
               "speed_curve_mps", "speed_ref_mps", "edge_id"]


def add_parser(subparsers):
    """Register the ``cycle`` sub-command on an ``argparse`` sub-parsers object.

    Returns
    -------
    argparse.ArgumentParser
        The sub-parser (its default ``func`` is :func:`run`).
    """
    p = subparsers.add_parser(
        "cycle", help="build the operating cycle of a SUMO route (CSV, optional PNG)",
        description="Walk a SUMO route (with its internal junction lanes) and resample it on a "
                    "distance grid: elevation, grade, speed limit, curvature, curve speed and "
                    "reference speed.")
    p.add_argument("-n", "--net-file", required=True, metavar="NET",
                   help="SUMO network (.net.xml or .net.xml.gz), or a shipped scenario's name "
                        "(`truck-energy scenarios`)")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--route", metavar='"E1 E2 ..."', help="route edge ids, space separated")
    g.add_argument("--from", dest="from_edge", metavar="EDGE",
                   help="first edge (with --to: the fastest path for vClass truck, as SUMO's router)")
    p.add_argument("--to", dest="to_edge", metavar="EDGE", help="last edge (with --from)")
    p.add_argument("--lane-index", type=int, default=None, metavar="K",
                   help="preferred lane index, 0 = rightmost (default: rightmost lane allowing "
                        "trucks)")
    p.add_argument("--step", type=float, default=10.0, metavar="M",
                   help="distance grid step [m] (up to 1.5x on stretches above 60 km/h)")
    p.add_argument("-o", "--output", default="cycle.csv", metavar="CSV", help="output CSV")
    p.add_argument("--plot", default=None, metavar="PNG",
                   help="also write a figure of the elevation and the speeds (limit, curve, reference)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Run ``cycle``: write the CSV (and the plot), print a summary; return 0.

    Raises
    ------
    InputError
        Bad network, route or options (the CLI prints one line, exit 2).
    """
    from sumo_bridge.cycle import cycle_from_route, plot_cycle
    from sumo_bridge.network import load_network, resolve_route

    if args.route is None and (args.from_edge is None or args.to_edge is None):
        raise InputError("cycle: give --route, or both --from and --to")
    if args.route is not None and args.to_edge is not None:
        raise InputError("cycle: --to goes with --from, not with --route")
    from sumo_bridge.resources import resolve_network

    check_options(args)
    args.net_file = str(resolve_network(args.net_file))
    t0 = time.perf_counter()
    net = load_network(args.net_file)
    t_read = time.perf_counter() - t0
    try:
        ids = resolve_route(net, args.route, from_edge=args.from_edge, to_edge=args.to_edge)
    except InputError as exc:
        raise InputError(f"{args.net_file}: {exc}") from None
    cycle = cycle_from_route(net, ids, lane_index=args.lane_index, step_m=args.step,
                             name=f"{ids[0]}..{ids[-1]}")
    t_build = time.perf_counter() - t0
    frame = cycle.to_frame()[CSV_COLUMNS]
    with writing(args.output):
        make_parent(args.output)
        frame.to_csv(args.output, index=False, float_format="%.6g")
    if args.plot:
        plot_cycle(cycle, args.plot)     # OSErrors: one line naming the file
    flush_warnings()
    dz = cycle.elevation_m[1:] - cycle.elevation_m[:-1]
    n_edges = len(ids)
    print(f"cycle {cycle.name}: {cycle.length_m / 1000:.3f} km, climb {dz[dz > 0].sum():.0f} m, "
          f"descent {-dz[dz < 0].sum():.0f} m, {n_edges} edges, {cycle.n_points} points "
          f"(step {cycle.step_m:g} m); built in {t_build:.2f} s (network read {t_read:.2f} s)")
    print(f"wrote {args.output}")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0

