"""The output folder of a batch: the lock, the Parquet parts, reading them back.

Layout of OUTDIR
----------------
* ``results/part-<unit_id>.parquet``: one file per completed work unit,
  written to a temporary file (a name unique per writer) and renamed, so a
  part is complete or absent.
* ``.lock``: held (``fcntl.flock``) by the batch writing here, with its pid; a
  second batch into the same folder refuses at once.
* ``corrupt/``: parts that could not be read, moved aside (their cases are
  computed again).

Every part has one schema for its special columns: ``nodes`` is a
``list<struct<id: string, distance_m: double, arrival_time_s: double, ...>>``
(:data:`NODE_FIELDS`; null for a case without a mission), and the Parquet
schema metadata key ``truck_energy`` holds a JSON object: the tool and its
version, the unit's source, kind, traffic mode, seed, grid step and the base
vehicles' parameters (the frame's ``attrs``, set by the worker; see
docs/formats.md). :func:`read_part_metadata` reads it back.

Every OS error (read-only folder, permission denied, disk full, ``-o``
naming a file, a parent that cannot be created) is one
:class:`~vehicle_model.errors.InputError` naming the path and the reason;
the parts written before stay valid.
"""

from __future__ import annotations

import functools
import json
import math
import os
import secrets
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from vehicle_model.errors import InputError

__all__ = ["ID_COLUMNS", "OutputLock", "prepare_outdir", "results_dir", "stored_cases", "stored_case_ids",
           "forget_cases", "write_part", "read_results", "write_output", "frame_to_csv",
           "LEGACY_WORKER_FAILED", "NODE_FIELDS", "METADATA_KEY", "read_part_metadata", "part_table",
           "column_type", "results_dataset", "read_results_table", "results_frame", "table_to_csv"]

#: columns that describe a case (not figures)
ID_COLUMNS = ("case_id", "unit_id", "source", "source_kind", "truck", "vehicle", "kind", "traffic",
              "error")
#: error prefix of infrastructure failures that earlier versions stored as results (recomputed)
LEGACY_WORKER_FAILED = "worker failed:"
#: the struct fields of the ``nodes`` column, in order: (name, Arrow type name); a node key not
#: listed is stored too (double when numeric, else string)
NODE_FIELDS = (("id", "string"), ("distance_m", "float64"), ("arrival_time_s", "float64"),
               ("soc_arrival", "float64"), ("charger_power_kw", "float64"), ("charging_time_s", "float64"),
               ("dwell_time_s", "float64"), ("departure_time_s", "float64"), ("soc_departure", "float64"),
               ("mass_delta_kg", "float64"), ("mass_kg", "float64"))
#: the Parquet schema metadata key of a part (a JSON object)
METADATA_KEY = "truck_energy"
_LOCK = ".lock"
_CORRUPT = "corrupt"


def _why(exc: OSError) -> str:
    return " ".join(str(exc.strerror or exc).split())


def results_dir(outdir) -> Path:
    return Path(outdir) / "results"


def prepare_outdir(outdir) -> Path:
    """Create ``OUTDIR/results``; InputError when it cannot be (a file of that name, no permission...)."""
    p = Path(outdir)
    if p.exists() and not p.is_dir():
        raise InputError(f"{p}: not a folder (a file of that name exists)")
    try:
        results_dir(p).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{p}: cannot create the output folder ({_why(exc)})") from None
    return p


class OutputLock:
    """Exclusive lock of an output folder (``OUTDIR/.lock``, ``fcntl.flock``, holds the pid).

    Use as a context manager; raises :class:`InputError`
    ``<outdir>: another batch is writing here (pid N)`` when it is taken.
    """

    def __init__(self, outdir):
        self.outdir = Path(outdir)
        self.fd = None

    def __enter__(self):
        import fcntl

        path = self.outdir / _LOCK
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise InputError(f"{self.outdir}: cannot write ({_why(exc)})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise InputError(f"{self.outdir}: another batch is writing here (pid {pid})") from None
        except OSError as exc:        # no locking on this file system: go on unprotected
            warnings.warn(f"{path}: cannot lock the output folder ({_why(exc)}); do not run two "
                          "batches into it at once", stacklevel=2)
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        except OSError as exc:
            os.close(fd)
            raise InputError(f"{path}: cannot write ({_why(exc)})") from None
        self.fd = fd
        for tmp in [*results_dir(self.outdir).glob(".part-*.tmp"), *self.outdir.glob(".*.csv.*.tmp"),
                    *self.outdir.glob(".*.png.*.tmp")]:              # left by a killed writer
            _cleanup(tmp)
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)         # releases the flock
            self.fd = None
        return False


