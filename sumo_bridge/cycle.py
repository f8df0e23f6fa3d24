"""Operating cycles from SUMO routes (Section 2.4 of [1]).

:func:`cycle_from_route` walks a route into a 3-D polyline
(:func:`sumo_bridge.network.route_polyline`) and resamples it on an
event-exact distance grid into a :class:`vehicle_model.cycle.OperatingCycle`:

* **grid** (:func:`vehicle_model.grid.event_grid`): from SUMO's depart
  position to its arrival position on the walked route (``start_m``/
  ``end_m``; the cycle's length is the distance SUMO drives, tripinfo
  ``routeLength``), through every *event*: each stop, the midpoint between
  consecutive stops, every point where the lane speed changes, the ends of
  each curve that can lower the target and points inside it every
  :data:`CURVE_STEP_M` (or a tenth of its radius where longer); between two
  events equal segments no longer than ``step_m``. The driver's corners
  inside a segment (where it reaches a target or starts braking) and the
  subdivided ramps are added by :meth:`OperatingCycle.from_arrays`'s
  event-exact finish (:mod:`vehicle_model.cycle_grid`), as for VECTO cycles.
* **elevation** ``elevation_m``: the network's z, linear in the 3-D distance
  along the route (SUMO lane positions), at the grid points.
* **grade** of each segment: rise/run, uphill positive, of the elevation
  smoothed by a centred moving average over ``grade_window_m`` on a fine
  uniform grid of :data:`GRADE_SAMPLE_M` (independent of the cycle's grid;
  the window shrinks symmetrically at the ends of the route, so the first
  and last elevations are kept and the grades add up to the route's total
  climb). Linear stretches keep their exact grade; the kinks of a polyline
  with short segments no longer produce spikes. ``|grade|`` beyond
  ``grade_max`` is clipped, with a
  :class:`~sumo_bridge.network.SumoNetworkWarning` naming the distance and
  edge.
* **speed limit** ``speed_limit_mps``: on each segment the lowest lane speed
  on it (a change is a grid point, so a segment lies on one lane speed
  unless a lane is shorter than the grid's merge distance; short internal
  junction lanes, whose speed netconvert limits in turns, are never
  skipped); at a grid point the lower of its two segments.
* **curvature** ``curvature_1pm`` (signed, left turns positive): from the
  lanes' own geometry (:mod:`sumo_bridge.curvature`): a turn is measured by
  its own heading change over its own arc length (a junction turn shorter
  than ``curvature_window_m`` keeps its radius), a longer curve by the mean
  over a centred window of ``curvature_window_m``, a corner by the arc that
  rounds it within 0.5 m, and a lateral offset without net heading change
  (a through junction's S-kink, a lane change) is no curve. At a grid point
  it is the largest curvature within half way to its neighbours.
* **curve speed** ``speed_curve_mps = sqrt(a_lat / |kappa|)``, capped at
  :data:`SPEED_CURVE_CAP_MPS` on straights.
* **reference speed**: the target ``min(speed_limit * speed_factor,
  max_speed, speed_curve)`` at the points (inside a segment its lane speed
  and the lower curve speed of its ends), 0 at every stop (node) and at the
  start (or SUMO's ``departSpeed``), then the driver's anticipation on the
  grid (:func:`vehicle_model.cycle_grid.anticipate_on_grid`) with its
  corners as grid points.

References
----------
[1] Ghandriz, T. et al., "A Vehicle Longitudinal Dynamical Model for
    Propulsion System Tailoring" (the model report, see docs/model.md).
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import replace

import numpy as np

from sumo_bridge.curvature import CURVATURE_WINDOW_M, curvature_along, curvature_profile
from sumo_bridge.cycle_plot import plot_cycle
from sumo_bridge.network import (
    RoutePolyline,
    SumoNetworkWarning,
    _route_polyline,
    load_network,
    resolve_route,
)
from sumo_bridge.route_stops import DEPART_SPEED_WORDS, start_speed, stops_to_nodes
from vehicle_model.cycle import NODE_MERGE_M, OperatingCycle, merge_close_nodes, stop_midpoints
from vehicle_model.cycle_grid import point_targets
from vehicle_model.driver import ACCEL_COMFORT_MPS2, DECEL_COMFORT_MPS2
from vehicle_model.errors import InputError
from vehicle_model.grid import check_step, event_grid

__all__ = [
    "DEPART_SPEED_WORDS",
    "CURVATURE_WINDOW_M",
    "CURVE_STEP_M",
    "GRADE_MAX",
    "GRADE_WINDOW_M",
    "LATERAL_ACCEL_MPS2",
    "SPEED_CURVE_CAP_MPS",
    "curvature_along",
    "curve_speed",
    "cycle_from_polyline",
    "cycle_from_route",
    "smoothed_grade",
    "plot_cycle",
    "smooth_centered",
    "stops_to_nodes",
]

#: default smoothing window of the elevation before the grade is taken [m]
GRADE_WINDOW_M = 100.0
#: spacing of the fine uniform grid on which the elevation is smoothed before the grade is
#: taken [m] (independent of the cycle's grid)
GRADE_SAMPLE_M = 1.0
#: longest grid segment inside a curve that lowers the target speed [m], or a tenth of the
#: curve's mean radius where that is longer (its curvature varies along it; so the default
#: grid's energy is within 0.25 % of a 0.5 m grid on the shipped scenarios, docs/validation.md)
CURVE_STEP_M = 1.0
#: default bound of |grade| (rise/run) [-]
GRADE_MAX = 0.15
#: default comfortable lateral acceleration of a heavy truck in curves [m/s^2]
LATERAL_ACCEL_MPS2 = 1.5
#: curve speed on straights (and above it) [m/s]
SPEED_CURVE_CAP_MPS = 100.0


# --------------------------------------------------------------------------- signal helpers
def smooth_centered(values, half_width_pts: int) -> np.ndarray:
    """Centred moving average whose window shrinks symmetrically at the ends.

    Parameters
    ----------
    values : array_like
        Samples on a uniform grid.
    half_width_pts : int
        Half window in samples; the window has ``2 * h + 1`` samples, fewer
        within ``h`` samples of either end (``h_k = min(h, k, n - 1 - k)``).

    Returns
    -------
    numpy.ndarray
        Smoothed values; linear data are reproduced exactly, the end values
        are unchanged.
    """
    a = np.asarray(values, dtype=np.float64)
    n = a.size
    h = int(max(half_width_pts, 0))
    if h == 0 or n < 3:
        return a.copy()
    k = np.arange(n)
    hk = np.minimum(np.minimum(k, n - 1 - k), h)
    c = np.concatenate([[0.0], np.cumsum(a)])
    return (c[k + hk + 1] - c[k - hk]) / (2 * hk + 1)


def smoothed_grade(distance_m, z_m, grid_m, window_m: float = GRADE_WINDOW_M,
                   sample_m: float = GRADE_SAMPLE_M) -> np.ndarray:
    """Grade of each segment of ``grid_m`` from a route's elevation, smoothed first [-].

    Parameters
    ----------
    distance_m, z_m : array_like
        The route's elevation ``z`` [m] at distances along it [m] (linear between).
    grid_m : array_like
        Increasing distances along the route [m], any spacing.
    window_m : float
        Span of the centred moving average [m] (:func:`smooth_centered`) applied to
        the elevation on a uniform grid of at most ``sample_m`` from ``grid[0]`` to
        ``grid[-1]``, independent of ``grid_m`` (0: no smoothing).
    sample_m : float
        Spacing of that uniform grid [m].

    Returns
    -------
    numpy.ndarray
        ``grade[k]`` = rise/run of the smoothed elevation over segment ``k..k+1``
        (uphill positive); the last point repeats the last segment's value. The
        window shrinks at the ends, so the grades add up to the route's climb.
    """
    g = np.asarray(grid_m, dtype=np.float64)
    span = float(g[-1] - g[0])
    n = max(int(math.ceil(span / sample_m - 1e-9)), 2)
    fine = np.linspace(g[0], g[-1], n + 1)
    z = smooth_centered(np.interp(fine, distance_m, z_m),
                        int(round(window_m / (2.0 * (span / n)))))
    ds = np.diff(g)
    dz = np.diff(np.interp(g, fine, z))
    grade = dz / np.sqrt(np.maximum(ds**2 - dz**2, 1e-12 * ds**2))
    return np.append(grade, grade[-1])


def curve_speed(curvature_1pm, lateral_accel_mps2: float = LATERAL_ACCEL_MPS2,
                cap_mps: float = SPEED_CURVE_CAP_MPS) -> np.ndarray:
    """Curve speed ``v = sqrt(a_lat / |kappa|)`` [m/s], ``cap_mps`` where straight."""
    k = np.abs(np.asarray(curvature_1pm, dtype=np.float64))
    with np.errstate(divide="ignore"):
        v = np.sqrt(lateral_accel_mps2 / np.maximum(k, 1e-300))
    return np.minimum(v, cap_mps)


# --------------------------------------------------------------------------- cycles
def _check_positive(**kw):
    for key, value in kw.items():
        if value is not None and not (math.isfinite(value) and value > 0):
            raise InputError(f"cycle: {key} must be a finite number > 0, got {value}")


def cycle_from_polyline(
    polyline: RoutePolyline,
    *,
    step_m: float = 10.0,
    grade_window_m: float = GRADE_WINDOW_M,
    grade_max: float = GRADE_MAX,
    curvature_window_m: float = CURVATURE_WINDOW_M,
    lateral_accel_mps2: float = LATERAL_ACCEL_MPS2,
    speed_factor: float = 1.0,
    max_speed_mps: float | None = None,
    accel_mps2: float = ACCEL_COMFORT_MPS2,
    decel_mps2: float = DECEL_COMFORT_MPS2,
    stops=(),
    name: str | None = None,
    source: str = "",
    start_m: float = 0.0,
    end_m: float | None = None,
    depart_speed=None,
) -> OperatingCycle:
    """Resample a walked route on an event-exact distance grid (see the module docstring).

    Parameters are those of :func:`cycle_from_route` (without the route).
    """
    return _resample(polyline, step_m, grade_window_m, grade_max, curvature_window_m,
                     lateral_accel_mps2, speed_factor, max_speed_mps, accel_mps2, decel_mps2,
                     stops, name, source, stacklevel=3, start_m=start_m, end_m=end_m,
                     depart_speed=depart_speed)


def _resample(polyline, step_m, grade_window_m, grade_max, curvature_window_m,
              lateral_accel_mps2, speed_factor, max_speed_mps, accel_mps2, decel_mps2,
              stops, name, source, stacklevel, start_m=0.0, end_m=None, depart_speed=None):
    _check_positive(step_m=step_m, grade_max=grade_max, curvature_window_m=curvature_window_m,
                    lateral_accel_mps2=lateral_accel_mps2, speed_factor=speed_factor,
                    max_speed_mps=max_speed_mps, accel_mps2=accel_mps2, decel_mps2=decel_mps2)
    if not (math.isfinite(grade_window_m) and grade_window_m >= 0):
        raise InputError(f"cycle: grade_window_m must be >= 0, got {grade_window_m}")
    pl = polyline
    name = name or f"{pl.edges[0]}..{pl.edges[-1]}"
    where = source or name
    d = pl.distance_m
    start = float(start_m)
    end = pl.length_m if end_m is None else float(end_m)
    if not (0.0 <= start < end <= pl.length_m + 1e-6):
        raise InputError(f"{where}: the driven part of the route [{start:.1f}, {end:.1f}] m is empty "
                         f"or outside the route (0 .. {pl.length_m:.1f} m): check departPos/arrivalPos")
    length = end - start
    check_step(step_m, where)

    # the stops (route order, relative to the departure position)
    nodes = []
    for node in stops_to_nodes(pl, stops):
        s_node = node.distance_m - start
        if s_node < -1e-6:
            raise InputError(f"{where}: stop {node.id!r} at {node.distance_m:.1f} m of the route is "
                             f"before the departure position ({start:.1f} m, departPos)")
        if s_node > length + 1e-6:
            raise InputError(f"{where}: stop {node.id!r} at {node.distance_m:.1f} m is beyond the "
                             f"end of the drive ({end:.1f} m of the route, arrivalPos)")
        nodes.append(replace(node, distance_m=min(max(s_node, 0.0), length)))
    nodes = merge_close_nodes(tuple(nodes), NODE_MERGE_M)

    # lane speed of each span on the driven part, and where it changes
    spans = [(sp.start_m - start, sp.end_m - start, sp.speed_limit_mps) for sp in pl.spans
             if sp.end_m > start and sp.start_m < end]
    span_a = np.array([s[0] for s in spans], dtype=np.float64)
    span_b = np.array([s[1] for s in spans], dtype=np.float64)
    span_v = np.array([s[2] for s in spans], dtype=np.float64)
    if not (np.isfinite(span_v).all() and (span_v > 0).all()):
        raise InputError(f"{where}: a lane of the route has no positive speed")
    changes = span_a[1:][np.diff(span_v) != 0.0] if span_v.size > 1 else np.zeros(0)
    # the ends of every curve that can lower the target below the fastest lane speed
    profile = curvature_profile(d, pl.x_m, pl.y_m, curvature_window_m)
    cap = math.inf if max_speed_mps is None else max_speed_mps
    v_top = min(float(span_v.max()) * speed_factor, cap)
    curve_ends = profile.events(lateral_accel_mps2 / v_top**2, CURVE_STEP_M) - start
    stops_at = np.array([n.distance_m for n in nodes], dtype=np.float64)

    def lane_target(x):
        """The lane's target speed at route distances ``x`` (a stretch faster than 60 km/h gets
        longer segments, grid.stretch_step; curves that lower it are grid points anyway)."""
        k = np.clip(np.searchsorted(span_a, x, side="right") - 1, 0, span_v.size - 1)
        return np.minimum(span_v[k] * speed_factor, cap)

    grid = event_grid(length, step_m, np.concatenate([changes, curve_ends, stops_at,
                                                      stop_midpoints(stops_at)]), where,
                      speed_at=lane_target)
    n = grid.size
    at = grid + start                       # distances on the walked route
    seg = np.clip(np.searchsorted(d, at, side="right") - 1, 0, d.size - 1)
    edge_id = pl.edge_id[seg]

    # elevation at the points; the grade of each segment from the elevation smoothed on a
    # fine uniform grid (independent of the cycle's grid, so the step does not move it)
    elevation = np.interp(at, d, pl.z_m)
    grade = smoothed_grade(d, pl.z_m, at, grade_window_m)
    ds = np.diff(grid)
    steep = np.abs(grade) > grade_max
    if steep.any():
        k1 = int(np.argmax(steep))
        kw = int(np.argmax(np.abs(grade)))
        warnings.warn(
            f"{where}: |grade| > {grade_max} at {int(steep.sum())} grid point(s), clipped; "
            f"first at {grid[k1]:.0f} m (edge {edge_id[k1]}), steepest {grade[kw]:+.3f} at "
            f"{grid[kw]:.0f} m (edge {edge_id[kw]})", SumoNetworkWarning, stacklevel=stacklevel)
        grade = np.clip(grade, -grade_max, grade_max)

    # speed limit of each segment: the lowest lane speed on it (every change is a grid point;
    # a lane shorter than the merge distance of the grid's events still counts); at a point
    # the lower of its two segments
    seg_limit = np.full(n - 1, np.inf)
    lo = np.clip(np.searchsorted(grid, span_a, side="right") - 1, 0, n - 2)
    hi = np.clip(np.searchsorted(grid, span_b, side="left") - 1, 0, n - 2)
    for i, j, v in zip(lo.tolist(), hi.tolist(), span_v.tolist(), strict=True):
        if j >= i:
            np.minimum(seg_limit[i:j + 1], v, out=seg_limit[i:j + 1])
    limit = point_targets(np.append(np.nan, seg_limit), np.append(seg_limit, np.nan))

    # curvature: the largest on each segment; at a point the larger of its two segments
    seg_kappa = profile.segment_max(at, sample_m=min(0.25 * float(np.max(ds)), 0.5))
    left, right = np.append(0.0, seg_kappa), np.append(seg_kappa, 0.0)
    curvature = np.where(np.abs(left) >= np.abs(right), left, right)
    v_curve = curve_speed(curvature, lateral_accel_mps2)
    # the target that holds inside each segment (its lane speed, its curve speed)
    plateau = np.minimum(np.minimum(seg_limit * speed_factor, cap),
                         curve_speed(seg_kappa, lateral_accel_mps2))
    target = np.minimum(np.minimum(limit * speed_factor, cap), v_curve)
    target[0] = start_speed(depart_speed, float(target[0]), float(limit[0]), max_speed_mps, where)
    return OperatingCycle.from_event_grid(
        grid, target, grade, elevation, limit, nodes, True, accel_mps2, decel_mps2, name, source,
        plateau=plateau, curvature_1pm=curvature, speed_curve_mps=v_curve, edge_id=edge_id)


def cycle_from_route(
    net_or_path,
    edges=None,
    *,
    from_edge: str | None = None,
    to_edge: str | None = None,
    lane_index: int | None = None,
    vclass: str = "truck",
    step_m: float = 10.0,
    grade_window_m: float = GRADE_WINDOW_M,
    grade_max: float = GRADE_MAX,
    curvature_window_m: float = CURVATURE_WINDOW_M,
    lateral_accel_mps2: float = LATERAL_ACCEL_MPS2,
    speed_factor: float = 1.0,
    max_speed_mps: float | None = None,
    accel_mps2: float = ACCEL_COMFORT_MPS2,
    decel_mps2: float = DECEL_COMFORT_MPS2,
    stops=(),
    name: str | None = None,
    start_m: float = 0.0,
    end_m: float | None = None,
    depart_speed=None,
) -> OperatingCycle:
    """The operating cycle of a SUMO route (see the module docstring for the method).

    Parameters
    ----------
    net_or_path : sumolib.net.Net or str or os.PathLike
        The network, or its ``.net.xml[.gz]`` file (read once per process).
    edges : sequence of str or str, optional
        Route edge ids (a string is split at whitespace).
    from_edge, to_edge : str, optional
        Instead of ``edges``: the fastest path permitted for ``vclass``
        (:func:`sumo_bridge.network.resolve_route`, as SUMO's router routes a trip).
    lane_index : int, optional
        Preferred lane index (0 = rightmost); default the rightmost lane
        allowing ``vclass`` (:func:`sumo_bridge.network.route_polyline`).
    vclass : str
        SUMO vehicle class (``truck``).
    step_m : float
        Grid step [m].
    grade_window_m : float
        Span of the centred moving average of the elevation before the grade
        is taken [m]; 100 m removes the kinks of polylines and DEM noise
        but keeps real ramps (roads change grade over vertical curves of
        hundreds of metres).
    grade_max : float
        Bound of |grade| [-]; steeper values are clipped with a warning.
        0.15 is steeper than any road a 40 t truck is routed over.
    curvature_window_m : float
        Window of the mean curvature along curves longer than it [m]
        (:mod:`sumo_bridge.curvature`); turns shorter than it are measured
        over their own length. 30 m averages the 1 cm rounding of the
        network's coordinates on gentle curves.
    lateral_accel_mps2 : float
        Comfortable lateral acceleration in curves [m/s^2] (1.5: heavy
        trucks, whose rollover threshold is ~3-4 m/s^2).
    speed_factor : float
        Multiplies the lane speed limits (SUMO's ``speedFactor``) [-].
    max_speed_mps : float, optional
        Cap of the target speed [m/s] (e.g. the vehicle's ``maxSpeed``);
        None: no cap.
    accel_mps2, decel_mps2 : float
        Comfortable acceleration and deceleration of the driver's
        anticipation [m/s^2].
    stops : sequence of RouteStop or Node
        Stops in route order (:func:`stops_to_nodes`); the reference speed is
        0 at each stop's grid point.
    name : str, optional
        Cycle name (default ``"<first edge>..<last edge>"``).
    start_m, end_m : float, optional
        The driven part of the walked route [m] (SUMO's depart and arrival
        positions of the vehicle's front, as distances along the route,
        internal lanes included); the cycle's distance 0 is ``start_m`` and
        its end ``end_m`` (default the route's end), so that its length is
        SUMO's ``routeLength``. Stops are placed on the walked route and
        shifted with it.
    depart_speed : float or str, optional
        The speed at distance 0 (``v_ref[0]``, which the kernel starts at)
        [m/s], or a SUMO ``departSpeed`` word: ``max``, ``desired``, ``avg``
        and ``last`` give the target speed at the start (lane speed times
        ``speed_factor``, capped by ``max_speed_mps`` and the curve speed:
        on an empty road these are what SUMO inserts with), ``speedLimit``
        the lane's speed limit (capped by ``max_speed_mps``), ``random`` half
        the target speed (the mean of SUMO's draw). None or 0: from
        standstill. The driver's anticipation may lower it (a stop or a curve
        right after the start).

    Returns
    -------
    OperatingCycle
        With ``curvature_1pm``, ``speed_curve_mps`` and ``edge_id`` filled.

    Raises
    ------
    InputError
        Missing/corrupt network, unknown or unconnected edges, edges not
        allowing ``vclass``, stops off the route, bad parameters.

    Warns
    -----
    SumoNetworkWarning
        Flat network (no z); grades clipped at ``grade_max``.
    """
    source = ""
    if isinstance(net_or_path, (str, os.PathLike)):
        source = str(net_or_path)
        net = load_network(net_or_path)
    else:
        net = net_or_path
    try:
        ids = resolve_route(net, edges, from_edge, to_edge, vclass=vclass)
        pl = _route_polyline(net, ids, lane_index, vclass, stacklevel=3)
    except InputError as exc:
        raise InputError(f"{source}: {exc}" if source else str(exc)) from None
    return _resample(pl, step_m, grade_window_m, grade_max, curvature_window_m,
                     lateral_accel_mps2, speed_factor, max_speed_mps, accel_mps2, decel_mps2,
                     stops, name, source, stacklevel=3, start_m=start_m, end_m=end_m,
                     depart_speed=depart_speed)
