"""Reading cycle files (CSV, VECTO ``.vdri``) into operating cycles, and the shipped cycles.

:func:`read_columns` decodes a file, splits it into rows, checks every row
against the header and every value for being a finite number, and returns
the known columns as arrays together with the line number of each row (for
messages). :func:`csv_cycle` and :func:`vdri_cycle` turn those columns into
an :class:`~vehicle_model.cycle.OperatingCycle` (they are the bodies of
``OperatingCycle.from_csv`` / ``from_vdri``; the format rules are documented
there); the physical checks of the samples are in
:mod:`vehicle_model.cycle_checks`.

Every problem is an :class:`~vehicle_model.errors.InputError` naming the file
and the row (its line number in the file, the header being row 1 when there
are no comment lines) and column.

Shipped cycles: the VECTO mission cycles in ``vehicle_model/data/vecto/*.vdri``
are *resources*, found by name (:func:`cycle_resources`,
:func:`resource_path`), so they work from an installed package.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np

from vehicle_model import cycle_checks as checks
from vehicle_model.errors import InputError
from vehicle_model.grid import event_grid

__all__ = ["read_text", "read_columns", "csv_cycle", "vdri_cycle", "cycle_resources", "resource_path",
           "parse_number"]

# a decimal number as written by people and programs: no '_', no hex, no nan/inf
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_NONFINITE = {"nan", "inf", "infinity"}


def read_text(path, what: str) -> str:
    """The text of a UTF-8 file (a UTF-8 byte-order mark is accepted).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what : str
        What the file is, for the message (``"cycle file"``).

    Raises
    ------
    InputError
        ``<file>: cannot read <what> (<reason>)`` for a missing, unreadable
        file or a directory; ``<file>: not a UTF-8 text file (...)`` for any
        other encoding, binary data or NUL bytes.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise InputError(f"{path}: not a UTF-8 text file (it starts with a UTF-16 byte-order mark; "
                         "save it as UTF-8)")
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise InputError(f"{path}: not a UTF-8 text file (NUL byte at offset {nul}: binary data "
                         "or UTF-16/32)")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise InputError(f"{path}: not a UTF-8 text file (byte 0x{raw[exc.start]:02x} on line {line} "
                         "is not UTF-8; save it as UTF-8)") from None


def parse_number(text: str, where: str) -> float:
    """A finite decimal number, or an :class:`InputError` ``<where>: not a number: ...``.

    Accepted: ``12``, ``-1.5``, ``.5``, ``3e-4`` (surrounding blanks ignored).
    Refused: empty fields, ``nan``/``inf``, hexadecimal, ``2_0``, decimal commas,
    and values that overflow to infinity.
    """
    t = text.strip()
    if not _NUMBER.fullmatch(t):
        if t.lstrip("+-").lower() in _NONFINITE:
            raise InputError(f"{where}: not a finite number: {text!r}")
        raise InputError(f"{where}: not a number: {text!r}")
    x = float(t)
    if not math.isfinite(x):
        raise InputError(f"{where}: not a finite number: {text!r}")
    return x


def _rows(path: Path, text: str):
    """(line number, fields) of each record, without blank and ``#`` comment lines."""
    reader = csv.reader(io.StringIO(text, newline=""))
    out = []
    try:
        for fields in reader:
            if not fields or all(not f.strip() for f in fields) or fields[0].lstrip().startswith("#"):
                continue
            out.append((reader.line_num, fields))
    except csv.Error as exc:
        raise InputError(f"{path}: row {reader.line_num}: not valid CSV ({exc})") from None
    return out


def read_columns(path, *, what: str, required, optional=(), normalise=lambda h: h, empty: str):
    """The known numeric columns of a comma-separated file with one header row.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what : str
        What the file is, for messages (``"cycle file"``).
    required, optional : sequence of str
        Column names (after ``normalise``); other columns are ignored.
    normalise : callable
        Header cell -> column name (``<s>`` -> ``s`` for VECTO).
    empty : str
        Message for a file without a header.

    Returns
    -------
    columns : dict of str to numpy.ndarray
        The required and the present optional columns (float64).
    lines : numpy.ndarray
        Line number of each data row in the file.
    header : list of str
        The header as written.

    Raises
    ------
    InputError
        Missing or duplicate columns, a row with more or fewer fields than
        the header, a value that is not a finite number.
    """
    path = Path(path)
    rows = _rows(path, read_text(path, what))
    if not rows:
        raise InputError(f"{path}: {empty}")
    head_line, raw_header = rows[0]
    header = [h.strip() for h in raw_header]
    names = [normalise(h) for h in header]
    seen = {}
    for j, name in enumerate(names):
        if name and name in seen:
            raise InputError(f"{path}: row {head_line}: column {header[j]!r} appears twice in the header "
                             f"(fields {seen[name] + 1} and {j + 1})")
        seen[name] = j
    missing = [c for c in required if c not in seen]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)} (header: {','.join(header)})")
    width = len(header)
    for line, fields in rows[1:]:
        if len(fields) != width:
            hint = (" (decimal commas? write decimals with '.')" if len(fields) > width
                    else " (a missing value?)")
            raise InputError(f"{path}: row {line}: {len(fields)} fields, the header has {width}{hint}")
    wanted = [c for c in (*required, *optional) if c in seen]
    columns = {}
    for name in wanted:
        j = seen[name]
        columns[name] = np.array(
            [parse_number(fields[j], f"{path}: row {line}, column {header[j]}") for line, fields in rows[1:]],
            dtype=np.float64)
    lines = np.array([line for line, _ in rows[1:]], dtype=np.int64)
    return columns, lines, header


