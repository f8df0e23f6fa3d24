"""Operating cycles on a uniform distance grid (Section 2.4 of [1]).

An :class:`OperatingCycle` is the contract between the road (a SUMO route, a
VECTO ``.vdri`` file, a CSV) and the vehicle model: a uniform distance grid
with the reference speed ``v_ref(s)``, the road grade, the elevation, the
speed limit and the mission nodes (stops).

Conventions
-----------
* ``distance_m[k] = k * step_m``; the last point is the end of the route.
* ``grade[k]`` is rise/run, **positive uphill**, and applies to the segment
  ``[s_k, s_k+1]``. The report's angle ``phi`` (Eq. 2) is positive downhill:
  ``phi = -arctan(grade)``; the kernel converts once.
* ``speed_ref_mps[k]`` is the speed the driver wants at ``s_k``. It is zero
  only at isolated points (the nodes and the start): a standstill is a point
  in the distance domain, its duration lives in the node.

References
----------
[1] Ghandriz, T. et al., "A Vehicle Longitudinal Dynamical Model for
    Propulsion System Tailoring" (the model report, see docs/model.md).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from vehicle_model.driver import anticipate_speed
from vehicle_model.errors import InputError

__all__ = ["Node", "OperatingCycle", "merge_close_nodes"]

DEFAULT_STEP_M = 10.0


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
    """A route on a uniform distance grid (see module docstring).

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
        if not np.allclose(d, d[0], rtol=1e-9, atol=1e-9):
            raise InputError(f"{where}: distance_m must be a uniform grid (use from_arrays to resample)")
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
            raise InputError(f"{where}: speed_limit_mps must be > 0")
        length = arrays["distance_m"][-1]
        for node in self.nodes:
            if node.distance_m > length + 1e-6:
                raise InputError(f"{where}: node {node.id!r} at {node.distance_m} m is beyond the end "
                                 f"of the route ({length:.1f} m)")
        object.__setattr__(self, "nodes", tuple(sorted(self.nodes, key=lambda n_: n_.distance_m)))

    # -------------------------------------------------------------- properties
    @property
    def step_m(self) -> float:
        """Grid step [m]."""
        return float(self.distance_m[1] - self.distance_m[0])

    @property
    def length_m(self) -> float:
        """Route length [m]."""
        return float(self.distance_m[-1])

    @property
    def n_points(self) -> int:
        return int(self.distance_m.size)

    def node_index(self) -> np.ndarray:
        """Grid index of each node (nearest grid point) [-]."""
        return np.array([int(round(n.distance_m / self.step_m)) for n in self.nodes], dtype=np.int64)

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
        """A copy with other nodes (reference speed forced to 0 at each node)."""
        return OperatingCycle.from_arrays(
            self.distance_m, self.speed_ref_mps, self.grade, elevation_m=self.elevation_m,
            speed_limit_mps=self.speed_limit_mps, nodes=nodes, name=self.name,
            source=self.source, anticipate=False,
        )

    def slice(self, start_m: float, end_m: float, name: str | None = None) -> OperatingCycle:
        """The part of the cycle between two grid points, re-based to start at 0 m.

        Nodes strictly inside ``(start_m, end_m)`` are kept; a node at the end
        keeps ``v_ref = 0`` there. Used for the legs of a mission.
        """
        i0 = int(round(start_m / self.step_m))
        i1 = int(round(end_m / self.step_m))
        if not 0 <= i0 < i1 < self.n_points:
            raise InputError(f"{self.name}: slice {start_m}..{end_m} m is outside the route")
        sl = slice(i0, i1 + 1)
        opt = {}
        for col in ("curvature_1pm", "speed_curve_mps", "edge_id"):
            a = getattr(self, col)
            opt[col] = None if a is None else a[sl]
        s0 = self.distance_m[i0]
        # nodes by their grid point (as node_index), strictly inside the slice
        nodes = tuple(replace(n, distance_m=(k - i0) * self.step_m)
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
        nodes=(),
        step_m: float | None = DEFAULT_STEP_M,
        anticipate: bool = True,
        accel_mps2: float | None = None,
        decel_mps2: float | None = None,
        name: str = "cycle",
        source: str = "",
    ) -> OperatingCycle:
        """Build a cycle from arrays sampled at (possibly non-uniform) distances.

        Parameters
        ----------
        distance_m, speed_ref_mps, grade : array_like
            Distance [m] (increasing), target speed [m/s] and grade
            (rise/run, uphill positive) at those distances.
        elevation_m : array_like, optional
            Elevation [m]; if omitted, integrated from the grade.
        speed_limit_mps : array_like, optional
            Legal speed limit [m/s]; defaults to the target speed (floored at
            the cycle maximum where the target is 0).
        nodes : sequence of Node
            Stops; ``v_ref`` is forced to 0 at each node's grid point.
        step_m : float or None
            Grid step [m] to resample to (linear interpolation); ``None``
            keeps the input grid, which must then be uniform.
        anticipate : bool
            Apply the driver's anticipation (:func:`vehicle_model.driver.anticipate_speed`)
            so that v_ref decelerates before stops and lower limits.
        """
        where = source or name
        d = np.asarray(distance_m, dtype=np.float64)
        v = np.asarray(speed_ref_mps, dtype=np.float64)
        g = np.asarray(grade, dtype=np.float64)
        for label, a in (("speed_ref_mps", v), ("grade", g)):
            if a.shape != d.shape:
                raise InputError(f"{where}: {label} has {a.size} values, distance_m has {d.size}")
        for label, a in (("distance_m", d), ("speed_ref_mps", v), ("grade", g)):
            bad = ~np.isfinite(a)
            if bad.any():
                raise InputError(f"{where}: {label} is NaN or infinite at row {int(np.argmax(bad)) + 1}")
        if d.size < 2:
            raise InputError(f"{where}: a cycle needs at least 2 rows")
        if (np.diff(d) <= 0).any():
            k = int(np.argmax(np.diff(d) <= 0)) + 1
            raise InputError(f"{where}: distance_m is not increasing at row {k + 1} ({d[k]} m)")
        if (v < 0).any():
            k = int(np.argmax(v < 0))
            raise InputError(f"{where}: speed_ref_mps is negative at row {k + 1} ({d[k]} m)")
        if elevation_m is None:
            elev = np.concatenate([[0.0], np.cumsum(np.diff(d) * g[:-1] / np.sqrt(1 + g[:-1] ** 2))])
        else:
            elev = np.asarray(elevation_m, dtype=np.float64)
        vmax_pos = float(v.max()) if v.max() > 0 else 1.0
        lim = (np.where(v > 0, v, vmax_pos) if speed_limit_mps is None
               else np.asarray(speed_limit_mps, dtype=np.float64))
        d = d - d[0]
        if step_m is not None:
            if step_m <= 0 or not math.isfinite(step_m):
                raise InputError(f"{where}: step_m must be > 0, got {step_m}")
            n = int(math.floor(d[-1] / step_m + 1e-9)) + 1
            grid = np.arange(n) * step_m
            if grid[-1] < d[-1] - 1e-6:
                grid = np.append(grid, grid[-1] + step_m)  # cover the whole route
            elev_g = np.interp(grid, d, elev)
            v_g = np.interp(grid, d, v)
            lim_g = np.interp(grid, d, lim)
            # grade of each segment from the elevation, so that elevation is exact
            dz = np.diff(elev_g)
            run = np.sqrt(np.maximum(step_m**2 - dz**2, 1e-12))
            g_g = np.append(dz / run, dz[-1] / run[-1])
            if elevation_m is None:
                g_g = np.interp(grid, d, g)  # exact grade as given, elevation integrated
                elev_g = np.concatenate([[0.0], np.cumsum(step_m * g_g[:-1] / np.sqrt(1 + g_g[:-1] ** 2))])
        else:
            grid, v_g, g_g, elev_g, lim_g = d, v, g, elev, lim
        return cls._finish(grid, v_g, g_g, elev_g, lim_g, nodes, anticipate, accel_mps2, decel_mps2,
                           name, source)

    @classmethod
    def _finish(cls, grid, v, g, elev, lim, nodes, anticipate, accel_mps2, decel_mps2, name, source,
                **optional):
        v = np.array(v, dtype=np.float64)
        step = float(grid[1] - grid[0])
        nodes = merge_close_nodes(tuple(nodes), step)
        stop_mask = np.zeros(v.size, dtype=bool)
        stop_mask[0] = v[0] <= 0           # starts from standstill
        stop_mask[-1] = v[-1] <= 0          # ends at standstill
        for node in nodes:
            k = int(round(node.distance_m / step))
            if k >= v.size:
                raise InputError(f"{source or name}: node {node.id!r} at {node.distance_m} m is beyond "
                                 f"the end of the route ({grid[-1]:.1f} m)")
            stop_mask[k] = True
        # zero speed only at stops; elsewhere a zero target (e.g. a resampled
        # stop row) is lifted to its neighbours' value so no segment is standstill
        zero = (v <= 0) & ~stop_mask
        if zero.any():
            pos = np.where(v > 0, v, np.nan)
            idx = np.arange(v.size)
            good = ~np.isnan(pos)
            if not good.any():
                raise InputError(f"{source or name}: the reference speed is zero everywhere")
            v[zero] = np.interp(idx[zero], idx[good], pos[good])
        v[stop_mask] = 0.0
        if anticipate:
            kw = {}
            if accel_mps2 is not None:
                kw["accel_mps2"] = accel_mps2
            if decel_mps2 is not None:
                kw["decel_mps2"] = decel_mps2
            v = anticipate_speed(v, step, **kw)
        return cls(distance_m=grid, speed_ref_mps=v, grade=g, elevation_m=elev, speed_limit_mps=lim,
                   nodes=nodes, name=name, source=source, **optional)

    @classmethod
    def from_csv(cls, path, *, step_m: float | None = DEFAULT_STEP_M, **kwargs) -> OperatingCycle:
        """Read a CSV cycle with columns ``distance_m, speed_ref_mps, grade`` (+ optional).

        Optional columns: ``elevation_m``, ``speed_limit_mps`` and ``stop_s``
        (a stop time [s] > 0 makes that row a node with that service time).
        """
        path = Path(path)
        try:
            with path.open(newline="", encoding="utf-8-sig") as fh:
                rows = list(csv.reader(fh))
        except OSError as exc:
            raise InputError(f"{path}: cannot read cycle file ({exc.strerror})") from None
        rows = [r for r in rows if r and not r[0].lstrip().startswith("#")]
        if not rows:
            raise InputError(f"{path}: empty cycle file")
        header = [h.strip() for h in rows[0]]
        required = ["distance_m", "speed_ref_mps", "grade"]
        missing = [c for c in required if c not in header]
        if missing:
            raise InputError(f"{path}: missing column(s) {', '.join(missing)} (header: {','.join(header)})")
        cols = {}
        for name in required + ["elevation_m", "speed_limit_mps", "stop_s"]:
            if name not in header:
                continue
            j = header.index(name)
            vals = []
            for i, r in enumerate(rows[1:], start=2):
                try:
                    vals.append(float(r[j]))
                except (ValueError, IndexError):
                    raise InputError(f"{path}: row {i}, column {name}: not a number: "
                                     f"{r[j] if j < len(r) else ''!r}") from None
            cols[name] = np.array(vals)
        d = cols["distance_m"]
        nodes = []
        if "stop_s" in cols:
            for s, t in zip(d, cols["stop_s"], strict=True):
                if t > 0:
                    nodes.append(Node(distance_m=float(s - d[0]), service_time_s=float(t),
                                      id=f"stop@{s:.0f}"))
        return cls.from_arrays(d, cols["speed_ref_mps"], cols["grade"],
                               elevation_m=cols.get("elevation_m"),
                               speed_limit_mps=cols.get("speed_limit_mps"), nodes=nodes,
                               step_m=step_m, name=path.stem, source=str(path), **kwargs)

    @classmethod
    def from_vdri(cls, path, *, step_m: float = DEFAULT_STEP_M, **kwargs) -> OperatingCycle:
        """Read a VECTO distance-based driving cycle (``.vdri``).

        Format: header ``<s>,<v>,<grad>,<stop>`` (UTF-8 BOM), sparse rows whose
        values hold until the next ``<s>``; target speed in km/h, gradient in
        %, stop time in s. A row with a stop time becomes a :class:`Node` with
        that service time. Elevation is integrated from the gradient at 1 m
        resolution, so that the grid's elevation is exact.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8-sig")
        except OSError as exc:
            raise InputError(f"{path}: cannot read VECTO cycle ({exc.strerror})") from None
        lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
        if not lines:
            raise InputError(f"{path}: empty VECTO cycle")
        header = [h.strip().strip("<>").lower() for h in lines[0].split(",")]
        for col in ("s", "v", "grad"):
            if col not in header:
                raise InputError(f"{path}: missing column <{col}> (header: {lines[0]})")
        try:
            data = np.array([[float(x) for x in ln.split(",")[: len(header)]] for ln in lines[1:]])
        except ValueError as exc:
            raise InputError(f"{path}: not a number in a data row ({exc})") from None
        if data.ndim != 2 or data.shape[1] != len(header):
            raise InputError(f"{path}: rows do not have {len(header)} columns")
        s = data[:, header.index("s")]
        v = data[:, header.index("v")] / 3.6
        gpct = data[:, header.index("grad")]
        stop = data[:, header.index("stop")] if "stop" in header else np.zeros_like(s)
        if not np.isfinite(data).all():
            raise InputError(f"{path}: NaN in data rows")
        if (np.diff(s) <= 0).any():
            k = int(np.argmax(np.diff(s) <= 0)) + 1
            raise InputError(f"{path}: <s> is not increasing at data row {k + 1} ({s[k]} m)")
        if (v < 0).any():
            raise InputError(f"{path}: negative <v> at data row {int(np.argmax(v < 0)) + 1}")
        s = s - s[0]
        length = s[-1]
        # zero-order hold at 1 m, elevation integrated exactly
        fine = np.arange(0.0, length + 0.5, 1.0)
        idx = np.searchsorted(s, fine, side="right") - 1
        g_fine = gpct[idx] / 100.0
        z_fine = np.concatenate([[0.0], np.cumsum(g_fine[:-1] / np.sqrt(1 + g_fine[:-1] ** 2))])
        n = int(math.ceil(length / step_m - 1e-9)) + 1      # cover the whole cycle
        grid = np.arange(n) * step_m
        fine_ext = np.append(fine, grid[-1] + 1.0)
        z_ext = np.append(z_fine, z_fine[-1] + g_fine[-1] * (grid[-1] + 1.0 - fine[-1]))
        elev = np.interp(grid, fine_ext, z_ext)
        idx_g = np.minimum(np.searchsorted(s, grid, side="right") - 1, s.size - 1)
        v_g = v[idx_g]
        v_g[-1] = v[-1]          # the cycle's final target (0: it ends at standstill)
        # speed limit: the target speed that holds on the segment (VECTO has no separate limit)
        dz = np.diff(elev)
        grade = np.append(dz / np.sqrt(np.maximum(step_m**2 - dz**2, 1e-12)), g_fine[-1])
        nodes = [Node(distance_m=float(grid[-1] if si >= length else round(si / step_m) * step_m),
                      service_time_s=float(t), id=f"stop@{si:.0f}")
                 for si, t in zip(s, stop, strict=True) if t > 0]
        # a stop row holds speed 0 only at its point
        lim = np.where(v_g > 0, v_g, np.nan)
        if np.isnan(lim).all():
            raise InputError(f"{path}: target speed is zero everywhere")
        lim = _fill_nan(lim)
        return cls._finish(grid, v_g, grade, elev, lim, nodes, kwargs.pop("anticipate", True),
                           kwargs.pop("accel_mps2", None), kwargs.pop("decel_mps2", None),
                           kwargs.pop("name", path.stem), str(path))

    @classmethod
    def from_file(cls, path, **kwargs) -> OperatingCycle:
        """Read a ``.csv`` or ``.vdri`` cycle by its suffix."""
        suffix = Path(path).suffix.lower()
        if suffix == ".vdri":
            return cls.from_vdri(path, **kwargs)
        if suffix == ".csv":
            return cls.from_csv(path, **kwargs)
        raise InputError(f"{path}: unknown cycle format {suffix!r} (expected .csv or .vdri)")


def merge_close_nodes(nodes, step_m):
    """Merge nodes on the same or adjacent grid points into one.

    A standstill is a single grid point, so two stops closer than two steps
    (e.g. VECTO's stop rows 10 m apart) become one node at the first position
    whose times, mass changes and charger power are combined (times and
    masses added, charger the stronger one). The ids are joined with ``+``.
    A node one step from the start (where every cycle starts at standstill)
    moves to the start.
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


def _fill_nan(a: np.ndarray) -> np.ndarray:
    idx = np.arange(a.size)
    good = ~np.isnan(a)
    return np.interp(idx, idx[good], a[good])
