"""Operating cycles on an event-exact distance grid (Section 2.4 of [1]).

An :class:`OperatingCycle` is the contract between the road (a SUMO route, a
VECTO ``.vdri`` file, a CSV) and the vehicle model: a distance grid with the
reference speed ``v_ref(s)``, the road grade, the elevation, the speed limit
and the mission nodes (stops).

Conventions
-----------
* ``distance_m`` increases from 0 to the end of the route, never beyond it.
  The readers build it with :func:`vehicle_model.grid.event_grid`: every
  breakpoint of the target speed (VECTO ``<v>`` rows, CSV rows), every stop
  and every limit change is a grid point, with equal segments no longer than
  ``step_m`` in between; the corners of the driver's anticipated profile
  inside a segment are grid points too (:mod:`vehicle_model.cycle_grid`).
  The kernels integrate each segment with its own ``ds``.
* ``grade[k]`` is rise/run, **positive uphill**, within +-1 (+-100 %), and
  applies to the segment ``[s_k, s_k+1]``. The report's angle ``phi``
  (Eq. 2) is positive downhill: ``phi = -arctan(grade)``; the kernel
  converts once.
* ``speed_ref_mps[k]`` is the speed the driver wants at ``s_k``. It is zero
  only at isolated points (the nodes and the start): a standstill is a point
  in the distance domain, its duration lives in the node.

Files are read by :meth:`OperatingCycle.from_csv`, :meth:`~OperatingCycle.from_vdri`
and :meth:`~OperatingCycle.from_file`; the shipped VECTO cycles by name with
:meth:`~OperatingCycle.from_resource` (:func:`cycle_resources` lists them).
Every bad input is an :class:`~vehicle_model.errors.InputError` naming the
file, the row and the column (:mod:`vehicle_model.cycle_io`,
:mod:`vehicle_model.cycle_checks`).

References
----------
[1] Ghandriz, T. et al., "A Vehicle Longitudinal Dynamical Model for
    Propulsion System Tailoring" (the model report, see docs/model.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from vehicle_model import cycle_checks as checks
from vehicle_model import cycle_io
from vehicle_model.cycle_grid import anticipate_on_grid, insert_kinks, refine_ramps
from vehicle_model.cycle_io import cycle_resources
from vehicle_model.driver import ACCEL_COMFORT_MPS2, DECEL_COMFORT_MPS2
from vehicle_model.errors import InputError
from vehicle_model.grid import DEFAULT_STEP_M, MIN_CYCLE_LENGTH_M, event_grid, nearest_index

__all__ = ["Node", "OperatingCycle", "merge_close_nodes", "cycle_resources", "DEFAULT_STEP_M",
           "NODE_MERGE_M"]

#: stops on the same or adjacent multiples of this are one standstill (one node) [m],
#: i.e. within 1-2 m; VECTO's closest stop rows are 10 m apart.
NODE_MERGE_M = 1.0


@dataclass(frozen=True)
class Node:
    """A mission node (stop) at distance ``distance_m`` along the route.

    Parameters
    ----------
    distance_m : float
        Position of the node along the route [m].
    service_time_s : float
        Fixed minimum service time ``t_s`` [s] (Eqs. 21, 26, 27).
    loading_time_s : float
        Loading/unloading time ``t_lu`` [s] (Eqs. 21, 26, 27).
    mass_delta_kg : float
        Freight loaded (+) or unloaded (-) at the node [kg] (Eq. 4).
    charger_power_w : float
        Power delivered into the battery by a charger at the node,
        ``P_ch`` [W] (Eq. 20); 0 when the node has no charger.
    id : str
        Name of the node (SUMO stop id, VECTO ``stop@<s>``).
    """

    distance_m: float
    service_time_s: float = 0.0
    loading_time_s: float = 0.0
    mass_delta_kg: float = 0.0
    charger_power_w: float = 0.0
    id: str = ""

    def __post_init__(self):
        for name in ("distance_m", "service_time_s", "loading_time_s", "charger_power_w"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise InputError(f"node {self.id or '?'}: {name} must be finite and >= 0, got {value}")
        if not math.isfinite(self.mass_delta_kg):
            raise InputError(f"node {self.id or '?'}: mass_delta_kg must be finite")


@dataclass(frozen=True, eq=False)
class OperatingCycle:
    """A route on a distance grid (see module docstring).

    Build it with :meth:`from_arrays`, :meth:`from_csv` or :meth:`from_vdri`
    (or ``sumo_bridge.cycle.cycle_from_route``); the constructor validates.
    """

    distance_m: np.ndarray
    speed_ref_mps: np.ndarray
    grade: np.ndarray
    elevation_m: np.ndarray
    speed_limit_mps: np.ndarray
    nodes: tuple[Node, ...] = ()
    name: str = "cycle"
    #: optional SUMO-derived columns (None when the source has none)
    curvature_1pm: np.ndarray | None = None
    speed_curve_mps: np.ndarray | None = None
    edge_id: np.ndarray | None = None
    source: str = field(default="", compare=False)

    # ------------------------------------------------------------------ checks
    def __post_init__(self):
        where = self.source or self.name
        arrays = {}
        for name in ("distance_m", "speed_ref_mps", "grade", "elevation_m", "speed_limit_mps"):
            a = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            object.__setattr__(self, name, a)
            arrays[name] = a
        n = arrays["distance_m"].size
        if n < 2:
            raise InputError(f"{where}: a cycle needs at least 2 grid points, got {n}")
        for name, a in arrays.items():
            if a.shape != (n,):
                raise InputError(f"{where}: {name} has shape {a.shape}, expected ({n},)")
            bad = ~np.isfinite(a)
            if bad.any():
                k = int(np.argmax(bad))
                raise InputError(f"{where}: {name} is not finite at distance "
                                 f"{arrays['distance_m'][k] if name != 'distance_m' else k} m")
        d = np.diff(arrays["distance_m"])
        if (d <= 0).any():
            k = int(np.argmax(d <= 0))
            raise InputError(f"{where}: distance_m is not increasing at index {k + 1}")
        if abs(arrays["distance_m"][0]) > 1e-9:
            raise InputError(f"{where}: distance_m must start at 0")
        v = arrays["speed_ref_mps"]
        if (v < 0).any():
            k = int(np.argmax(v < 0))
            raise InputError(f"{where}: speed_ref_mps is negative at distance {arrays['distance_m'][k]:.1f} m")
        zero = v <= 0
        if (zero[1:] & zero[:-1]).any():
            k = int(np.argmax(zero[1:] & zero[:-1]))
            raise InputError(
                f"{where}: speed_ref_mps is zero at consecutive grid points near "
                f"{arrays['distance_m'][k]:.1f} m; a standstill is one point with a node (stop)"
            )
        if (arrays["speed_limit_mps"] <= 0).any():
            k = int(np.argmax(arrays["speed_limit_mps"] <= 0))
            raise InputError(f"{where}: speed_limit_mps must be > 0, got {arrays['speed_limit_mps'][k]:g} "
                             f"at distance {arrays['distance_m'][k]:.1f} m")
        steep = np.abs(arrays["grade"]) > checks.MAX_GRADE * (1.0 + 1e-9)
        if steep.any():
            k = int(np.argmax(steep))
            raise InputError(f"{where}: grade {arrays['grade'][k]:+g} at distance "
                             f"{arrays['distance_m'][k]:.1f} m is steeper than +-100 % (rise/run, "
                             "positive uphill)")
        length = arrays["distance_m"][-1]
        for node in self.nodes:
            if node.distance_m > length + 1e-6:
                raise InputError(f"{where}: node {node.id!r} at {node.distance_m} m is beyond the end "
                                 f"of the route ({length:.1f} m)")
        object.__setattr__(self, "nodes", tuple(sorted(self.nodes, key=lambda n_: n_.distance_m)))

    # -------------------------------------------------------------- properties
    @property
    def step_m(self) -> float:
        """Longest segment of the grid [m] (the step of a uniform grid)."""
        return float(np.max(np.diff(self.distance_m)))

    @property
    def length_m(self) -> float:
        """Route length [m]."""
        return float(self.distance_m[-1])

    @property
    def n_points(self) -> int:
        return int(self.distance_m.size)

    def node_index(self) -> np.ndarray:
        """Grid index of each node (nearest grid point) [-]."""
        if not self.nodes:
            return np.zeros(0, dtype=np.int64)
        return nearest_index(self.distance_m, [n.distance_m for n in self.nodes])

    def mass_delta_profile_kg(self) -> np.ndarray:
        """Cumulative freight mass change ``m_L(s) - m_U(s)`` on each segment [kg] (Eq. 4).

        Loading/unloading happens standing still at a node, so segment ``k``
        carries the sum of all mass deltas at nodes with index <= k.
        """
        prof = np.zeros(self.n_points, dtype=np.float64)
        for k, node in zip(self.node_index(), self.nodes, strict=True):
            prof[k:] += node.mass_delta_kg
        return prof

    def with_nodes(self, nodes) -> OperatingCycle:
        """A copy with other nodes (reference speed forced to 0 at each node's grid point)."""
        return OperatingCycle.from_arrays(
            self.distance_m, self.speed_ref_mps, self.grade, elevation_m=self.elevation_m,
            speed_limit_mps=self.speed_limit_mps, nodes=nodes, name=self.name,
            source=self.source, anticipate=False, step_m=None,
        )

    def slice(self, start_m: float, end_m: float, name: str | None = None) -> OperatingCycle:
        """The part of the cycle between two grid points, re-based to start at 0 m.

        Nodes strictly inside ``(start_m, end_m)`` are kept; a node at the end
        keeps ``v_ref = 0`` there. Used for the legs of a mission.
        """
        i0, i1 = (int(i) for i in nearest_index(self.distance_m, [start_m, end_m]))
        if not 0 <= i0 < i1 < self.n_points:
            raise InputError(f"{self.name}: slice {start_m}..{end_m} m is outside the route")
        sl = slice(i0, i1 + 1)
        opt = {}
        for col in ("curvature_1pm", "speed_curve_mps", "edge_id"):
            a = getattr(self, col)
            opt[col] = None if a is None else a[sl]
        s0 = self.distance_m[i0]
        # nodes by their grid point (as node_index), strictly inside the slice
        nodes = tuple(replace(n, distance_m=float(self.distance_m[k] - s0))
                      for k, n in zip(self.node_index(), self.nodes, strict=True) if i0 < k < i1)
        return OperatingCycle(
            distance_m=self.distance_m[sl] - s0, speed_ref_mps=self.speed_ref_mps[sl],
            grade=self.grade[sl], elevation_m=self.elevation_m[sl],
            speed_limit_mps=self.speed_limit_mps[sl], nodes=nodes,
            name=name or f"{self.name}[{start_m:.0f}:{end_m:.0f}]", source=self.source, **opt,
        )

    def to_frame(self):
        """The cycle as a pandas DataFrame with unit-suffixed columns."""
        import pandas as pd

        data = {
            "distance_m": self.distance_m,
            "elevation_m": self.elevation_m,
            "grade": self.grade,
            "speed_limit_mps": self.speed_limit_mps,
        }
        if self.curvature_1pm is not None:
            data["curvature_1pm"] = self.curvature_1pm
        if self.speed_curve_mps is not None:
            data["speed_curve_mps"] = self.speed_curve_mps
        data["speed_ref_mps"] = self.speed_ref_mps
        if self.edge_id is not None:
            data["edge_id"] = self.edge_id
        return pd.DataFrame(data)

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_arrays(
        cls,
        distance_m,
        speed_ref_mps,
        grade,
        *,
        elevation_m=None,
        speed_limit_mps=None,
        speed_limit_caps: bool = False,
        nodes=(),
        step_m: float | None = DEFAULT_STEP_M,
        anticipate: bool = True,
        accel_mps2: float | None = None,
        decel_mps2: float | None = None,
        name: str = "cycle",
        source: str = "",
        rows=None,
    ) -> OperatingCycle:
        """Build a cycle from arrays sampled at (possibly non-uniform) distances.

        Parameters
        ----------
        distance_m, speed_ref_mps, grade : array_like
            Distance along the road [m] (increasing), target speed [m/s] and
            grade (rise/run, uphill positive, within +-1) at those distances.
        elevation_m : array_like, optional
            Elevation [m]; if omitted, integrated from the grade. When given
            and ``step_m`` is not None, the grid's grade is taken from it.
        speed_limit_mps : array_like, optional
            Legal speed limit [m/s] (> 0); defaults to the target speed
            (floored at the cycle maximum where the target is 0).
        speed_limit_caps : bool
            Cap the target speed at the speed limit (as the SUMO cycles do);
            :meth:`from_csv` sets it.
        nodes : sequence of Node
            Stops; ``v_ref`` is forced to 0 at each node's grid point.
        step_m : float or None
            Longest grid segment [m]: the samples are resampled (linear
            interpolation) on :func:`vehicle_model.grid.event_grid` through
            every sample's distance and every node, with equal segments no
            longer than ``step_m`` in between; the grid ends exactly at the
            route end. ``None`` keeps the input grid as it is.
        anticipate : bool
            Apply the driver's anticipation (:func:`vehicle_model.cycle_grid.anticipate_on_grid`)
            so that v_ref decelerates before stops and lower limits; with a
            resampled grid the corners of the anticipated profile become grid
            points (:func:`vehicle_model.cycle_grid.insert_kinks`).
        rows : array_like of int, optional
            Row number of each sample in its file, for messages (default 1..n).

        Raises
        ------
        InputError
            Naming the row and column: non-finite values, fewer than 2 rows,
            distances not increasing, negative or implausible speeds
            (:data:`~vehicle_model.cycle_checks.MAX_SPEED_MPS`), grades beyond
            +-100 %, an elevation steeper than that, speed limits <= 0; a bad
            step, a route shorter than 1 um or a grid beyond the memory guard
            (:mod:`vehicle_model.grid`).
        """
        where = source or name
        d = np.asarray(distance_m, dtype=np.float64)
        rows = np.arange(1, d.size + 1) if rows is None else np.asarray(rows)
        cols = {"distance_m": d, "speed_ref_mps": np.asarray(speed_ref_mps, dtype=np.float64),
                "grade": np.asarray(grade, dtype=np.float64)}
        if elevation_m is not None:
            cols["elevation_m"] = np.asarray(elevation_m, dtype=np.float64)
        if speed_limit_mps is not None:
            cols["speed_limit_mps"] = np.asarray(speed_limit_mps, dtype=np.float64)
        for label, a in cols.items():
            if a.ndim != 1 or a.shape != d.shape:
                raise InputError(f"{where}: {label} has {a.size} values, distance_m has {d.size}")
            checks.check_finite(where, rows, a, label)
        v, g = cols["speed_ref_mps"], cols["grade"]
        checks.check_distance(where, rows, d)
        checks.check_speed(where, rows, v)
        if elevation_m is not None:
            checks.check_elevation(where, rows, d, cols["elevation_m"])
        checks.check_grade(where, rows, g)
        if d[-1] - d[0] < MIN_CYCLE_LENGTH_M:
            raise InputError(f"{where}: the cycle is shorter than {MIN_CYCLE_LENGTH_M:g} m "
                             f"(length {d[-1] - d[0]:.3g} m)")
        if elevation_m is None:
            elev = np.concatenate([[0.0], np.cumsum(np.diff(d) * g[:-1] / np.sqrt(1 + g[:-1] ** 2))])
        else:
            elev = cols["elevation_m"]
        vmax_pos = float(v.max()) if v.max() > 0 else 1.0
        if speed_limit_mps is None:
            lim = np.where(v > 0, v, vmax_pos)
        else:
            lim = cols["speed_limit_mps"]
            checks.check_speed_limit(where, rows, lim)
            if speed_limit_caps:
                v = np.minimum(v, lim)  # linear interpolation keeps the cap between the rows
        d = d - d[0]
        plateau = None
        if step_m is not None:
            stops = [float(n.distance_m) for n in nodes if isinstance(n, Node)]
            events = np.concatenate([d, stops, stop_midpoints(stops)])
            # (a faster stretch gets longer segments: grid.stretch_step)
            grid = event_grid(d[-1], step_m, events, where,
                              speed_at=lambda x: np.interp(x, d, v))
            elev_g = np.interp(grid, d, elev)
            v_g = np.interp(grid, d, v)
            lim_g = np.interp(grid, d, lim)
            # grade of each segment from the elevation, so that elevation is exact
            g_g = _segment_grade(grid, elev_g)
            if elevation_m is None:
                g_g = np.interp(grid, d, g)  # exact grade as given, elevation integrated
                elev_g = np.concatenate([[0.0], np.cumsum(np.diff(grid) * g_g[:-1]
                                                          / np.sqrt(1 + g_g[:-1] ** 2))])
            # between two samples the target is a straight line: at least its lower end
            plateau = np.minimum(v_g[:-1], v_g[1:])
        else:
            grid, v_g, g_g, elev_g, lim_g = d, v, g, elev, lim
        return cls.from_event_grid(grid, v_g, g_g, elev_g, lim_g, nodes, anticipate, accel_mps2, decel_mps2,
                           name, source, moving=bool(v.max() > 0), plateau=plateau)

    @classmethod
    def from_event_grid(cls, grid, v, g, elev, lim, nodes, anticipate, accel_mps2, decel_mps2, name,
                        source, moving=True, plateau=None, **optional):
        """The cycle on a reader's event grid: nodes, zero targets, anticipation and its corners.

        What every event-exact reader does last (:meth:`from_arrays`, the VECTO
        reader, :func:`sumo_bridge.cycle.cycle_from_polyline`): ``grid``, the
        targets ``v``, grade ``g``, elevation and limit at its points, the nodes;
        ``anticipate`` with ``accel_mps2``/``decel_mps2`` (None: the driver's).

        ``plateau`` (per segment, optional): the target that holds inside each
        segment; with it the corners of the anticipated profile are inserted as
        grid points (:func:`vehicle_model.cycle_grid.insert_kinks`), their grade
        that of their segment and their elevation and limit interpolated.
        """
        where = source or name
        v = np.array(v, dtype=np.float64)
        grid = np.asarray(grid, dtype=np.float64)
        nodes = merge_close_nodes(tuple(nodes), NODE_MERGE_M)
        stop_mask = np.zeros(v.size, dtype=bool)
        stop_mask[0] = v[0] <= 0           # starts from standstill
        stop_mask[-1] = v[-1] <= 0          # ends at standstill
        placed = []
        for node in nodes:
            if node.distance_m > grid[-1] + 1e-6:
                raise InputError(f"{where}: node {node.id!r} at {node.distance_m} m is beyond "
                                 f"the end of the route ({grid[-1]:.1f} m)")
            k = int(nearest_index(grid, node.distance_m)[0])
            stop_mask[k] = True
            placed.append(replace(node, distance_m=float(grid[k])))
        nodes = tuple(placed)
        # zero speed only at stops; elsewhere a zero target (e.g. a resampled
        # stop row) is lifted to its neighbours' value so no segment is standstill
        zero = (v <= 0) & ~stop_mask
        if zero.any():
            pos = np.where(v > 0, v, np.nan)
            idx = np.arange(v.size)
            good = ~np.isnan(pos)
            if good.any():
                v[zero] = np.interp(idx[zero], idx[good], pos[good])
        v[stop_mask] = 0.0
        if not (v > 0).any():
            if moving:
                raise InputError(f"{where}: at a step of {float(np.max(np.diff(grid))):g} m no grid "
                                 f"point outside the stops has a positive target speed (the cycle is "
                                 f"{grid[-1]:g} m long); use a smaller --step")
            raise InputError(f"{where}: the reference speed is zero everywhere")
        if anticipate:
            accel = ACCEL_COMFORT_MPS2 if accel_mps2 is None else accel_mps2
            decel = DECEL_COMFORT_MPS2 if decel_mps2 is None else decel_mps2
            v = anticipate_on_grid(v, grid, accel, decel)
            if plateau is not None:
                new, v, seg = insert_kinks(grid, v, plateau, accel, decel)
                new, v, seg2 = refine_ramps(new, v)
                seg = seg[seg2]
                if new.size > grid.size:
                    elev = np.interp(new, grid, elev)
                    lim = np.interp(new, grid, lim)
                    g = np.asarray(g, dtype=np.float64)[seg]
                    for key in ("curvature_1pm", "speed_curve_mps"):
                        if optional.get(key) is not None:
                            optional[key] = np.interp(new, grid, optional[key])
                    if optional.get("edge_id") is not None:
                        optional["edge_id"] = np.asarray(optional["edge_id"])[seg]
                    grid = new
        return cls(distance_m=grid, speed_ref_mps=v, grade=g, elevation_m=elev, speed_limit_mps=lim,
                   nodes=nodes, name=name, source=source, **optional)

    @classmethod
    def from_csv(cls, path, *, step_m: float | None = DEFAULT_STEP_M, **kwargs) -> OperatingCycle:
        """Read a CSV cycle (docs/formats.md).

        Columns ``distance_m`` (along the road), ``speed_ref_mps`` and
        ``grade`` (rise/run, uphill positive) are required, except that
        ``grade`` may be left out when ``elevation_m`` is given (it is then
        taken from the elevation). Optional: ``elevation_m`` (when ``grade``
        is given too, the two must agree,
        :func:`~vehicle_model.cycle_checks.check_grade_matches_elevation`;
        the grade then drives the model and the elevation is kept as given),
        ``speed_limit_mps`` (> 0; caps the target speed, as in the SUMO
        cycles) and ``stop_s`` (>= 0; a value > 0 makes that row a node with
        that service time). Other columns are ignored. Two consecutive rows
        with a zero target speed are an error (a standstill is one row, its
        duration in ``stop_s``).

        Raises
        ------
        InputError
            ``<file>: row <line>, column <name>: <what>`` for every bad value
            (see :mod:`vehicle_model.cycle_io` for the file-level checks and
            :meth:`from_arrays` for the physical ones).
        """
        return cycle_io.csv_cycle(cls, path, step_m, **kwargs)

    @classmethod
    def from_vdri(cls, path, *, step_m: float = DEFAULT_STEP_M, **kwargs) -> OperatingCycle:
        """Read a VECTO distance-based driving cycle (``.vdri``).

        Format: header ``<s>,<v>,<grad>,<stop>`` (UTF-8 BOM), sparse rows whose
        values hold until the next ``<s>``; target speed in km/h, gradient in
        % (positive uphill, within +-100), stop time in s (>= 0, optional
        column). A row with a stop time > 0 becomes a :class:`Node` with that
        service time. A ``<PTO>`` column (power take-off, MunicipalUtility) with
        any non-zero value is refused with a message (PTO operation is not
        modelled); all zeros are accepted. The grid
        (:func:`vehicle_model.grid.event_grid`) holds every row where the target
        changes and every stop; the elevation is the exact integral of the
        gradient; the grid ends at the last ``<s>``
        (:func:`vehicle_model.cycle_io.vdri_cycle`).

        Raises
        ------
        InputError
            Naming the row and column (see :meth:`from_csv`); also a grid of
            more than ``MAX_GRID_POINTS`` points.
        """
        return cycle_io.vdri_cycle(cls, path, step_m, **kwargs)

    @classmethod
    def from_resource(cls, name: str, **kwargs) -> OperatingCycle:
        """A shipped cycle by name (:func:`cycle_resources`), e.g. ``"LongHaul"``.

        Keyword arguments are those of :meth:`from_vdri`. An unknown name is
        an :class:`InputError` listing the shipped cycles.
        """
        return cls.from_vdri(cycle_io.resource_path(name), **kwargs)

    @classmethod
    def from_file(cls, path, **kwargs) -> OperatingCycle:
        """Read a ``.csv`` or ``.vdri`` cycle by its suffix, or a shipped cycle by its name.

        ``path`` without a suffix and without a directory that is not an
        existing file is the name of a shipped cycle (:meth:`from_resource`,
        so ``truck-energy evaluate --cycle LongHaul`` works anywhere).
        """
        p = Path(path)
        suffix = p.suffix.lower()
        if not suffix and p.name == str(path) and not p.exists():
            return cls.from_resource(str(path), **kwargs)
        if suffix == ".vdri":
            return cls.from_vdri(path, **kwargs)
        if suffix == ".csv":
            return cls.from_csv(path, **kwargs)
        raise InputError(f"{path}: unknown cycle format {suffix!r} (expected .csv or .vdri, or the name "
                         f"of a shipped cycle: {', '.join(cycle_resources())})")


def merge_close_nodes(nodes, step_m=NODE_MERGE_M):
    """Merge nodes on the same or adjacent points of a grid of step ``step_m`` [m].

    A standstill is a single grid point, so two stops that round to the same or
    adjacent multiples of ``step_m`` become one node at the first position whose
    times, mass changes and charger power are combined (times and masses added,
    charger the stronger one). The ids are joined with ``+``. A node one step
    from the start (where every cycle starts at standstill) moves to the start.
    The event-exact readers call it with :data:`NODE_MERGE_M` (stops within
    1-2 m are one standstill); a uniform grid (SUMO cycles) with its step.
    """
    nodes = sorted(nodes, key=lambda n: n.distance_m)
    out = []
    for node in nodes:
        k = int(round(node.distance_m / step_m))
        if k == 1:
            node = replace(node, distance_m=0.0)
            k = 0
        if out and k - int(round(out[-1].distance_m / step_m)) <= 1:
            prev = out[-1]
            out[-1] = replace(
                prev,
                service_time_s=prev.service_time_s + node.service_time_s,
                loading_time_s=prev.loading_time_s + node.loading_time_s,
                mass_delta_kg=prev.mass_delta_kg + node.mass_delta_kg,
                charger_power_w=max(prev.charger_power_w, node.charger_power_w),
                id=f"{prev.id}+{node.id}" if prev.id or node.id else "",
            )
        else:
            out.append(node)
    return tuple(out)


def stop_midpoints(stops_m) -> np.ndarray:
    """Midpoints between consecutive standstills (the start and the stops) [m].

    As grid events they keep a grid point with a positive target between two
    stops closer than one step (a standstill is one point).
    """
    d = np.unique(np.concatenate([[0.0], np.asarray(stops_m, dtype=np.float64)]))
    return 0.5 * (d[:-1] + d[1:])


def _segment_grade(grid, elev):
    """Rise/run of each segment from the elevation at the grid points (last point repeats)."""
    ds = np.diff(grid)
    dz = np.diff(elev)
    run = np.sqrt(np.maximum(ds**2 - dz**2, 1e-12))
    g = dz / run
    return np.append(g, g[-1])
