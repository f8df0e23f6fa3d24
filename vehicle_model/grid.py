"""The distance grid of an operating cycle: its points, its end and its size.

The kernels (:mod:`vehicle_model.kernel`) integrate each segment with its own
length ``ds = s[k+1] - s[k]``, so a grid may have segments of any length.

* :func:`event_grid` (the default of every cycle reader): every *event* of the
  cycle (a target-speed breakpoint, a stop, a speed-limit change, the ends of a
  short dip) is a grid point, and each stretch between two events is divided
  into equal segments no longer than ``step_m`` (:func:`uniform_grid` on that
  stretch). Nothing the cycle says happens between two grid points. Given the
  stretches' target speeds (every cycle reader passes them: VECTO, CSV, SUMO
  routes), a stretch faster than :data:`STEP_SPEED_MPS` gets proportionally
  longer segments, up to :data:`STEP_STRETCH_MAX` times ``step_m``
  (:func:`stretch_step`): the grid
  resolves time, as time-step models do, where a fixed length would spend its
  points on fast, steady driving.
* :func:`uniform_grid`: equal segments only.

Neither grid extends the route past its own end:

* when the route length ``L`` is a whole number of steps (within 1 um), the
  grid is ``k * step_m`` exactly (the requested step);
* otherwise the step is shortened to ``L / ceil(L / step_m)`` so that a whole
  number of equal segments ends exactly at ``L``; the grid is never coarser
  than asked. A step longer than the route gives 2 points, ``0`` and ``L``.

:data:`MAX_GRID_POINTS` bounds the size of a grid before anything is
allocated (memory guard).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from vehicle_model.errors import InputError

__all__ = ["DEFAULT_STEP_M", "MAX_GRID_POINTS", "MIN_CYCLE_LENGTH_M", "GRID_BYTES_PER_POINT",
           "MIN_SEGMENT_M", "STEP_SPEED_MPS", "STEP_STRETCH_MAX", "check_step", "check_grid_size",
           "uniform_grid", "event_grid", "stretch_step", "nearest_index"]

#: default grid step [m]
DEFAULT_STEP_M = 10.0
#: up to this target speed a segment is at most ``step_m`` long [m/s]: 60 km/h, where the
#: default 10 m take 0.6 s (:func:`stretch_step`)
STEP_SPEED_MPS = 60.0 / 3.6
#: the longest segment of a fast stretch, in steps: 1.5 ``step_m`` from 90 km/h on.
#: Assumption, measured (docs/model.md, "Event-exact grid"): with 10 m the nine VECTO
#: cycles stay within 0.5 % of a 0.5 m grid for every preset (worst 0.46 %, Suburban,
#: hybrid; 0.44 % at uniform 10 m); LongHaul needs 28 % fewer points. 2 steps (20 m)
#: moved Coach by 0.55 %.
STEP_STRETCH_MAX = 1.5
#: most points a grid may have. Reason: a simulation with its trace needs about
#: :data:`GRID_BYTES_PER_POINT` per point (measured: 2,000 km at 1 m = 2e6 points
#: used 1.1 GB, 4e6 points 2.0 GB), so 1e7 points is about 5 GB: 10,000 km at
#: 1 m or 100,000 km at the default 10 m. Raise it here for a bigger machine.
MAX_GRID_POINTS = 10_000_000
#: memory per grid point of a simulation with its trace [bytes] (measured, see above)
GRID_BYTES_PER_POINT = 520
#: shortest route a cycle may have [m]: below it the step and the kernel's
#: ``ds`` lose their meaning in double precision
MIN_CYCLE_LENGTH_M = 1e-6

#: events closer than this to a point already on the grid are that point [m]: VECTO
#: cycles give distances in whole metres, SUMO positions in centimetres; below it a
#: segment only adds round-off
MIN_SEGMENT_M = 0.01

# a route length within this of a whole number of steps keeps the requested step [m]
_WHOLE_STEPS_TOL_M = 1e-6


def _check_length(length_m, where: str) -> float:
    """The route length as a float; InputError when it is not finite or below
    :data:`MIN_CYCLE_LENGTH_M`."""
    length = float(length_m)
    if not math.isfinite(length):
        raise InputError(f"{where}: the route length is not finite ({length})")
    if length < MIN_CYCLE_LENGTH_M:
        raise InputError(f"{where}: the cycle is shorter than {MIN_CYCLE_LENGTH_M:g} m "
                         f"(length {length:.3g} m)")
    return length


def check_step(step_m, where: str) -> float:
    """``step_m`` as a float, or an :class:`InputError` naming ``--step``/``step_m``.

    Parameters
    ----------
    step_m : float
        Grid step [m]; finite and > 0.
    where : str
        Prefix of the message (the file or cycle name).
    """
    if isinstance(step_m, bool) or not isinstance(step_m, numbers.Real):
        raise InputError(f"{where}: step_m (--step) must be a number > 0 [m], got {step_m!r}")
    step = float(step_m)
    if not (math.isfinite(step) and step > 0):
        raise InputError(f"{where}: step_m (--step) must be a finite number > 0 [m], got {step}")
    return step


def check_grid_size(n_points: float, what: str, where: str, length_m: float) -> None:
    """Refuse a grid of more than :data:`MAX_GRID_POINTS` points before it is allocated.

    Parameters
    ----------
    n_points : float
        Points the grid would have (may be huge or inf).
    what : str
        What the grid is, e.g. ``"at step_m 0.001 m"``.
    where : str
        Prefix of the message.
    length_m : float
        Route length [m] (for the suggested step).
    """
    if n_points > MAX_GRID_POINTS:
        gb = n_points * GRID_BYTES_PER_POINT / 1e9
        finest = length_m / (MAX_GRID_POINTS - 1)
        raise InputError(
            f"{where}: the {length_m:.6g} m route {what} needs {n_points:.3g} grid points "
            f"(about {gb:.3g} GB), more than the limit of {MAX_GRID_POINTS:.0e} points "
            f"(vehicle_model.grid.MAX_GRID_POINTS); use --step {_round_up(finest)} or more")


def _round_up(x: float) -> str:
    """``x`` rounded up to 2 significant digits, as text."""
    e = math.floor(math.log10(x)) - 1
    return f"{math.ceil(x / 10.0**e) * 10.0**e:.6g}"


def uniform_grid(length_m: float, step_m, where: str) -> tuple[np.ndarray, float]:
    """The grid ``0 .. length_m`` of equal segments no longer than ``step_m``.

    Parameters
    ----------
    length_m : float
        Route length ``L`` [m]; at least :data:`MIN_CYCLE_LENGTH_M`.
    step_m : float
        Requested step [m] (``--step``).
    where : str
        Prefix of error messages (file or cycle name).

    Returns
    -------
    grid : numpy.ndarray
        ``k * h`` for ``k = 0 .. n``; the last point is ``L`` (see the module
        docstring); at least 2 points.
    h : float
        The step used [m]: ``step_m`` when ``L`` is a whole number of steps,
        else ``L / ceil(L / step_m)`` (< ``step_m``).

    Raises
    ------
    InputError
        A bad step, a route shorter than :data:`MIN_CYCLE_LENGTH_M`, or a grid
        of more than :data:`MAX_GRID_POINTS` points.
    """
    step = check_step(step_m, where)
    length = _check_length(length_m, where)
    n_float = length / step
    check_grid_size(n_float + 1.0, f"at step_m {step:g} m", where, length)
    n = int(math.floor(n_float + 1e-9))
    if n >= 1 and n * step >= length - _WHOLE_STEPS_TOL_M:
        return np.arange(n + 1) * step, step
    n = max(int(math.ceil(n_float)), 1)
    h = length / n
    grid = np.arange(n + 1) * h
    grid[-1] = length
    return grid, h


def stretch_step(step_m: float, speed_mps) -> np.ndarray:
    """Longest segment of a stretch driven at target speed ``speed_mps`` [m].

    ``step_m`` up to :data:`STEP_SPEED_MPS`, then proportional to the speed (a segment
    lasts at most ``step_m / STEP_SPEED_MPS``: 0.6 s at the default 10 m), at most
    :data:`STEP_STRETCH_MAX` ``step_m``. Halving ``step_m`` halves every segment, so a
    step study converges as with equal segments.
    """
    v = np.nan_to_num(np.asarray(speed_mps, dtype=np.float64), nan=0.0)
    return step_m * np.clip(v / STEP_SPEED_MPS, 1.0, STEP_STRETCH_MAX)


def event_grid(length_m: float, step_m, events, where: str, speed_at=None) -> np.ndarray:
    """The grid ``0 .. length_m`` through every event, no segment longer than ``step_m``
    (or, given ``speed_at``, than :func:`stretch_step` of the stretch's target speed).

    Parameters
    ----------
    length_m : float
        Route length ``L`` [m].
    step_m : float
        Longest segment [m] (``--step``).
    events : array_like
        Distances [m] that must be grid points (breakpoints, stops, limit changes);
        values outside ``(0, L)`` are ignored, events closer than
        :data:`MIN_SEGMENT_M` to the previous one are merged into it.
    where : str
        Prefix of error messages.
    speed_at : callable, optional
        Target speed [m/s] at given distances [m] (evaluated at each stretch's middle);
        None: segments no longer than ``step_m`` everywhere.

    Returns
    -------
    numpy.ndarray
        Increasing distances from 0 to ``L``: the events, and between two
        consecutive events the points of :func:`uniform_grid` on that stretch
        (equal segments no longer than the stretch's step; the requested step itself
        where the stretch is a whole number of steps).
    """
    step = check_step(step_m, where)
    length = _check_length(length_m, where)
    ev = np.asarray(events, dtype=np.float64).ravel()
    ev = np.unique(ev[(ev > MIN_SEGMENT_M) & (ev < length - MIN_SEGMENT_M)])
    if ev.size > 1:
        keep = np.concatenate([[True], np.diff(ev) >= MIN_SEGMENT_M])
        ev = ev[keep]
    knots = np.concatenate([[0.0], ev, [length]])
    gaps = np.diff(knots)
    if speed_at is not None:
        step = stretch_step(step, speed_at(0.5 * (knots[:-1] + knots[1:])))
    counts = np.maximum(np.ceil(gaps / step - 1e-9), 1.0)
    check_grid_size(float(counts.sum()) + 1.0, f"at step_m {float(step_m):g} m", where, length)
    counts = counts.astype(np.int64)
    # equal parts of each stretch; the stretch's end is its next knot exactly
    idx = np.repeat(np.arange(gaps.size), counts)
    j = np.arange(idx.size) - np.repeat(np.cumsum(counts) - counts, counts)
    grid = np.empty(idx.size + 1)
    grid[:-1] = knots[idx] + j * (gaps[idx] / counts[idx])
    grid[-1] = length
    return grid


def nearest_index(grid, distance_m) -> np.ndarray:
    """Index of the grid point nearest to each distance (ties to the lower point) [-]."""
    g = np.asarray(grid, dtype=np.float64)
    d = np.atleast_1d(np.asarray(distance_m, dtype=np.float64))
    k = np.clip(np.searchsorted(g, d), 1, g.size - 1)
    lower = (d - g[k - 1]) <= (g[k] - d)
    return np.where(lower, k - 1, k).astype(np.int64)