# --------------------------------------------------------------------------- parts
def _parts(outdir) -> list[Path]:
    d = results_dir(outdir)
    return sorted(d.glob("part-*.parquet")) if d.is_dir() else []


def _move_aside(outdir, part: Path, exc: Exception) -> None:
    dest_dir = Path(outdir) / _CORRUPT
    dest = dest_dir / part.name
    try:
        dest_dir.mkdir(exist_ok=True)
        k = 1
        while dest.exists():
            dest, k = dest_dir / f"{part.stem}.{k}{part.suffix}", k + 1
        os.replace(part, dest)
    except OSError as err:
        raise InputError(f"{part}: unreadable part, and cannot move it aside ({_why(err)})") from None
    reason = " ".join(str(exc).split())[:200]
    warnings.warn(f"{part}: unreadable part ({type(exc).__name__}: {reason}); moved to {dest}, its "
                  "cases are computed again", stacklevel=3)


def stored_cases(outdir) -> dict:
    """``case_id -> error`` (None when ok) of the stored parts.

    An unreadable part is moved to ``OUTDIR/corrupt/`` with a warning (its
    cases count as not stored).
    """
    import pyarrow.parquet as pq

    out: dict = {}
    for f in _parts(outdir):
        try:
            t = pq.read_table(f, columns=["case_id", "error"])
            ids, errs = t.column("case_id").to_pylist(), t.column("error").to_pylist()
        except Exception as exc:  # noqa: BLE001 - whatever is wrong with it, it is recomputed
            _move_aside(outdir, f, exc)
            continue
        out.update(zip(ids, errs, strict=True))
    return out


def stored_case_ids(outdir) -> set:
    """The case ids already in ``OUTDIR/results/part-*.parquet`` (see :func:`stored_cases`)."""
    return set(stored_cases(outdir))


def forget_cases(outdir, drop) -> int:
    """Remove the stored rows for which ``drop(case_id, error)`` is true (their cases are recomputed).

    Each part concerned is rewritten atomically without them (or removed when
    nothing is left). Returns the number of rows removed.
    """
    import pyarrow.parquet as pq

    n = 0
    for f in _parts(outdir):
        t = pq.read_table(f, columns=["case_id", "error"])
        mask = [bool(drop(c, e)) for c, e in zip(t.column("case_id").to_pylist(),
                                                 t.column("error").to_pylist(), strict=True)]
        if not any(mask):
            continue
        n += sum(mask)
        if all(mask):
            _unlink(f)
            continue
        table = pq.read_table(f)
        keep = table.filter([not m for m in mask])
        _atomic(f, lambda tmp, t=keep: pq.write_table(t, tmp))
    return n


def _unlink(path: Path) -> None:
    try:
        path.unlink(missing_ok=True)
    except OSError as exc:
        raise InputError(f"{path}: cannot remove ({_why(exc)})") from None


