"""The result rows of a work unit, built column by column (:class:`UnitRows`, :func:`figure_columns`).

A unit's model results arrive as columns (one numpy array per summary key for a
group of configurations: :func:`vehicle_model.simulate.simulate_many_columns`,
:func:`vehicle_model.mission.simulate_mission_columns`); the figures and the TCO are
computed on those arrays, and :meth:`UnitRows.frame` makes the unit's DataFrame once.
No dict per configuration is built.

The frame is the one a list of row dicts would give (``pandas.DataFrame(rows)``):
the columns in the order of their first appearance row by row, a column missing
from a row null there (NaN, None), numbers and strings inferred as pandas infers
them; float columns stay float even when all null, so every part types them alike.
The ``nodes`` column is Arrow ``list<struct>`` (:data:`sumo_bridge.batch.storage.NODE_FIELDS`,
null where a case has no mission), built from the flat node arrays.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

__all__ = ["UnitRows", "figure_columns", "nodes_array", "BASE_COLUMNS"]

#: the columns every row starts with (after them: the configuration's paths)
BASE_COLUMNS = ("case_id", "unit_id", "source", "source_kind", "truck", "vehicle", "kind", "traffic", "error")


class UnitRows:
    """The rows of one unit: one per item, in the given order, filled column-wise.

    Parameters
    ----------
    unit : WorkUnit
    items : list of dict
        The unit's items in row order (``case_id``, ``truck``, ``vehicle``, ``config``).
    """

    def __init__(self, unit, items):
        from vehicle_model.params import kind_of

        self.n = n = len(items)
        self._cols: dict = {}
        self._kinds: dict = {}
        self._segments: list = []           # key tuples; a row's layout is a list of their indices
        self._layout = [[] for _ in range(n)]
        self._nodes: list = []              # (row indices, flat node columns)
        every = np.arange(n)
        names, kinds = [], []
        for it in items:
            veh = it["vehicle"]
            names.append(veh.name if veh is not None else None)
            kinds.append(kind_of(veh) if veh is not None else None)
        base = {"case_id": [it["case_id"] for it in items], "unit_id": [unit.unit_id] * n,
                "source": [unit.source] * n, "source_kind": [unit.source_kind] * n,
                "truck": [it["truck"] for it in items], "vehicle": names, "kind": kinds,
                "traffic": [unit.traffic] * n, "error": [None] * n}
        self.put(every, {k: np.array(v, dtype=object) for k, v in base.items()})
        by_keys: dict = {}
        for i, it in enumerate(items):
            by_keys.setdefault(tuple(it["config"]), []).append(i)
        for keys, rows in by_keys.items():
            if keys:
                self.put(np.array(rows), {k: np.array([items[i]["config"][k] for i in rows], dtype=object)
                                          for k in keys})

    def put(self, idx, columns: dict) -> None:
        """Set ``columns`` (name -> values, one per row of ``idx``) for the rows ``idx``; the
        names join those rows' columns in this order."""
        idx = np.asarray(idx, dtype=np.intp)
        if not idx.size:
            return
        seg = len(self._segments)
        self._segments.append(tuple(columns))
        for i in idx.tolist():
            self._layout[i].append(seg)
        for name, values in columns.items():
            values = np.asarray(values)
            kind = "f" if values.dtype.kind == "f" else ("b" if values.dtype.kind == "b" else
                                                         ("i" if values.dtype.kind in "iu" else "O"))
            col = self._cols.get(name)
            if col is None:
                col = np.full(self.n, np.nan) if kind == "f" else np.full(self.n, None, dtype=object)
                self._cols[name], self._kinds[name] = col, kind
            elif self._kinds[name] != kind and self._kinds[name] != "O":
                col = self._cols[name] = col.astype(object)
                self._kinds[name] = "O"
            col[idx] = values

    def fail(self, idx, message: str) -> None:
        """Rows ``idx`` failed with ``message`` (their figures stay null)."""
        idx = np.asarray(idx, dtype=np.intp)
        self._cols["error"][idx] = message

    def put_nodes(self, idx, nodes: dict) -> None:
        """The mission's flat node columns (``offsets`` and one array per field) of rows ``idx``."""
        self._nodes.append((np.asarray(idx, dtype=np.intp), nodes))

    def column(self, name: str) -> np.ndarray:
        """The values of one column so far (None / NaN where not set)."""
        return self._cols[name]

    def columns(self) -> list:
        """The column names, in the order of their first appearance row by row."""
        order: dict = {}
        for layout in dict.fromkeys(tuple(x) for x in self._layout):
            for seg in layout:
                order.update(dict.fromkeys(self._segments[seg]))
        return list(order)

    def frame(self) -> pd.DataFrame:
        """The unit's DataFrame (see module docstring)."""
        data = {}
        for name in self.columns():
            col, kind = self._cols[name], self._kinds[name]
            if kind == "f":
                data[name] = col
                continue
            missing = np.equal(col, None)
            if kind == "b" and not missing.any():
                data[name] = col.astype(bool)
            elif kind == "i":
                data[name] = np.where(missing, np.nan, col).astype(np.float64) if missing.any() \
                    else col.astype(np.int64)
            else:
                data[name] = col.tolist()            # strings, mixed objects: as pandas infers them
            if name == "nodes" and self._nodes:
                data[name] = pd.arrays.ArrowExtensionArray(nodes_array(self.n, self._nodes))
        return pd.DataFrame(data)


