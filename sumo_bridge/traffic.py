"""Traffic-aware evaluation with libsumo: ``replay`` and ``coupled`` runs (see docs/traffic.md).

One driver
----------
The model's driver (:mod:`vehicle_model.driver`: the static cycle's reference
speed with limits, curve speeds, stops and anticipation, the comfortable
acceleration, a regeneration-aware braking rate) drives the evaluated truck
in every mode; SUMO only says what is safe (leaders, junctions, lights,
stops), so that without traffic the answer is that of ``--traffic none``.

Modes
-----
``replay``
    SUMO drives the scenario (background traffic, lights, stops, seeded);
    the evaluated truck's vehicle has the model driver's accel, decel,
    sigma 0 and speed factor, and its maximum speed follows the driver's
    reference speed ahead (curves). Its trajectory is mapped onto the
    route's distance grid as the reference speed and evaluated with the
    model. Standstills in traffic become nodes ``wait@<edge>``.
``coupled``
    Every step the truck is commanded what the model's driver wants,
    bounded by its powertrain at the current grade, mass and running SoC
    (:func:`vehicle_model.timestep.coupled_command`); SUMO applies
    ``min(command, safe speed)`` (speed mode
    :data:`sumo_bridge.traffic_loop.SPEED_MODE`). Slow trucks slow the
    traffic behind them. Charging stops are held for the time the mission
    model needs.

``driver="sumo"`` (CLI ``--driver sumo``) keeps the scenario's vType and
SUMO's driver for the truck.

In both modes the energy comes from the distance kernel run on the realised
trajectory (:func:`traffic_cycle`), so the figures are consistent with
``--traffic none``. :func:`compare_to_none` gives the table the CLI prints,
with the energy difference split into its causes (:func:`energy_causes`)
and the friction-brake energy that traffic forced (:func:`forced_friction_j`).

Distances along the route are those of :func:`sumo_bridge.network.route_polyline`
(``RoutePolyline.edge_start_m`` + lane position, internal junction lanes
included), i.e. the distances of the cycle built by ``cycle_from_route``.

libsumo runs one simulation per process; :func:`run_traffic` closes any
loaded simulation before it starts and always closes its own in ``finally``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from vehicle_model.cycle import Node, OperatingCycle
from vehicle_model.errors import InputError

__all__ = ["TruckRun", "run_traffic", "traffic_cycle", "evaluate_run", "compare_to_none", "MODES",
           "DRIVERS", "energy_causes", "forced_friction_j", "forced_friction_parts_j",
           "FORCED_DECEL_TOL_MPS2"]

#: a truck slower than this is standing [m/s]
STANDSTILL_MPS = 0.1
#: standstills closer than this many grid steps are one wait node [-]
WAIT_MERGE_STEPS = 2.0
#: a step braking harder than the driver's comfortable rate by more than this was forced [m/s^2]
FORCED_DECEL_TOL_MPS2 = 0.1


# --------------------------------------------------------------------------- results
@dataclass
class TruckRun:
    """One evaluated truck of a traffic run.

    Attributes
    ----------
    id : str
        SUMO vehicle id.
    mode : str
        ``replay`` or ``coupled``.
    status : str
        ``ok``, ``teleported``, ``removed``, ``stalled`` (coupled: released to
        SUMO's driver), ``not_departed``, ``not_arrived`` (unfinished by
        ``end``) or ``error``.
    error : str or None
        What went wrong (None when ``ok``).
    time_s, distance_m, speed_mps : numpy.ndarray
        The trajectory at every SUMO step: time [s], distance along the route
        (grid of ``base_cycle``) [m], speed [m/s].
    edge_id : numpy.ndarray of str
        Edge (internal ``:...`` on junctions) at each step.
    stopped : numpy.ndarray of bool
        At a scheduled SUMO stop.
    depart_s, arrival_s : float
        SUMO departure and arrival time [s] (NaN when missing).
    waits : list of dict
        Standstills in traffic: ``id`` (``wait@<edge>``), ``edge``, ``distance_m``,
        ``time_s`` (start) and ``duration_s``.
    base_cycle : OperatingCycle
        The static cycle of the route (``--traffic none``).
    cycle : OperatingCycle or None
        The cycle with the realised speed and the wait nodes (:func:`traffic_cycle`).
    vehicle, soc_initial
        The vehicle model and start SoC used for evaluation (None if unknown).
    stop_durations_s : dict
        Coupled mode: node id -> the extended SUMO stop duration [s] (charging).
    collisions : int
        Collisions SUMO reported in the whole simulation.
    notes : list of str
        Non-fatal remarks (e.g. a charging stop that could not be extended).
    loop_wall_s : float
        Wall time of the SUMO step loop incl. our per-step work [s] (benchmarks).
    accel_max_mps2, soc, speed_command_mps : numpy.ndarray or None
        Coupled mode: the powertrain's acceleration bound used for the next
        step [m/s^2], the running SoC estimate [-] and the model driver's
        speed command [m/s] at each step.
    odometer_m : numpy.ndarray
        SUMO's odometer (``vehicle.getDistance``) at each step [m].
    driver : str
        ``model`` (the model's driver) or ``sumo`` (the scenario's vType).
    decel_mps2, speed_factor : float
        The model driver's braking rate given to SUMO (vType ``decel``)
        [m/s^2] and the speed factor of the static cycle [-].
    resolved_cycle : OperatingCycle or None
        The static cycle of the resolved route when SUMO drove another one.
    friction_forced_j, friction_time_j : float
        Friction-brake energy of the steps braked harder than the driver's
        comfortable rate (forced by SUMO's safe speed), and of all steps, by
        :func:`forced_friction_j` [J] (NaN without a vehicle model).
    friction_forced_extra_j : float
        Of ``friction_forced_j``, the part beyond what braking those steps at the
        driver's rate would have sent to the friction brake [J]
        (:func:`forced_friction_parts_j`; ~0 for a diesel: its friction brake takes
        all its braking at any rate): the cause "forced braking" of :func:`energy_causes`.
    mission_traffic : vehicle_model.mission.MissionResult or None
        The mission on ``cycle`` with the run's own ``vehicle`` and
        ``soc_initial``, once :func:`compare_to_none` evaluated it (the CLI
        reuses it instead of simulating the traffic cycle a second time).
    vtype : str or None
        The vType the scenario's reading resolved for the truck (a distribution's
        drawn member); a truck SUMO inserts with another type is not tracked
        (status ``other_vtype``).
    ballistic : bool
        SUMO moved the vehicles with ``--step-method.ballistic`` (a sample's speed is
        the speed at its time); else Euler's update, SUMO's default (the speed over the
        step that ends at the sample), see :func:`traffic_cycle`.
    until_s, depart_nominal_s : dict, float or None
        The stops' ``until`` (node id -> absolute time [s]) and the truck's
        ``depart`` [s] from the scenario: the ``none`` mission dwells until then, as
        the static evaluation does (:func:`sumo_bridge.scenario.mission_until`).
    """

    id: str
    mode: str
    status: str = "ok"
    error: str | None = None
    time_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    distance_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    speed_mps: np.ndarray = field(default_factory=lambda: np.zeros(0))
    edge_id: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=object))
    stopped: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    depart_s: float = math.nan
    arrival_s: float = math.nan
    waits: list = field(default_factory=list)
    base_cycle: OperatingCycle | None = None
    cycle: OperatingCycle | None = None
    vehicle: object = None
    soc_initial: float | None = None
    accel_max_mps2: np.ndarray | None = None
    soc: np.ndarray | None = None
    stop_durations_s: dict = field(default_factory=dict)
    collisions: int = 0
    notes: list = field(default_factory=list)
    loop_wall_s: float = math.nan
    stall_distance_m: float = math.nan
    speed_command_mps: np.ndarray | None = None
    odometer_m: np.ndarray | None = None
    driver: str = "model"
    decel_mps2: float = 0.5
    speed_factor: float = 1.0
    resolved_cycle: OperatingCycle | None = None
    friction_forced_j: float = math.nan
    friction_forced_extra_j: float = math.nan
    friction_time_j: float = math.nan
    mission_traffic: object = None
    vtype: str | None = None
    until_s: dict = field(default_factory=dict)
    depart_nominal_s: float | None = None
    ballistic: bool = False

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def wait_time_s(self) -> float:
        """Total standstill time in traffic [s]."""
        return float(sum(w["duration_s"] for w in self.waits))

    def trajectory_frame(self):
        """The trajectory as a pandas DataFrame (unit-suffixed columns)."""
        import pandas as pd

        data = {"time_s": self.time_s, "distance_m": self.distance_m, "speed_mps": self.speed_mps,
                "edge_id": self.edge_id, "stopped": self.stopped}
        if self.accel_max_mps2 is not None:
            data["accel_max_mps2"] = self.accel_max_mps2
        if self.soc is not None:
            data["soc"] = self.soc
        if self.speed_command_mps is not None:
            data["speed_command_mps"] = self.speed_command_mps
        return pd.DataFrame(data)


# --------------------------------------------------------------------------- distance map
class _RouteMap:
    """Lane id + route index + lane position -> distance along the cycle [m].

    Distances on the walked route (internal junction lanes included) minus
    the cycle's start (SUMO's depart position), clipped to the cycle.
    """

    def __init__(self, polyline, start_m: float = 0.0, length_m: float | None = None):
        self.normal = []          # (start_m, length_m) per route index
        self.internal = {}        # (route index before the junction, lane id) -> (start_m, length_m)
        self.route_length_m = polyline.length_m
        self.start_m = float(start_m)
        self.length_m = polyline.length_m - self.start_m if length_m is None else float(length_m)
        self.edges = tuple(polyline.edges)
        self.rebuild = None
        i = -1
        for span in polyline.spans:
            if span.internal:
                self.internal[(i, span.lane_id)] = (span.start_m, span.length_m)
            else:
                i += 1
                self.normal.append((span.start_m, span.length_m))

    def span(self, lane_id, route_index):
        """``(start_m, length_m)`` of the lane at this route index along the walked route.

        An internal lane the walk did not take (another lane of the junction)
        spans the gap between the edge before and the edge after it.
        """
        ri = min(max(route_index, 0), len(self.normal) - 1)
        if lane_id.startswith(":"):
            hit = self.internal.get((ri, lane_id))
            if hit is not None:
                return hit
            start, length = self.normal[ri]
            nxt = self.normal[ri + 1][0] if ri + 1 < len(self.normal) else self.route_length_m
            return start + length, max(nxt - start - length, 0.0)
        return self.normal[ri]

    def distance(self, lane_id, route_index, pos):
        """Distance along the cycle [m] of a lane position (one sample)."""
        start, length = self.span(lane_id, route_index)
        d = start + min(max(pos, 0.0), length) - self.start_m
        return min(max(d, 0.0), self.length_m)


def _find_waits(run, dt):
    """Standstills in traffic (not at a scheduled stop, not before the first move) -> list of dict.

    A standstill near the route's start or end is a wait too: a truck SUMO inserts moving
    (departSpeed avg/max) may stop a few metres later at its first junction, another may stand
    behind a leader just before its arrival; both are in SUMO's trip time (before, standstills
    within two grid steps of the ends were dropped: an outside trial's replay trip time was
    281 s where SUMO's tripinfo said 555 s, with a 275 s wait 10 m after the insertion).
    """
    base = run.base_cycle
    step = base.step_m
    stand = (run.speed_mps < STANDSTILL_MPS) & ~run.stopped
    # standing before the first movement is a departure delay, not a wait
    moving = np.nonzero(run.speed_mps >= STANDSTILL_MPS)[0]
    if moving.size:
        stand[: moving[0]] = False
    node_m = np.array([n.distance_m for n in base.nodes])
    waits = []
    i, n = 0, stand.size
    while i < n:
        if not stand[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and stand[j + 1]:
            j += 1
        d = float(run.distance_m[i])
        dur = (j - i + 1) * dt
        near = np.abs(node_m - d) <= WAIT_MERGE_STEPS * step
        if near.any():
            # queueing for a stop (the stopping place occupied, the truck before it still there):
            # the stop's own standstill (traffic_cycle adds it to the stop's service time)
            k = int(np.argmin(np.where(near, np.abs(node_m - d), np.inf)))
            edge = str(run.edge_id[i])
            waits.append({"id": f"queue@{edge}", "edge": edge, "distance_m": d, "time_s": float(run.time_s[i]),
                          "duration_s": dur, "stop_m": float(node_m[k])})
        elif waits and "stop_m" not in waits[-1] and d - waits[-1]["distance_m"] <= WAIT_MERGE_STEPS * step:
            waits[-1]["duration_s"] += dur              # creeping in a queue: one node
        else:
            edge = str(run.edge_id[i])
            waits.append({"id": f"wait@{edge}", "edge": edge, "distance_m": d,
                          "time_s": float(run.time_s[i]), "duration_s": dur})
        i = j + 1
    return waits


# --------------------------------------------------------------------------- cycle
def traffic_cycle(base_cycle: OperatingCycle, run) -> OperatingCycle:
    """The static cycle with the realised speed as reference and the waits as nodes.

    Parameters
    ----------
    base_cycle : OperatingCycle
        The route's static cycle (grade, elevation, limits and the real stops
        as nodes with their own parameters are kept).
    run : TruckRun
        Its trajectory (``distance_m``, ``speed_mps``) and ``waits``.

    Returns
    -------
    OperatingCycle
        ``speed_ref_mps(s)`` = the trajectory's speed interpolated at each grid
        distance over the moving samples (distance strictly increasing), each
        sample's speed placed in the middle of the step that ends there (SUMO's
        Euler update moves a step at the speed of its end; with
        ``--step-method.ballistic``, ``run.ballistic``, at the sample itself) and
        ``v^2`` interpolated linearly in distance (the kernel's segments have a
        constant acceleration, so a grid point between two samples does not change
        the time between them); every standstill in traffic becomes
        ``Node(id="wait@<edge>", service_time_s=<wait s>)`` at the standstill's
        position, a grid point (the cycle allows v_ref = 0 only at nodes); no
        anticipation (the replayed speed already anticipates) except that it
        slows no faster than :data:`REPLAY_DECEL_MAX_MPS2` (SUMO's last step
        into a standstill covers no distance); the end speed is the truck's own;
        elevation, curvature and edges are the static cycle's.

        Time at a standstill: the kernel's speed is continuous, SUMO's Euler
        speed jumps at a step's start. Reaching the standstill from the last
        moving step's middle and leaving it to the first moving step's middle
        takes the kernel one step each (half a step's distance at half the
        step's speed), where SUMO took half a step each: the node's service time
        is SUMO's standing time less that step (:func:`_standstill_excess_s`; a sample
        creeping below 0.1 m/s counts as standing and has no knot), so
        that the trip time is SUMO's (before, ~1.5 s too long per standstill:
        an outside trial on DLR-TS port_cologne, +6.5 s per truck on average).
    """
    d = np.asarray(run.distance_m, dtype=np.float64)
    v = np.asarray(run.speed_mps, dtype=np.float64)
    if d.size < 2:
        raise InputError(f"{run.id}: trajectory too short to build a cycle ({d.size} samples)")
    # SUMO's default (Euler) update moves x(t+dt) = x(t) + v(t+dt) dt: a sample's speed is the
    # speed over the step that ends there, so it belongs to the step's middle; the kernel then
    # takes SUMO's time for the step (dt = ds / v)
    # a standing sample (v < STANDSTILL_MPS: creeping counts) has no knot: its time is its node's
    inc = (np.diff(d) > 1e-6) & (v[1:] >= STANDSTILL_MPS)
    ballistic = bool(getattr(run, "ballistic", False))
    mid = d[1:] if ballistic else 0.5 * (d[:-1] + d[1:])
    xs = np.concatenate([[d[0]], mid[inc], [d[-1]]])
    vs = np.concatenate([[v[0]], v[1:][inc], [v[-1]]])
    t = np.asarray(run.time_s, dtype=np.float64)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    excess = functools.partial(_standstill_excess_s, xs, vs, dt, 0.0 if ballistic else dt)
    waits = []
    for w in run.waits:
        if "stop_m" not in w:
            x = min(w["distance_m"], base_cycle.length_m)
            waits.append(Node(distance_m=x, service_time_s=max(w["duration_s"] - excess(x), 0.0), id=w["id"]))
    nodes = _stops_where_served(base_cycle.nodes, d, getattr(run, "stopped", None), t, dt,
                                [w for w in run.waits if "stop_m" in w], excess) + tuple(waits)
    # the standstills are grid points and knots at rest (v_ref = 0 there)
    stand_m = np.array([n.distance_m for n in nodes if n.distance_m > xs[0] and n.distance_m < xs[-1]])
    if stand_m.size:
        xs, vs = _with_rests(xs, vs, stand_m)
    grid, seg = _slow_grid(base_cycle.distance_m, xs, vs, base_cycle.step_m / max(dt, 1e-3), stand_m)
    v_ref = np.sqrt(np.interp(grid, xs, vs * vs))
    v_ref[0] = 0.0 if base_cycle.speed_ref_mps[0] <= 0 else v_ref[0]
    # the truck's own end speed (it may arrive slower than the static cycle's end target)
    v_ref[-1] = min(float(base_cycle.speed_ref_mps[-1]), float(vs[-1]))
    # SUMO's Euler update stops a truck within one step at no distance: a reference that
    # slows faster than REPLAY_DECEL_MAX_MPS2 brakes earlier (no faster than a truck's brakes
    # hold, Eq. 5), so the kernel follows it and ends each standstill at rest
    v_ref = _brake_feasible(grid, v_ref, [n.distance_m for n in nodes])
    cyc = OperatingCycle.from_arrays(
        grid, v_ref, np.zeros(grid.size), speed_limit_mps=base_cycle.speed_limit_mps[seg], nodes=nodes,
        step_m=None, anticipate=False, name=f"{base_cycle.name}@{run.mode}", source=base_cycle.source)
    # the static cycle's own grade and elevation (the network's, accepted there; the input
    # checks of from_arrays are for user tables and would refuse a steep junction lane); a
    # point added inside a segment has that segment's grade, curvature and edge
    opt = {k: (None if getattr(base_cycle, k) is None else getattr(base_cycle, k)[seg])
           for k in ("grade", "curvature_1pm", "speed_curve_mps", "edge_id")}
    opt["elevation_m"] = np.interp(grid, base_cycle.distance_m, base_cycle.elevation_m)
    return replace(cyc, **opt)


#: the shortest segment a point added for a slow sample makes [m]
SLOW_GRID_MIN_M = 0.02


def _standstill_excess_s(xs, vs, dt, fallback, p) -> float:
    """The time the kernel takes at a standstill at ``p`` beyond SUMO's [s] (:func:`traffic_cycle`).

    ``xs, vs``: the moving knots (no standing sample among them); SUMO took ``n dt``
    standing (the node's counted time) plus one step between the last knot before the
    standstill and the first after it (Euler: from the middle of the last moving step
    to the middle of the first; ballistic: from the last moving sample to the first). The
    kernel reaches ``p`` from the knot before at constant deceleration and leaves it to the
    knot after at constant acceleration: ``2 (p - x_in) / v_in + 2 (x_out - p) / v_out``.
    The excess is that less ``dt`` (Euler without creeping: one step; ballistic: the time
    moved within the step the truck stopped in; a truck creeping while it "stands"
    (v < :data:`STANDSTILL_MPS`) adds its creep's distance). ``fallback`` where a knot on
    either side is missing or at rest.
    """
    k = int(np.searchsorted(xs, p))
    i, j = k - 1, k
    while i >= 0 and xs[i] > p - SLOW_GRID_MIN_M:
        i -= 1
    while j < xs.size and xs[j] < p + SLOW_GRID_MIN_M:
        j += 1
    if i < 0 or j >= xs.size or vs[i] <= 0.0 or vs[j] <= 0.0:
        return fallback
    return 2.0 * (p - xs[i]) / vs[i] + 2.0 * (xs[j] - p) / vs[j] - dt


def _with_rests(xs, vs, stand_m):
    """The knots ``xs, vs`` with a knot at rest (v = 0) at each standstill ``stand_m`` and none
    closer to it than :data:`SLOW_GRID_MIN_M` (a stop node placed short of where SUMO's truck
    stood, :func:`_stops_where_served`)."""
    stand_m = np.unique(stand_m)
    k = np.searchsorted(stand_m, xs)
    left = stand_m[np.clip(k - 1, 0, stand_m.size - 1)]
    right = stand_m[np.clip(k, 0, stand_m.size - 1)]
    near = np.minimum(np.abs(xs - left), np.abs(xs - right)) < SLOW_GRID_MIN_M
    near[0] = near[-1] = False
    x = np.concatenate([xs[~near], stand_m])
    vv = np.concatenate([vs[~near], np.zeros(stand_m.size)])
    order = np.argsort(x, kind="stable")
    return x[order], vv[order]


def _slow_grid(grid, xs, vs, below_mps, fixed=()):
    """The static cycle's grid with a point at every sample slower than ``below_mps`` (at
    least :data:`SLOW_GRID_MIN_M` from the others) and at each of ``fixed`` (the standstills:
    they win over a slow sample closer than that), and for each point the index of the
    static grid's segment (or point) it lies in.

    :func:`traffic_cycle` passes the speed at which SUMO's samples are one grid step apart
    (``step_m / dt``: 10 m/s at 10 m and 1 s), so that the cycle keeps every sample that is
    closer to the next than the grid: the kernel's time over a segment, ``2 ds / (v0 + v1)``,
    needs the speeds the truck had in it. On the 10 m grid alone a truck creeping in a
    queue (0.1 m/s at one grid point, 1-2 m/s between) took ``ds / 0.06 m/s`` over a segment
    it crossed in seconds (an outside trial on DLR-TS bologna/acosta: 1.97 h for a 2.2 km
    trip SUMO drove in 811 s), and urban energies were 0.4-0.5 % below those with every
    sample (now within 0.05 %).
    """
    slow = (vs >= STANDSTILL_MPS) & (vs < below_mps)
    pts = xs[slow]
    fixed = np.asarray(fixed, dtype=np.float64)
    if fixed.size:
        pts = np.concatenate([fixed, pts])     # (no slow knot is that close to one: _with_rests)
    pts = pts[(pts > grid[0] + SLOW_GRID_MIN_M) & (pts < grid[-1] - SLOW_GRID_MIN_M)]
    if pts.size:
        k = np.searchsorted(grid, pts)
        pts = pts[np.minimum(pts - grid[k - 1], grid[k] - pts) >= SLOW_GRID_MIN_M]
        pts = np.unique(pts)
        if pts.size > 1 and np.any(np.diff(pts) < SLOW_GRID_MIN_M):    # (rare: samples ~0.1 m apart)
            keep = np.ones(pts.size, dtype=bool)
            last = pts[0]
            for i in range(1, pts.size):           # greedy: each kept point SLOW_GRID_MIN_M after the last
                if pts[i] - last < SLOW_GRID_MIN_M:
                    keep[i] = False
                else:
                    last = pts[i]
            pts = pts[keep]
    if not pts.size:
        return grid, np.arange(grid.size)
    new = np.union1d(grid, pts)
    seg = np.minimum(np.searchsorted(grid, new, side="right") - 1, grid.size - 1)
    return new, seg


#: a SUMO stop served within this distance before (or at) a node of the static cycle is that
#: node's stop [m] (an assumption: longer than a queue of trucks in one stopping place)
STOP_SNAP_M = 200.0


def _stops_where_served(nodes, dist_m, stopped, time_s=None, dt=1.0, queues=(), excess=None) -> tuple:
    """The static cycle's nodes, each where and as long as SUMO's truck stood for it.

    SUMO parks a truck anywhere in a stop's range: behind another vehicle in the
    same stopping place (the second truck at a charging station stands a truck
    length before the first), or short of the node's position. The traffic
    cycle's node (``v_ref = 0``, the dwell, the charging, the mass change) goes
    where the trajectory stood at the stop (the last sample of each run of
    samples at a scheduled stop, SUMO's stop state), when that is at most
    :data:`STOP_SNAP_M` before the nearest node not yet matched (or at it);
    otherwise the node stays. Without this the reference stood twice, once where
    SUMO stopped and once at the node, and rose from 0 within a grid step after it.

    With ``time_s`` (the samples' times [s], SUMO's step ``dt`` [s]) the matched
    node's service time is the time SUMO held the truck there (its stopped samples; SUMO may hold a
    truck past a stop's ``until``, e.g. trucks leaving a parking area one by
    one), so the mission dwells ``max(loading, SUMO's stop, charging)`` (Eq. 27).
    The time the truck queued for a stop (``queues``: :func:`_find_waits`'
    standstills near a node, not yet at it) is added to that stop's service
    time: it stood there either way (a charger's time may overlap it). ``excess(x)``: the time
    the kernel takes at a standstill at ``x`` beyond SUMO's (:func:`_standstill_excess_s`),
    taken off the matched node's service time.
    """
    nodes = tuple(nodes)
    if not nodes:
        return nodes
    node_m = np.array([n.distance_m for n in nodes], dtype=np.float64)
    queued = np.zeros(len(nodes))                                # per node: the time queued for it [s]
    for w in queues:
        queued[int(np.argmin(np.abs(node_m - w["stop_m"])))] += w["duration_s"]
    service = [n.service_time_s + q for n, q in zip(nodes, queued, strict=True)]
    where = list(node_m)
    if stopped is not None and len(stopped) == len(dist_m) and np.any(stopped):
        at = np.flatnonzero(np.asarray(stopped, dtype=bool))
        last = np.r_[np.diff(at) > 1, True]
        ends, starts = at[last], at[np.r_[True, last[:-1]]]      # each stopped run's last and first
        timed = time_s is not None and len(time_s) == len(dist_m)
        moved = set()
        for i0, i1 in zip(starts, ends, strict=True):
            x = dist_m[i1]
            gap = node_m - x                                   # >= 0: the node lies ahead of the truck
            order = [j for j in np.argsort(np.abs(gap)) if j not in moved and -1.0 <= gap[j] <= STOP_SNAP_M]
            if order:
                j = int(order[0])
                moved.add(j)
                where[j] = min(x, node_m[j])
                if timed:
                    held = float(time_s[i1] - time_s[i0] + dt) + queued[j]
                    service[j] = max(held - (excess(where[j]) if excess is not None else 0.0), 0.0)
    out = [replace(n, distance_m=float(x), service_time_s=float(ts))
           for n, x, ts in zip(nodes, where, service, strict=True)]
    return tuple(sorted(out, key=lambda n: n.distance_m))


#: the hardest deceleration a replayed reference asks for [m/s^2] (an assumption, below the
#: 5 m/s^2 service-brake bound of the presets, UN ECE R13)
REPLAY_DECEL_MAX_MPS2 = 4.0


def _brake_feasible(grid, v_ref, stops_m):
    """The largest reference below ``v_ref`` that slows at most at :data:`REPLAY_DECEL_MAX_MPS2`
    towards every lower value ahead, 0 at the stops (backward pass of the anticipation rule,
    :func:`vehicle_model.cycle_grid.anticipate_on_grid`, without its acceleration limit)."""
    from vehicle_model.cycle_grid import anticipate_on_grid
    from vehicle_model.grid import nearest_index

    v = np.array(v_ref, dtype=np.float64)
    if len(stops_m):
        v[nearest_index(grid, np.asarray(stops_m, dtype=np.float64))] = 0.0
    return anticipate_on_grid(v, grid, np.inf, REPLAY_DECEL_MAX_MPS2)   # no acceleration limit


# --------------------------------------------------------------------------- forced braking
def forced_friction_j(run: TruckRun, vehicle=None) -> tuple[float, float]:
    """Friction-brake energy of the steps traffic forced, and of all steps [J]
    (:func:`forced_friction_parts_j`'s first two)."""
    return forced_friction_parts_j(run, vehicle)[:2]


def forced_friction_parts_j(run: TruckRun, vehicle=None) -> tuple[float, float, float]:
    """Friction-brake energy that traffic forced, of all steps, and the forced part beyond the
    driver's own rate, on the realised trajectory [J].

    Every SUMO step of the trajectory is split with the kernel's equations
    (:func:`vehicle_model.timestep.trajectory_friction_j`: Eq. 1 with the
    step's mean deceleration, regeneration up to Eqs. 15-16's limits, the
    friction brake the rest). *Forced* are the steps braked harder than the
    model's driver ever brakes by itself (its comfortable rate
    :data:`vehicle_model.driver.DECEL_COMFORT_MPS2` plus
    :data:`FORCED_DECEL_TOL_MPS2`): only SUMO's safe speed (a leader braking,
    a light turning red, a junction) demands that.

    The third figure is what the forced steps cost beyond braking at the driver's
    rate: each forced step's friction less its braking work times the friction
    share of braking from the same speed at that rate
    (:func:`vehicle_model.timestep.trajectory_friction_parts_j`). A diesel's
    friction brake takes all its braking at any rate (no regeneration), so braking
    hard for a red light costs it nothing beyond the stop itself (stop-and-go); a
    BEV's forced friction is all extra while its driver's rate stays within the
    regeneration limits. Before, the cause "forced braking" was the whole forced
    friction, and stop-and-go went negative for diesels that braked hard (an outside
    trial on DLR-TS port_cologne: -5.7 kWh stop-and-go against +14.3 kWh forced).

    Returns
    -------
    (forced_j, total_j, extra_j) : (float, float, float)
        NaN, NaN, NaN without a vehicle model or trajectory.
    """
    from vehicle_model import kernel as K
    from vehicle_model.driver import DECEL_COMFORT_MPS2
    from vehicle_model.simulate import pack_parameters
    from vehicle_model.timestep import trajectory_friction_parts_j

    vehicle = vehicle if vehicle is not None else run.vehicle
    c = run.base_cycle
    if vehicle is None or c is None or run.speed_mps.size < 2:
        return math.nan, math.nan, math.nan
    p = pack_parameters(vehicle, run.soc_initial, float(c.speed_ref_mps[0]))
    k = np.clip(np.searchsorted(c.distance_m, run.distance_m, side="right") - 1, 0, c.n_points - 2)
    mass = p[K.P_MASS0] + c.mass_delta_profile_kg()
    v = np.ascontiguousarray(run.speed_mps, dtype=np.float64)
    dt = np.diff(run.time_s, append=run.time_s[-1])
    grade, mass = np.ascontiguousarray(c.grade[k]), np.ascontiguousarray(mass[k])
    fric, extra = trajectory_friction_parts_j(p, v, dt, grade, mass, float(p[K.P_SOC0]), DECEL_COMFORT_MPS2)
    with np.errstate(invalid="ignore", divide="ignore"):
        decel = np.where(dt > 0, -np.diff(v, append=v[-1]) / np.where(dt > 0, dt, 1.0), 0.0)
    forced = decel > DECEL_COMFORT_MPS2 + FORCED_DECEL_TOL_MPS2
    return float(fric[forced].sum()), float(fric.sum()), float(extra[forced].sum())


# --------------------------------------------------------------------------- evaluation
def _evaluate(vehicle, cycle, soc_initial, trace=True, until_s=None, depart_s=None):
    """Mission summary and result (:func:`vehicle_model.mission.simulate_mission`; with ``until_s``
    the stops with ``until`` dwell until then, :func:`sumo_bridge.scenario.mission_until`)."""
    from sumo_bridge.scenario import mission_until

    res = mission_until(vehicle, cycle, until_s, depart_s, soc_initial, trace)
    return res.to_dict(), res


def _energy_kwh(summary):
    return (summary.get("fuel_energy_kwh")
            or summary.get("energy_breakdown_j", {}).get("fuel", 0.0) / 3.6e6
            + summary.get("electric_energy_kwh", 0.0))


def energy_causes(none: dict, traffic: dict, forced_friction_j: float = 0.0,
                  none_on_sumo_route: dict | None = None) -> dict:
    """Split the energy difference traffic - none into its causes [kWh] (docs/traffic.md).

    At the wheel the traction work is ``aero + rolling + potential + kinetic +
    braking`` (the kernel's energy balance, Eq. 2 integrated), so a traffic
    run needs more traction exactly by the differences of these terms. Each
    wheel joule costs the input energy ``k`` of the ``none`` mission
    (``(E + R) / traction``, ``E`` = fuel energy (LHV) + net battery energy,
    ``R`` = regenerated into the packs), and the extra regeneration ``dR``
    comes back:

    * ``route``: SUMO drove another route (``E_none`` on SUMO's route minus
      on the resolved one) plus ``k`` x the rolling and potential differences
      on the grid;
    * ``ends`` (start and end speed): ``k`` x the kinetic difference, i.e.
      ``1/2 m (v_end^2 - v_start^2)`` of the two runs: SUMO inserted the truck
      slower (or faster) than its ``departSpeed``, or it left the network at
      another speed (the static cycle starts at ``departSpeed`` for free);
    * ``stop_go`` (waiting, stop-and-go): ``k (d braking - F_forced) - dR``,
      the kinetic energy braked away at extra standstills and slow-downs and
      regained, less what regeneration recovered (the model burns nothing
      while standing);
    * ``forced_braking``: ``k F_forced``, the friction-brake energy of the
      steps SUMO's safe speed forced beyond what braking them at the driver's
      rate would have cost (``forced_friction_j``: the third figure of
      :func:`forced_friction_parts_j`);
    * ``speed``: ``k`` x the aerodynamic difference (different speeds; the
      rolling resistance of Eq. 2 does not depend on the speed);
    * ``other``: the rest (the powertrain at other operating points:
      efficiency, SoC windows, power limits).

    Returns
    -------
    dict
        ``route_kwh, ends_kwh, stop_go_kwh, forced_braking_kwh, speed_kwh, other_kwh``
        (their sum is ``E_traffic - E_none``).
    """
    base = none_on_sumo_route if none_on_sumo_route is not None else none
    bn, bt = base.get("energy_breakdown_j", {}), traffic.get("energy_breakdown_j", {})
    e_none, e_base, e_tr = _energy_kwh(none), _energy_kwh(base), _energy_kwh(traffic)
    r_n, r_t = bn.get("regenerated", 0.0) / 3.6e6, bt.get("regenerated", 0.0) / 3.6e6
    trac = bn.get("traction", 0.0)
    k = (e_base + r_n) / trac if trac > 0 else 0.0            # kWh of input per J at the wheel

    def d(term):
        return bt.get(term, 0.0) - bn.get(term, 0.0)

    forced = forced_friction_j if forced_friction_j == forced_friction_j else 0.0   # NaN -> 0
    forced = min(max(forced, 0.0), max(bt.get("friction_brake", 0.0), 0.0))
    out = {"route_kwh": (e_base - e_none) + k * (d("rolling") + d("potential")),
           "ends_kwh": k * d("kinetic"),
           "stop_go_kwh": k * (d("braking") - forced) - (r_t - r_n),
           "forced_braking_kwh": k * forced,
           "speed_kwh": k * d("aero")}
    out["other_kwh"] = (e_tr - e_none) - sum(out.values())
    return out


def evaluate_run(run: TruckRun, vehicle=None, soc_initial=None, trace: bool = False) -> dict:
    """Evaluate one truck with and without traffic.

    Parameters
    ----------
    run : TruckRun
    vehicle, soc_initial : optional
        Override the run's vehicle model / start SoC [-].
    trace : bool
        Build the trace of the traffic mission (the ``none`` missions have none).

    Returns
    -------
    dict
        ``none`` and ``traffic`` (mission summaries), ``traffic_result`` (the
        traffic :class:`~vehicle_model.mission.MissionResult`), ``none_sumo_route``
        (the static mission on SUMO's route when it differs, else None),
        ``shortfall`` (the model's speed below the realised speed at most:
        ``max_mps``), ``sumo_trip_time_s``.
    """
    vehicle = vehicle if vehicle is not None else run.vehicle
    soc = soc_initial if soc_initial is not None else run.soc_initial
    if vehicle is None:
        raise InputError(f"{run.id}: no vehicle model (vType param truck_energy.vehicle, --vehicle "
                         "or --vehicle-map)")
    static = run.resolved_cycle if run.resolved_cycle is not None else run.base_cycle
    none, _ = _evaluate(vehicle, static, soc, trace=False, until_s=run.until_s, depart_s=run.depart_nominal_s)
    out = {"none": none, "traffic": None, "traffic_result": None, "shortfall": None, "none_sumo_route": None,
           "sumo_trip_time_s": run.arrival_s - run.depart_s}
    if run.resolved_cycle is not None:
        out["none_sumo_route"], _ = _evaluate(vehicle, run.base_cycle, soc, trace=False, until_s=run.until_s,
                                              depart_s=run.depart_nominal_s)
    if run.ok and run.cycle is not None:
        traffic, out["traffic_result"] = _evaluate(vehicle, run.cycle, soc, trace=trace)
        out["traffic"] = traffic
        out["shortfall"] = {"max_mps": float(traffic.get("max_speed_shortfall_mps") or 0.0)}
    return out


class _SerialKernels:
    """numba's threads set to 1 while many one-truck missions run (the parallel kernel's thread
    start-up and sync cost ~10 ms per mission on a loaded 2-core machine, the mission ~0.2 ms)."""

    def __enter__(self):
        try:
            import numba

            self.n = numba.get_num_threads()
            numba.set_num_threads(1)
        except (ImportError, ValueError, RuntimeError):
            self.n = None
        return self

    def __exit__(self, *exc):
        if self.n is not None:
            import numba

            numba.set_num_threads(self.n)
        return False


def _friction(summary):
    b = summary.get("energy_breakdown_j", {})
    fr, br = b.get("friction_brake", 0.0), b.get("braking", 0.0)
    return fr / 3.6e6, (fr / br if br > 0 else math.nan)


def compare_to_none(runs: dict, vehicles: dict | None = None, soc_initial: dict | None = None,
                    trace: bool = False):
    """Per truck: traffic run vs ``--traffic none`` (energy, time, stops, braking, causes), as a table.

    Parameters
    ----------
    runs : dict of str -> TruckRun
        From :func:`run_traffic`.
    vehicles, soc_initial : dict, optional
        Override the runs' vehicle models / start SoC.
    trace : bool
        Build the traffic missions' traces: a run without overrides keeps its
        mission in ``TruckRun.mission_traffic`` (the CLI's evaluation of the
        traffic cycle, which then is not simulated again).

    Returns
    -------
    pandas.DataFrame
        One row per truck: ``truck, mode, driver, status, error, vehicle,
        energy_none_kwh, energy_traffic_kwh, energy_delta_pct, fuel_none_l,
        fuel_traffic_l, electric_none_kwh, electric_traffic_kwh,
        trip_time_none_s, trip_time_traffic_s, time_delta_s,
        time_on_road_none_s, time_on_road_traffic_s, sumo_trip_time_s,
        stops_none, stops_traffic, waits, wait_time_s, charging_time_traffic_s,
        feasible_traffic, speed_shortfall_max_mps,
        friction_none_kwh, friction_traffic_kwh, friction_share_none,
        friction_share_traffic`` (friction brake / all braking at the wheel),
        ``friction_forced_kwh`` (:func:`forced_friction_j`) and the causes of
        the energy difference (:func:`energy_causes`): ``delta_route_kwh, delta_ends_kwh,
        delta_stop_go_kwh, delta_forced_braking_kwh, delta_speed_kwh,
        delta_other_kwh``. ``energy_*_kwh`` is fuel energy (LHV) + battery energy.
    """
    import pandas as pd

    with _SerialKernels():
        rows = [_comparison_row(vid, run, vehicles, soc_initial, trace) for vid, run in runs.items()]
    return pd.DataFrame(rows)


def _comparison_row(vid, run, vehicles, soc_initial, trace=False) -> dict:
    """One row of :func:`compare_to_none`."""
    row = {"truck": vid, "mode": run.mode, "driver": run.driver, "status": run.status,
           "error": run.error}
    veh, soc = (vehicles or {}).get(vid), (soc_initial or {}).get(vid)
    try:
        ev = evaluate_run(run, veh, soc, trace=trace)
    except InputError as exc:
        row.update(status="error", error=str(exc))
        return row
    if veh is None and soc is None:
        run.mission_traffic = ev["traffic_result"]
    n, tr = ev["none"], ev["traffic"]
    fr_n, share_n = _friction(n)
    row.update({
        "vehicle": n.get("vehicle"),
        "energy_none_kwh": _energy_kwh(n),
        "fuel_none_l": n.get("fuel_l", 0.0),
        "electric_none_kwh": n.get("electric_energy_kwh", 0.0),
        "trip_time_none_s": n.get("trip_time_s"),
        "time_on_road_none_s": n.get("time_on_road_s"),
        "stops_none": len(run.base_cycle.nodes),
        "friction_none_kwh": fr_n,
        "friction_share_none": share_n,
    })
    if tr is not None:
        e0, e1 = row["energy_none_kwh"], _energy_kwh(tr)
        fr_t, share_t = _friction(tr)
        if veh is not None:
            forced_j, _, extra_j = forced_friction_parts_j(run, veh)
        else:
            forced_j, extra_j = run.friction_forced_j, run.friction_forced_extra_j
        causes = energy_causes(n, tr, extra_j, ev["none_sumo_route"])
        row.update({
            "energy_traffic_kwh": e1,
            "energy_delta_pct": 100.0 * (e1 - e0) / e0 if e0 else math.nan,
            "fuel_traffic_l": tr.get("fuel_l", 0.0),
            "electric_traffic_kwh": tr.get("electric_energy_kwh", 0.0),
            "trip_time_traffic_s": tr.get("trip_time_s"),
            "time_delta_s": tr.get("trip_time_s") - n.get("trip_time_s"),
            "time_on_road_traffic_s": tr.get("time_on_road_s"),
            "sumo_trip_time_s": ev["sumo_trip_time_s"],
            "stops_traffic": len(run.cycle.nodes),
            "waits": len(run.waits),
            "wait_time_s": run.wait_time_s,
            "charging_time_traffic_s": tr.get("charging_time_s"),
            "feasible_traffic": tr.get("feasible"),
            "speed_shortfall_max_mps": ev["shortfall"]["max_mps"],
            "friction_traffic_kwh": fr_t,
            "friction_share_traffic": share_t,
            "friction_forced_kwh": forced_j / 3.6e6 if forced_j == forced_j else math.nan,
            **{f"delta_{k}": v for k, v in causes.items()},
        })
    return row


from sumo_bridge.traffic_run import DRIVERS, MODES, run_traffic  # noqa: E402  (the libsumo run; re-exported)
