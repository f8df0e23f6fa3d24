"""What a worker runs: evaluate one work unit into result rows (:func:`run_unit`).

The rows are built column-wise (:class:`sumo_bridge.batch.rows.UnitRows`): each group of
configurations is one compiled call that returns its summaries as columns, and the
figures and the TCO are computed on those arrays; no dict per configuration.

A case's own model error (an invalid configuration, an infeasible or
invalid input: :class:`~vehicle_model.errors.InputError`) is a row with its
``error``. Anything else that goes wrong (an environment error, a bug)
raises out of :func:`run_unit`: the executor runs the unit again and never
stores it as a result (:mod:`sumo_bridge.batch.executors`).

Process-pool workers are started with :func:`init_worker`: SIGINT is left to
the batch process (it stops the pool), a watchdog thread ends the worker when
its parent dies (even by SIGKILL), and numba's thread count is limited with
:func:`numba.set_num_threads` only (``NUMBA_NUM_THREADS`` is never set: numba
may already be imported, and changing it then fails).

Test-only fault injection, for the tests of the fault handling (never set it
otherwise): the environment variable ``TRUCK_ENERGY_TEST_FAULT`` holds
comma-separated ``KIND:ARG``. ``sleep:SECONDS``: every unit first sleeps (so a
test can signal a batch mid-run). ``sigkill:FOLDER`` / ``oserror:FOLDER``: once
the file ``FOLDER/arm`` exists (its content: how many faults, default 1), a
unit about to run claims a fault (creates ``FOLDER/fired-<k>``) and then its
worker process SIGKILLs itself (``sigkill``; only in a child process) or the
unit raises an OSError (``oserror``).
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time

import numpy as np
import pandas as pd

from sumo_bridge.batch.configs import apply_config
from sumo_bridge.batch.plan import WorkUnit
from sumo_bridge.batch.rows import UnitRows, figure_columns

__all__ = ["run_unit", "run_unit_on", "tco_columns", "init_worker", "limit_threads", "unit_metadata",
           "FAULT_ENV"]

#: test-only fault injection (module docstring)
FAULT_ENV = "TRUCK_ENERGY_TEST_FAULT"
#: seconds between two checks of the worker's parent
_WATCH_S = 0.5


# --------------------------------------------------------------------------- worker process
def init_worker(parent_pid: int, numba_threads: int | None) -> None:
    """Process-pool initializer (see module docstring)."""
    from sumo_bridge.cli_common import one_line_warnings

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    one_line_warnings()                       # a worker's warnings: one truck-energy line each
    threading.Thread(target=_watch_parent, args=(parent_pid,), name="batch-parent-watchdog",
                     daemon=True).start()
    limit_threads(numba_threads)


def dask_setup(worker=None) -> None:
    """dask.distributed preload hook (``LocalCluster(preload=["sumo_bridge.batch.worker"])``): like
    :func:`init_worker`, SIGINT is left to the batch process (no KeyboardInterrupt noise on Ctrl-C)."""
    import threading as _threading

    from sumo_bridge.cli_common import one_line_warnings

    one_line_warnings()
    if _threading.current_thread() is _threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _watch_parent(parent_pid: int) -> None:
    while True:
        time.sleep(_WATCH_S)
        if os.getppid() != parent_pid:      # the batch process died: reparented
            os._exit(1)


def limit_threads(numba_threads: int | None) -> None:
    """Limit numba's parallel threads of the calling thread (``numba.set_num_threads``)."""
    if not numba_threads:
        return
    import numba

    numba.set_num_threads(max(1, min(int(numba_threads), numba.config.NUMBA_NUM_THREADS)))


def _test_fault() -> None:
    for spec in filter(None, os.environ.get(FAULT_ENV, "").split(",")):
        kind, _, arg = spec.partition(":")
        if kind == "sleep":
            time.sleep(float(arg))
        elif kind in ("sigkill", "oserror"):
            _fire(kind, arg)


