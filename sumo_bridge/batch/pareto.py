"""Pareto-optimal configurations of a batch's results (all objectives minimised)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from sumo_bridge.batch.spec import DEFAULT_OBJECTIVES, BatchSpec

__all__ = ["pareto_front", "pareto_columns", "non_dominated"]

#: rows compared with each other at once in :func:`non_dominated`
_BLOCK = 256


def pareto_front(frame: pd.DataFrame, objectives=DEFAULT_OBJECTIVES) -> pd.DataFrame:
    """Non-dominated feasible configurations per (source, truck, vehicle, traffic), all objectives minimised.

    A row is dominated when another row of its group is no worse in every
    objective and better in one. Failed and infeasible cases never enter.
    """
    if frame.empty or "feasible" not in frame:
        return frame.iloc[0:0]
    ok = frame[frame["error"].isna() & frame["feasible"].fillna(False).astype(bool)]
    keep = []
    for _, g in ok.groupby(["source", "truck", "vehicle", "traffic"], sort=False, dropna=False):
        x = g[list(objectives)].to_numpy(dtype=float)
        keep.extend(g.index[non_dominated(np.where(np.isnan(x), np.inf, x))])
    return frame.loc[keep]


def non_dominated(x: np.ndarray) -> np.ndarray:
    """Mask of the rows of ``x`` (n x k, all minimised, no NaN) that no other row dominates.

    Row ``b`` dominates ``a`` when ``b <= a`` in every column and ``b < a`` in
    one; equal rows do not dominate each other. A dominator comes before the
    row it dominates in lexicographic order, and by transitivity a dominated
    row is dominated by a non-dominated one, so the rows are taken in that
    order, a block of :data:`_BLOCK` at a time: a row stays when neither the
    front kept so far nor another row of its block dominates it. Cost
    O(n (m + block) k) for a front of m rows, instead of O(n^2 k).
    """
    n = len(x)
    keep = np.zeros(n, dtype=bool)
    if n == 0:
        return keep
    order = np.lexsort(x.T[::-1])
    front = np.empty((0, x.shape[1]))
    for lo in range(0, n, _BLOCK):
        idx = order[lo:lo + _BLOCK]
        c = x[idx]
        if len(front):          # front row f (axis 0) against block row c (axis 1)
            le, lt = front[:, None, :] <= c[None], front[:, None, :] < c[None]
            alive = ~np.any(le.all(axis=2) & lt.any(axis=2), axis=0)
            idx, c = idx[alive], c[alive]
        le, lt = c[:, None, :] <= c[None], c[:, None, :] < c[None]
        alive = ~np.any(le.all(axis=2) & lt.any(axis=2), axis=0)
        keep[idx[alive]] = True
        front = np.concatenate([front, c[alive]])
    return keep


def pareto_columns(results: pd.DataFrame, spec: BatchSpec) -> list:
    """Columns of ``pareto.csv``: labels, grid paths, objectives, key figures."""
    cols = ["source", "truck", "vehicle", "traffic"] + [a.path for a in spec.grid if a.path in results]
    cols += [o for o in spec.objectives if o in results]
    key = ("tco_eur_per_km", "energy_kwh_per_km", "fuel_l_per_100km", "electric_energy_kwh_per_km",
           "trip_time_s", "charging_time_s", "battery_kwh", "battery_mass_kg", "soh_loss", "case_id")
    cols += [c for c in key if c in results and c not in cols]
    return cols