def nodes_array(n: int, parts: list):
    """The ``nodes`` column as an Arrow ``list<struct>`` array of ``n`` rows from ``(rows, nodes)``
    parts (flat node columns of those rows); rows in no part are null."""
    import pyarrow as pa

    from sumo_bridge.batch.storage import NODE_FIELDS

    counts = np.zeros(n, dtype=np.int64)
    valid = np.zeros(n, dtype=bool)
    starts = np.zeros(n, dtype=np.int64)
    flat: dict = {name: [] for name, _ in NODE_FIELDS}
    base = 0
    for idx, nodes in parts:
        off = np.asarray(nodes["offsets"], dtype=np.int64)
        counts[idx] = np.diff(off)
        starts[idx] = base + off[:-1]
        valid[idx] = True
        base += int(off[-1])
        for name, _ in NODE_FIELDS:
            flat[name].append(np.asarray(nodes[name]))
    # the parts' nodes in row order
    take = np.repeat(starts - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts) + np.arange(counts.sum())
    children = []
    for name, typ in NODE_FIELDS:
        values = np.concatenate(flat[name])[take] if base else np.zeros(0, dtype=object if typ == "string"
                                                                        else np.float64)
        if typ == "string":
            children.append(pa.array(values.tolist(), type=pa.string()))
        else:
            children.append(pa.array(values.astype(np.float64), type=pa.float64(), from_pandas=True))
    struct = pa.StructArray.from_arrays(children, names=[name for name, _ in NODE_FIELDS])
    offsets = pa.array(np.concatenate([[0], np.cumsum(counts)]).astype(np.int32))
    return pa.ListArray.from_arrays(offsets, struct, mask=pa.array(~valid))


def figure_columns(columns: dict, vehicles, mission: bool) -> dict:
    """The figures of a group of results (model columns of one kind) as the batch stores them.

    The model's flat summary columns (without ``vehicle``, ``kind`` and the nodes), the
    energy terms after them, and the derived trade-off columns: ``energy_kwh`` (fuel's
    chemical energy + electricity from the packs), ``energy_kwh_per_km``, ``battery_kwh``
    (``n_pack C_pack``), ``battery_mass_kg``; a plain cycle (no mission) also gets the
    mission's columns (``trip_time_s = time_on_road_s``, no dwell, no nodes, feasible when
    the truck neither stalled nor emptied a battery it depends on).
    """
    from vehicle_model.simulate import ENERGY_COLUMNS

    energy = [k for k in columns if k in ENERGY_COLUMNS]
    flat = {k: v for k, v in columns.items() if k not in ("vehicle", "kind", "nodes") and k not in energy}
    flat.update((k, columns[k]) for k in energy)
    n = len(vehicles)
    if not mission:
        flat["trip_time_s"] = flat["time_on_road_s"]
        flat["dwell_time_s"] = np.zeros(n)
        flat["charging_time_s"] = np.zeros(n)
        empty = flat.get("battery_empty_distance_m")
        engine = np.array([getattr(v, "engine", None) is not None for v in vehicles], dtype=bool)
        flat["feasible"] = ~flat["stalled"] & (np.isnan(empty) | engine if empty is not None else True)
        flat["n_nodes"] = np.zeros(n, dtype=np.int64)
    km = flat["distance_m"] / 1000.0
    fuel_kwh = flat["energy_fuel_j"] / 3.6e6 if "energy_fuel_j" in flat else np.zeros(n)
    elec_kwh = flat["electric_energy_kwh"] if "electric_energy_kwh" in flat else np.zeros(n)
    flat["energy_kwh"] = fuel_kwh + elec_kwh
    with np.errstate(divide="ignore", invalid="ignore"):
        flat["energy_kwh_per_km"] = np.where(km > 0, flat["energy_kwh"] / km, math.nan)
    drives = [getattr(v, "drive", None) for v in vehicles]
    flat["battery_kwh"] = np.array([d.energy_capacity_j if d is not None else 0.0 for d in drives],
                                   dtype=np.float64) / 3.6e6
    flat["battery_mass_kg"] = np.array([d.pack_count * d.pack.mass_kg if d is not None else 0.0
                                        for d in drives], dtype=np.float64)
    flat["nodes"] = np.full(n, None, dtype=object)        # filled by UnitRows.put_nodes (mission)
    flat["feasible"] = np.asarray(flat["feasible"], dtype=bool)
    return flat