def _atomic(final: Path, write) -> Path:
    """``write(tmp)`` then rename to ``final``; the temporary name is unique per writer."""
    tmp = final.with_name(f".{final.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        write(tmp)
        os.replace(tmp, final)
    except OSError as exc:
        _cleanup(tmp)
        hint = "; the parts written before are kept: re-run to resume" if final.name.startswith("part-") \
            else ""
        raise InputError(f"{final}: cannot write ({_why(exc)}){hint}") from None
    except BaseException:
        _cleanup(tmp)
        raise
    return final


def _cleanup(tmp: Path) -> None:
    try:
        tmp.unlink(missing_ok=True)
    except OSError:
        pass


def _is_null(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def _node_struct(values):
    """The Arrow type of the ``nodes`` column: :data:`NODE_FIELDS` and any other key found."""
    import pyarrow as pa

    names = [n for n, _ in NODE_FIELDS]
    fields = [pa.field(n, getattr(pa, t)()) for n, t in NODE_FIELDS]
    extra: dict = {}
    for nodes in values:
        for nd in nodes if not _is_null(nodes) else ():
            for k, v in nd.items():
                if k not in names and not _is_null(v):
                    numeric = isinstance(v, (int, float)) and not isinstance(v, bool)
                    extra[k] = extra.get(k, True) and numeric
    fields += [pa.field(k, pa.float64() if num else pa.string()) for k, num in extra.items()]
    return pa.list_(pa.struct(fields))


def _nodes_column(values):
    import pyarrow as pa

    values = [None if _is_null(v) else [dict(nd) for nd in v] for v in values]
    typ = _node_struct(values)
    strings = {f.name for f in typ.value_type if f.type == pa.string()}
    for nodes in values:
        for nd in nodes or ():
            for k in strings:
                if nd.get(k) is not None:
                    nd[k] = str(nd[k])
    return pa.array(values, type=typ)


def part_table(frame: pd.DataFrame):
    """A unit's rows as an Arrow table: ``nodes`` as ``list<struct>`` and the schema metadata
    (:data:`METADATA_KEY`: the tool version and the frame's ``attrs``).

    A figure with no value in this unit (e.g. ``stall_distance_m`` when no truck
    stalled, every figure of a failed case) keeps its own type (:func:`column_type`)
    rather than Arrow's ``null``, so that every part types each figure alike; a string
    column with no value (``error`` when every case ran) stays ``null``, as pandas
    reads it (None) and as earlier versions stored it.
    """
    from sumo_bridge.cli_common import DIST, tool_version

    table = _arrow_table(frame)
    meta = {"tool": DIST, "version": _version(tool_version), **_plain(frame.attrs)}
    schema_meta = dict(table.schema.metadata or {})
    schema_meta[METADATA_KEY.encode()] = json.dumps(meta).encode()
    return table.replace_schema_metadata(schema_meta)


@functools.cache
def _version(tool_version) -> str:
    return tool_version()           # (importlib.metadata: ~1 ms a call)


def _arrow_table(frame: pd.DataFrame):
    """The frame's columns as Arrow arrays, column by column (NaN and None as null, as
    ``pyarrow.Table.from_pandas`` converts them), ``nodes`` as ``list<struct>``; without
    pandas' schema metadata (its columns read back alike: no pandas extension type but
    strings). A frame with other extension types goes through ``from_pandas``."""
    import pyarrow as pa

    names, arrays = [], []
    frame = frame.copy(deep=False)
    frame.attrs = {}                       # (every column taken would copy them)
    known = (pd.StringDtype, pd.ArrowDtype)
    simple = all(not isinstance(t, pd.api.extensions.ExtensionDtype) or isinstance(t, known)
                 for c, t in frame.dtypes.items() if c != "nodes")
    if not simple:
        plain = frame.drop(columns=["nodes"]) if "nodes" in frame else frame
        table = pa.Table.from_pandas(plain, preserve_index=False)
    for name, col in frame.items():
        if name == "nodes":
            arr = pa.array(col.array) if isinstance(col.dtype, pd.ArrowDtype) else _nodes_column(col)
        elif not simple:
            arr = table.column(name)
        elif isinstance(col.dtype, (pd.StringDtype, pd.ArrowDtype)):
            arr = pa.array(col.array)
        else:
            arr = pa.array(col.to_numpy(), from_pandas=True)
        if pa.types.is_null(arr.type) and name not in _STRING_COLUMNS:
            arr = pa.nulls(len(frame), column_type(name))
        names.append(name)
        arrays.append(arr)
    return pa.table(arrays, names=names)


#: columns of the results that are not numbers: strings (and the booleans)
_STRING_COLUMNS = (*ID_COLUMNS, "cycle")
_BOOL_COLUMNS = ("stalled", "feasible")
_INT_COLUMNS = ("n_nodes", "traffic_waits")


def column_type(name: str):
    """The Arrow type of a results column: string for the case's identifiers, bool,
    int64 for counts, else float64 (every figure is a number)."""
    import pyarrow as pa

    if name in _STRING_COLUMNS:
        return pa.large_string()
    if name in _BOOL_COLUMNS:
        return pa.bool_()
    if name in _INT_COLUMNS:
        return pa.int64()
    return pa.float64()


def _plain(obj):
    """JSON-able copy of the frame's attrs (numpy scalars as numbers, NaN as None)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):
        obj = obj.item()
    if isinstance(obj, float) and math.isnan(obj):
        return None
    return obj


def write_part(outdir, unit_id: str, frame: pd.DataFrame) -> Path:
    """Store one unit's rows as ``results/part-<unit_id>.parquet`` (atomically; :func:`part_table`)."""
    import pyarrow.parquet as pq

    table = part_table(frame)
    return _atomic(results_dir(outdir) / f"part-{unit_id}.parquet", lambda tmp: pq.write_table(table, tmp))


def read_part_metadata(path) -> dict:
    """The :data:`METADATA_KEY` object of a part file (``{}`` when it has none)."""
    import pyarrow.parquet as pq

    meta = pq.read_schema(path).metadata or {}
    raw = meta.get(METADATA_KEY.encode())
    return json.loads(raw) if raw else {}


def frame_to_csv(frame: pd.DataFrame, path) -> None:
    """A results table as CSV: Arrow's writer (10x pandas' on 10,000 rows x 100 columns;
    strings quoted, booleans ``true``/``false``, blanks for nulls), pandas' where a column
    does not convert to Arrow (mixed Python objects)."""
    import pyarrow as pa
    import pyarrow.csv as pcsv

    try:
        table = pa.Table.from_pandas(frame, preserve_index=False)
    except (pa.ArrowException, TypeError, ValueError):
        frame.to_csv(path, index=False)
        return
    pcsv.write_csv(table, path)


def write_output(path, write) -> Path:
    """Write a derived output file (CSV, PNG) atomically: ``write(tmp_path)``; InputError on OS errors."""
    return _atomic(Path(path), write)


def results_dataset(outdir):
    """The stored parts as one :mod:`pyarrow.dataset` (their schemas unified: a column
    missing from a part is null there; a part of an earlier version whose column is
    Arrow ``null`` is promoted to the others' type)."""
    import pyarrow as pa
    import pyarrow.dataset as ds
    import pyarrow.parquet as pq

    parts = [str(f) for f in _parts(outdir)]
    schemas = [pq.read_schema(f).remove_metadata() for f in parts]
    schema = pa.unify_schemas(schemas, promote_options="permissive") if schemas else pa.schema([])
    return ds.dataset(parts, schema=schema, format="parquet")


def read_results_table(outdir, case_ids=None):
    """The stored rows as one Arrow table (:func:`results_dataset`): one row per case id (the
    last stored), optionally only ``case_ids`` in that order."""
    import pyarrow as pa

    table = results_dataset(outdir).to_table()
    if not table.num_rows:
        return table
    ids = pd.Index(table.column("case_id").to_numpy(zero_copy_only=False))
    keep = np.flatnonzero(~ids.duplicated(keep="last"))
    if case_ids is not None:
        pos = pd.Index(ids[keep]).get_indexer(list(case_ids))
        keep = keep[pos[pos >= 0]]
    return table.take(pa.array(keep))


def results_frame(table) -> pd.DataFrame:
    """:func:`read_results_table`'s table as the results DataFrame (``error`` None where the case
    ran; ``nodes`` of versions before the nodes column read from their JSON)."""
    if not table.num_rows:
        return pd.DataFrame(columns=list(ID_COLUMNS))
    df = table.to_pandas()
    if "error" in df:
        df["error"] = df["error"].astype(object).where(df["error"].notna(), None)
    if "nodes_json" in df:                             # parts of versions before the nodes column
        legacy = df["nodes_json"].map(lambda t: json.loads(t) if isinstance(t, str) else None)
        df["nodes"] = df["nodes"].where(df["nodes"].notna(), legacy) if "nodes" in df else legacy
        df = df.drop(columns="nodes_json")
    return df


def read_results(outdir, case_ids=None) -> pd.DataFrame:
    """All stored rows (optionally only ``case_ids``, in that order), one per case id.

    The parts may have different columns (e.g. a part of failed cases only);
    they are read as one dataset (:func:`results_dataset`), columns by name.
    ``error`` is None where the case ran.
    """
    return results_frame(read_results_table(outdir, case_ids))


def table_to_csv(table, path) -> None:
    """A results table (Arrow) as CSV, as :func:`frame_to_csv` writes its DataFrame."""
    import pyarrow.csv as pcsv

    pcsv.write_csv(table, path)