def _fire(kind: str, folder: str) -> None:
    import errno
    import multiprocessing
    from pathlib import Path

    try:
        n = int((Path(folder) / "arm").read_text().strip() or 1)
    except (OSError, ValueError):
        return
    for k in range(n):
        try:
            os.close(os.open(Path(folder) / f"fired-{k}", os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            break
        except FileExistsError:
            continue
    else:
        return
    if kind == "sigkill" and multiprocessing.parent_process() is not None:
        os.kill(os.getpid(), signal.SIGKILL)
    raise OSError(errno.EIO, f"test fault ({FAULT_ENV})")


# --------------------------------------------------------------------------- rows
def _evaluate_many(vehicles, cycle, socs, mission: bool) -> list:
    """Summaries of vehicles of one kind as columns; on an InputError of the batch, its halves
    (recursively), so that only the offending vehicles fail and the others keep one call per half.

    Returns a list of (count, columns or None, error or None) for consecutive runs of the vehicles.
    """
    from vehicle_model.errors import InputError
    from vehicle_model.mission import simulate_mission_columns
    from vehicle_model.simulate import simulate_many_columns

    fn = simulate_mission_columns if mission else simulate_many_columns
    try:
        return [(len(vehicles), fn(vehicles, cycle, soc_initial=list(socs)), None)]
    except InputError as exc:
        if len(vehicles) == 1:
            return [(1, None, str(exc))]
    mid = len(vehicles) // 2
    return (_evaluate_many(vehicles[:mid], cycle, socs[:mid], mission)
            + _evaluate_many(vehicles[mid:], cycle, socs[mid:], mission))


def _evaluate_items(rows, idx, unit: WorkUnit, items: list, cycle, mission: bool) -> None:
    """Fill the rows ``idx`` (:class:`~sumo_bridge.batch.rows.UnitRows`) of ``items`` (configs of one
    or more base vehicles) on one cycle: the figures and the TCO, column-wise."""
    from vehicle_model.errors import InputError

    ok = []
    for i, it in zip(idx, items, strict=True):
        try:
            veh = apply_config(it["vehicle"], it["config"])
        except (InputError, TypeError, ValueError) as exc:
            rows.fail([i], f"invalid configuration: {exc}")
            continue
        ok.append((i, veh, it["soc_initial"]))
    # one compiled call per powertrain type (all items of a static unit share one base vehicle)
    by_type: dict = {}
    for entry in ok:
        by_type.setdefault(type(entry[1]), []).append(entry)
    for entries in by_type.values():
        where = np.array([e[0] for e in entries], dtype=np.intp)
        vehicles = [e[1] for e in entries]
        try:
            parts = _evaluate_many(vehicles, cycle, [e[2] for e in entries], mission)
        except InputError as exc:            # an input of the whole group (e.g. a charger database)
            parts = [(len(entries), None, str(exc))]
        lo = 0
        for count, columns, err in parts:
            sel, lo = slice(lo, lo + count), lo + count
            if err is not None:
                rows.fail(where[sel], err)
                continue
            rows.put(where[sel], figure_columns(columns, vehicles[sel], mission))
            if "nodes" in columns:
                rows.put_nodes(where[sel], columns["nodes"])
            rows.put(where[sel], tco_columns(columns, vehicles[sel], unit.costs))


def tco_columns(columns: dict, vehicles, costs) -> dict:
    """The TCO columns (:data:`vehicle_model.cost.OUTPUT_COLUMNS`) of evaluated configurations, in one
    vectorised :func:`vehicle_model.cost.tco_many` call on their summary columns (the model's, with
    its flat nodes for the depot chargers)."""
    from vehicle_model.cost import cost_input_columns, load_costs, tco_many

    costs = load_costs() if costs is None else costs
    return tco_many(cost_input_columns(columns, vehicles, costs), costs)


def _null_tco(rows) -> None:
    """Failed rows: every TCO column null (NaN), so that every part has the columns."""
    from vehicle_model.cost import OUTPUT_COLUMNS

    failed = np.flatnonzero(np.not_equal(rows.column("error"), None))
    rows.put(failed, {k: np.full(failed.size, math.nan) for k in OUTPUT_COLUMNS})


#: one libsumo simulation per process: serialises the traffic units of one process (dask threads)
_SUMO_LOCK = threading.Lock()


def _run_traffic_unit(unit: WorkUnit):
    from sumo_bridge.traffic import run_traffic
    from vehicle_model.errors import InputError

    trucks: dict = {}
    for it in unit.items:
        trucks.setdefault(it["truck"], []).append(it)
    rows = UnitRows(unit, [it for its in trucks.values() for it in its])   # the rows truck by truck
    vehicles, socs, ids = {}, {}, []
    bad = {}
    for tid, its in trucks.items():
        socs[tid] = its[0]["soc_initial"]
        if unit.kind == "coupled":
            try:
                vehicles[tid] = apply_config(its[0]["vehicle"], its[0]["config"])
            except (InputError, TypeError, ValueError) as exc:
                bad[tid] = f"invalid configuration: {exc}"
                continue
        else:
            vehicles[tid] = its[0]["vehicle"]
        ids.append(tid)
    runs, run_err = {}, None
    if ids:
        try:
            with _SUMO_LOCK:
                runs = run_traffic(unit.scenario, ids, mode=unit.kind, seed=unit.seed, vehicles=vehicles,
                                   soc_initial=socs, step_m=unit.step_m, exclude=unit.exclude)
        except InputError as exc:
            run_err = str(exc)
    lo = 0
    for tid, its in trucks.items():
        idx, lo = np.arange(lo, lo + len(its)), lo + len(its)
        if tid in bad or run_err is not None:
            rows.fail(idx, bad.get(tid) or run_err)
            continue
        run = runs.get(tid)
        if run is None or not run.ok or run.cycle is None:
            msg = (run.error if run is not None else None) or f"{tid}: no traffic result"
            rows.fail(idx, f"traffic {unit.kind}: {run.status if run else 'missing'}: {msg}")
            continue
        _evaluate_items(rows, idx, unit, its, run.cycle, mission=True)
        k = len(its)
        rows.put(idx, {"sumo_trip_time_s": np.full(k, float(run.arrival_s - run.depart_s)),
                       "traffic_wait_time_s": np.full(k, run.wait_time_s),
                       "traffic_waits": np.full(k, len(run.waits))})
    return rows


def run_unit(unit: WorkUnit, numba_threads: int | None = None) -> pd.DataFrame:
    """Evaluate one work unit (the function workers run); never raises for a case's error.

    Parameters
    ----------
    unit : WorkUnit
    numba_threads : int, optional
        Limit numba's parallel threads in this process (several workers).

    Returns
    -------
    pandas.DataFrame
        One row per case of the unit (``error`` set for failed cases).

    Raises
    ------
    Exception
        Anything that is not a case's own model error (an OSError, a
        MemoryError, a bug): never a result, the executor runs the unit again.
    """
    _test_fault()
    limit_threads(numba_threads)
    if unit.kind in ("error", "static"):
        rows = UnitRows(unit, unit.items)
        every = np.arange(len(unit.items))
        if unit.kind == "error":
            rows.fail(every, unit.error)
        else:
            _evaluate_items(rows, every, unit, unit.items, unit.cycle, unit.mission)
    else:
        rows = _run_traffic_unit(unit)
    _null_tco(rows)
    frame = rows.frame()
    frame.attrs = unit_metadata(unit)         # the part's Parquet metadata (sumo_bridge.batch.storage)
    return frame


def run_unit_on(unit: WorkUnit, cycle, numba_threads: int | None = None) -> pd.DataFrame:
    """:func:`run_unit` of a unit sent without its cycle (dask scatters each cycle once to every
    worker; the task carries only its cases)."""
    from dataclasses import replace

    return run_unit(replace(unit, cycle=cycle), numba_threads)


def unit_metadata(unit: WorkUnit) -> dict:
    """What a part says about its unit: source, kind, traffic mode and seed, grid step, mission,
    and the parameters of its base vehicles (name -> the vehicle TOML structure)."""
    from vehicle_model.vehicle_io import vehicle_to_dict

    vehicles = {}
    for it in unit.items:
        v = it.get("vehicle")
        if v is not None and v.name not in vehicles:
            vehicles[v.name] = vehicle_to_dict(v)
    return {"unit_id": unit.unit_id, "source": unit.source, "source_kind": unit.source_kind,
            "kind": unit.kind, "traffic": unit.traffic, "seed": unit.seed if unit.traffic != "none" else None,
            "step_m": unit.step_m, "mission": unit.mission, "vehicles": vehicles}