# --------------------------------------------------------------------------- cycles from files
def csv_cycle(cls, path, step_m, **kwargs):
    """:meth:`OperatingCycle.from_csv <vehicle_model.cycle.OperatingCycle.from_csv>` (see there)."""
    from vehicle_model.cycle import Node

    path = Path(path)
    where = str(path)
    cols, rows, header = read_columns(
        path, what="cycle file", required=("distance_m", "speed_ref_mps"),
        optional=("grade", "elevation_m", "speed_limit_mps", "stop_s"), empty="empty cycle file")
    d, v = cols["distance_m"], cols["speed_ref_mps"]
    checks.check_distance(where, rows, d)
    z = cols.get("elevation_m")
    grade = cols.get("grade")
    if grade is None:
        if z is None:
            raise InputError(f"{path}: missing column(s) grade (header: {','.join(header)}; "
                             "or give elevation_m)")
        grade = checks.grade_from_elevation_rows(d, z)  # from_arrays checks the elevation
    nodes = []
    stop = cols.get("stop_s")
    if stop is not None:
        bad = stop < 0
        if bad.any():
            k = int(np.argmax(bad))
            raise InputError(f"{path}: row {rows[k]}, column stop_s: negative stop time "
                             f"{stop[k]:g} s (0 = no stop)")
        nodes = [Node(distance_m=float(s - d[0]), service_time_s=float(t), id=f"stop@{s:.0f}")
                 for s, t in zip(d, stop, strict=True) if t > 0]
    zero = v <= 0
    both = zero[1:] & zero[:-1]
    if both.any():
        k = int(np.argmax(both))
        raise InputError(f"{path}: rows {rows[k]}-{rows[k + 1]}, column speed_ref_mps: the target "
                         f"speed is 0 on consecutive rows ({d[k]:g} m and {d[k + 1]:g} m); a "
                         "standstill is one row (its duration in stop_s)")
    both = z is not None and "grade" in cols
    if both:
        checks.check_grade_matches_elevation(where, rows, d, grade, z)
    cycle = cls.from_arrays(d, v, grade, elevation_m=None if both else z,
                            speed_limit_mps=cols.get("speed_limit_mps"), speed_limit_caps=True,
                            nodes=nodes, step_m=step_m, name=kwargs.pop("name", path.stem),
                            source=where, rows=rows, **kwargs)
    if both:  # the grade drives the model, the given elevation is kept for display
        cycle = replace(cycle, elevation_m=np.interp(cycle.distance_m, d - d[0], z))
    return cycle


def vdri_cycle(cls, path, step_m, **kwargs):
    """:meth:`OperatingCycle.from_vdri <vehicle_model.cycle.OperatingCycle.from_vdri>` (see there).

    The grid (:func:`vehicle_model.grid.event_grid`) holds every row where the
    target speed changes and every stop row: each segment then lies within one
    row's target, which holds on it (the segment's *plateau*); a grid point gets
    the lower of the targets on its two sides. Grade rows are not grid points:
    the elevation is the exact integral of the gradient (piecewise linear in
    ``s``), so each segment's grade is the mean grade over it and the potential
    energy is exact.
    """
    from vehicle_model.cycle import Node, stop_midpoints

    path = Path(path)
    where = str(path)
    cols, rows, header = read_columns(
        path, what="VECTO cycle", required=("<s>", "<v>", "<grad>"), optional=("<stop>", "<pto>"),
        normalise=lambda h: f"<{h.strip('<>').strip().lower()}>", empty="empty VECTO cycle")
    s = cols["<s>"]
    v = cols["<v>"] / 3.6
    gpct = cols["<grad>"]
    checks.check_distance(where, rows, s, "<s>")
    checks.check_speed(where, rows, v, "<v>", "km/h", 3.6)
    checks.check_grade(where, rows, gpct / 100.0, "<grad>", percent=True)
    stop = cols.get("<stop>", np.zeros_like(s))
    if (stop < 0).any():
        k = int(np.argmax(stop < 0))
        raise InputError(f"{path}: row {rows[k]}, column <stop>: negative stop time {stop[k]:g} s "
                         "(0 = no stop)")
    pto = cols.get("<pto>")
    if pto is not None and (pto != 0).any():
        k = int(np.argmax(pto != 0))
        raise InputError(f"{path}: row {rows[k]}, column <PTO>: power take-off operation "
                         f"({pto[k]:g}) is not modelled; VECTO drives the PTO from a separate "
                         "cycle (.vptoc) during the stops: remove the <PTO> column, or set its "
                         "values to 0 to drive the cycle without PTO")
    s = s - s[0]
    length = s[-1]
    if length < 1e-6:
        raise InputError(f"{where}: the cycle is shorter than 1e-06 m (length {length:.3g} m)")
    # a row with target 0 (a stop row) holds only at its point: from there the next
    # row's target applies (VECTO drives off after the stop)
    v_hold = v.copy()
    for i in range(v.size - 2, -1, -1):
        if v_hold[i] <= 0.0:
            v_hold[i] = v_hold[i + 1]
    # events: where the target changes, the stops (and midpoints between close stops)
    vchange = np.nonzero(np.diff(v_hold) != 0.0)[0] + 1
    stops_at = np.where(s[stop > 0] >= length, length, s[stop > 0])
    standstills = np.append(stops_at, length) if v[-1] <= 0 else stops_at

    def hold_at(x):
        """The row target that holds at distances ``x`` (a VECTO row holds until the next)."""
        return v_hold[np.clip(np.searchsorted(s, x, side="right") - 1, 0, s.size - 1)]

    # (a faster stretch gets longer segments: grid.stretch_step)
    grid = event_grid(length, step_m, np.concatenate([s[vchange], stops_at,
                                                      stop_midpoints(standstills)]), where,
                      speed_at=hold_at)
    # exact elevation: the gradient holds from its row to the next, z piecewise linear
    g_row = gpct / 100.0
    slope = g_row / np.sqrt(1.0 + g_row**2)          # dz/ds along the road
    z_row = np.concatenate([[0.0], np.cumsum(np.diff(s) * slope[:-1])])
    r = np.clip(np.searchsorted(s, grid, side="right") - 1, 0, s.size - 1)
    elev = z_row[r] + slope[r] * (grid - s[r])
    grade = np.append(np.diff(elev) / np.sqrt(np.maximum(np.diff(grid) ** 2 - np.diff(elev) ** 2,
                                                          1e-12)), g_row[r[-1]])
    # the row's target holds on each segment (every change is a grid point)
    mid = 0.5 * (grid[:-1] + grid[1:])
    plateau = hold_at(mid)
    v_g = np.fmin(np.append(np.nan, plateau), np.append(plateau, np.nan))
    v_g[-1] = v[-1]          # the cycle's final target (0: it ends at standstill)
    nodes = [Node(distance_m=float(min(si, length)), service_time_s=float(t), id=f"stop@{si:.0f}")
             for si, t in zip(s, stop, strict=True) if t > 0]
    # speed limit: the target speed that holds on the segment (VECTO has no separate limit)
    lim = np.where(v_g > 0, v_g, np.nan)
    if np.isnan(lim).all():
        if v.max() > 0:
            raise InputError(f"{path}: at a step of {float(np.max(np.diff(grid))):g} m no grid "
                             f"point has a positive target speed (the cycle is {length:g} m long); "
                             "use a smaller --step")
        raise InputError(f"{path}: target speed is zero everywhere")
    lim = _fill_nan(lim)
    return cls.from_event_grid(grid, v_g, grade, elev, lim, nodes, kwargs.pop("anticipate", True),
                       kwargs.pop("accel_mps2", None), kwargs.pop("decel_mps2", None),
                       kwargs.pop("name", path.stem), where, plateau=plateau)


def _fill_nan(a: np.ndarray) -> np.ndarray:
    idx = np.arange(a.size)
    good = ~np.isnan(a)
    return np.interp(idx, idx[good], a[good])


# --------------------------------------------------------------------------- resources
def _resource_dir():
    return resources.files("vehicle_model") / "data" / "vecto"


def cycle_resources() -> list[str]:
    """Names of the shipped cycles (VECTO mission cycles), e.g. ``LongHaul``.

    Each is usable as ``OperatingCycle.from_resource(name)`` and as
    ``truck-energy evaluate --cycle NAME``.
    """
    return sorted(p.name[:-5] for p in _resource_dir().iterdir() if p.name.endswith(".vdri"))


def resource_path(name: str) -> Path:
    """The file of a shipped cycle by its name (``LongHaul`` or ``LongHaul.vdri``, any case).

    Raises
    ------
    InputError
        An unknown name; the message lists the shipped cycles.
    """
    names = cycle_resources()
    stem = str(name)
    if stem.lower().endswith(".vdri"):
        stem = stem[:-5]
    match = [n for n in names if n == stem] or [n for n in names if n.lower() == stem.lower()]
    if len(match) != 1:
        raise InputError(f"{name}: no such cycle file, and not a shipped cycle "
                         f"(shipped cycles: {', '.join(names)})")
    return Path(str(_resource_dir() / f"{match[0]}.vdri"))
