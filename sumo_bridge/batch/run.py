"""Run (or resume) a batch: plan, skip what is stored, compute the rest, write the outputs.

Order of work in :func:`run_batch`: check the options and reach a dask
scheduler; create and lock the output folder; plan; read what is stored
(unreadable parts are moved aside, and with ``retry_failed`` the stored
failed cases are forgotten); compile the kernels in this process; start the
executor; write one part per completed unit; then ``results.csv``,
``pareto.csv`` and ``tradeoff.png``.

SIGTERM raises :class:`BatchTerminated` (like SIGINT's KeyboardInterrupt):
the workers are stopped, the parts written so far stay, a re-run resumes.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from sumo_bridge.batch import storage
from sumo_bridge.batch.executors import DaskExecutor, InlineExecutor, PoolExecutor, UnitFailed
from sumo_bridge.batch.keys import digest
from sumo_bridge.batch.pareto import pareto_columns, pareto_front
from sumo_bridge.batch.plan import plan_batch
from sumo_bridge.batch.spec import BatchSpec
from sumo_bridge.batch.warmup import warm_up
from vehicle_model.errors import InputError

__all__ = ["BatchReport", "run_batch", "BatchTerminated", "BatchAborted"]


class BatchTerminated(BaseException):  # noqa: N818 - named like KeyboardInterrupt, its SIGTERM twin
    """The batch process got SIGTERM; the finished parts are stored (exit status 143 in the CLI)."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(f"terminated by signal {signum}")
        self.signum = signum


class BatchAborted(InputError):
    """A work unit could not be run (infrastructure failure, retries exhausted); one line, exit 2."""


@dataclass
class BatchReport:
    """What :func:`run_batch` did.

    Attributes
    ----------
    outdir : pathlib.Path
    n_cases : int
        Cases of the spec.
    n_skipped : int
        Cases already stored (not recomputed).
    n_computed : int
        Cases computed in this run.
    units_computed : int
        Work units (chunks) computed and written in this run.
    n_failed : int
        Cases of the spec with an error (stored ones included).
    results, pareto : pandas.DataFrame
        The results of the spec's cases, and the Pareto-optimal ones.
    wall_s : float
        Wall time of the computation (planning excluded) [s].
    files : dict
        Output files (``results_csv``, ``pareto_csv``, ``plot``).
    n_retried : int
        Stored failed cases forgotten for ``retry_failed`` (recomputed).
    compile_s : float or None
        Time spent compiling the kernels in this process [s] (None: cached).
    """

    outdir: Path
    n_cases: int
    n_skipped: int
    n_computed: int
    units_computed: int
    n_failed: int
    results: pd.DataFrame
    pareto: pd.DataFrame
    wall_s: float
    files: dict = field(default_factory=dict)
    n_retried: int = 0
    compile_s: float | None = None

    @property
    def ok(self) -> bool:
        return self.n_failed == 0


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def _sigterm_raises():
    """In the main thread: SIGTERM raises BatchTerminated (a second one is ignored while stopping)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise BatchTerminated(signum)

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@contextlib.contextmanager
def _signals_held():
    """In the main thread: SIGINT and SIGTERM ignored (stopping the workers is not interrupted)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _todo(plan, done: set) -> list:
    """The units with the cases not stored yet (a partly stored unit keeps its missing cases)."""
    todo = []
    for u in plan.units:
        missing = [it for it in u.items if it["case_id"] not in done]
        if len(missing) == len(u.items):
            todo.append(u)
        elif missing:
            todo.append(dataclasses.replace(u, unit_id=digest([it["case_id"] for it in missing])[:16],
                                            items=missing))
    return todo


def run_batch(spec: BatchSpec, outdir, *, workers: int | None = None, scheduler: str | None = None,
              dask_local: bool = False, progress: bool = True, on_unit=None, plot: bool = True,
              scheduler_timeout_s: float = 10.0, retry_failed: bool = False) -> BatchReport:
    """Run (or resume) a batch: compute the missing cases, write the outputs.

    Parameters
    ----------
    spec : BatchSpec
    outdir : path
        Output folder (:mod:`sumo_bridge.batch.storage`): ``results/part-*.parquet``,
        ``results.csv``, ``pareto.csv``, ``tradeoff.png``. Locked while the batch runs.
    workers : int, optional
        Worker processes (default: the cores). 1 without dask: in this process.
    scheduler : str, optional
        dask.distributed scheduler address (``tcp://host:8786``).
    dask_local : bool
        Run on a :class:`distributed.LocalCluster` of ``workers`` processes.
    progress : bool
        Show a tqdm progress bar (cases, rate, ETA) on stderr, the kernel
        compile notice and the resume line.
    on_unit : callable, optional
        ``on_unit(unit_id, n_cases)`` after each unit is written (tests use it
        to interrupt a batch).
    plot : bool
        Write ``tradeoff.png``.
    scheduler_timeout_s : float
        Connection timeout for ``scheduler`` [s].
    retry_failed : bool
        Compute the stored failed cases of the spec again (after the input was fixed).

    Returns
    -------
    BatchReport

    Raises
    ------
    InputError
        Bad options, unreachable scheduler, dask not installed (before any
        work); an output folder that cannot be written, or is locked by another
        batch; :class:`BatchAborted` when a unit keeps failing for a reason
        that is not its own (the parts written stay).
    KeyboardInterrupt, BatchTerminated
        SIGINT / SIGTERM: the workers are stopped first; the parts written stay.
    """
    if scheduler and dask_local:
        raise InputError("give --scheduler ADDRESS or --dask-local, not both")
    cores = _cores()
    workers = cores if workers is None else int(workers)
    if workers < 1:
        raise InputError(f"workers must be >= 1, got {workers}")

    def say(msg):
        if progress:
            print(msg, file=sys.stderr, flush=True)

    held = {"executor": None}               # whatever executor runs, it is closed on the way out
    aborted = True
    with _sigterm_raises():
        try:
            if scheduler:         # an unreachable scheduler fails before anything is written
                held["executor"] = DaskExecutor(scheduler, workers, max(1, cores // workers),
                                                scheduler_timeout_s)
            outdir = storage.prepare_outdir(outdir)
            with storage.OutputLock(outdir):
                plan = plan_batch(spec)
                report = _compute(spec, plan, outdir, held, workers, cores, dask_local, progress, on_unit,
                                  retry_failed, say)
                aborted = False
                if held["executor"] is not None:
                    with _signals_held():
                        held.pop("executor").close()
                return _finish(spec, plan, outdir, report, plot)
        finally:
            if held.get("executor") is not None:
                with _signals_held():
                    held["executor"].close(abort=aborted)


def _compute(spec, plan, outdir, held, workers, cores, dask_local, progress, on_unit, retry_failed,
             say) -> dict:
    from tqdm import tqdm

    plan_ids = set(plan.case_ids)
    stored = storage.stored_cases(outdir)
    # infrastructure failures stored by earlier versions are not results; --retry-failed: nor failed cases
    forget = {c for c, e in stored.items() if e is not None and (
        e.startswith(storage.LEGACY_WORKER_FAILED) or (retry_failed and c in plan_ids))}
    n_retried = len(forget & plan_ids) if retry_failed else 0
    if forget:
        storage.forget_cases(outdir, lambda c, e: c in forget)
    done = set(stored) - forget
    todo = _todo(plan, done)
    n_todo = sum(len(u.items) for u in todo)
    n_skipped = len(plan_ids & done)
    if n_skipped:
        say(f"batch {spec.name}: {n_skipped} of {len(plan_ids)} cases already stored in {outdir}; "
            f"{n_todo} to compute" + (f" ({n_retried} failed cases again)" if n_retried else ""))
    units_done = n_done = 0
    compile_s = None
    t0 = time.perf_counter()
    if todo:
        n_workers = min(workers, len(todo))
        if held["executor"] is None:
            compile_s = warm_up(plan, say)       # compile once here: the workers load the cache
            threads = max(1, cores // n_workers)
            if dask_local:
                held["executor"] = DaskExecutor(None, n_workers, threads, 0)
            elif n_workers == 1:
                held["executor"] = InlineExecutor()
            else:
                held["executor"] = PoolExecutor(n_workers, threads)
        executor = held["executor"]
        bar = tqdm(total=n_todo, unit="case", desc=f"batch {spec.name}", disable=not progress,
                   dynamic_ncols=True)
        try:
            for unit, frame in executor.run(todo):
                storage.write_part(outdir, unit.unit_id, frame)
                units_done += 1
                n_done += len(unit.items)
                bar.update(len(unit.items))
                if on_unit is not None:
                    on_unit(unit.unit_id, len(unit.items))
        except UnitFailed as exc:
            raise BatchAborted(f"{exc}; the finished parts are stored in {outdir}: re-run to resume") \
                from None
        finally:
            bar.close()
    return {"n_skipped": n_skipped, "n_done": n_done, "units_done": units_done,
            "wall": time.perf_counter() - t0, "n_retried": n_retried, "compile_s": compile_s}


def _finish(spec, plan, outdir: Path, r: dict, plot: bool) -> BatchReport:
    """Read the spec's results back and write results.csv, pareto.csv, tradeoff.png."""
    stored = storage.read_results_table(outdir, plan.case_ids)
    results = storage.results_frame(stored)
    pareto = pareto_front(results, spec.objectives)
    files = {}
    if stored.num_rows and "nodes_json" not in stored.column_names:      # CSV straight from Arrow
        table = stored.drop_columns([c for c in ("nodes",) if c in stored.column_names])
        files["results_csv"] = storage.write_output(outdir / "results.csv",
                                                    lambda tmp: storage.table_to_csv(table, tmp))
    else:
        frame = results.drop(columns=["nodes", "nodes_json"], errors="ignore")
        files["results_csv"] = storage.write_output(outdir / "results.csv",
                                                    lambda tmp: storage.frame_to_csv(frame, tmp))
    cols = pareto_columns(results, spec)
    files["pareto_csv"] = storage.write_output(outdir / "pareto.csv",
                                               lambda tmp: storage.frame_to_csv(pareto[cols], tmp))
    if plot and len(results) and "energy_kwh_per_km" in results:
        from sumo_bridge.batch.plot import plot_tradeoff

        files["plot"] = storage.write_output(
            outdir / "tradeoff.png", lambda tmp: plot_tradeoff(results, pareto, tmp, f"batch {spec.name}"))
    n_failed = int(results["error"].notna().sum()) if len(results) else 0
    return BatchReport(outdir, len(plan.case_ids), r["n_skipped"], r["n_done"], r["units_done"], n_failed,
                       results, pareto, r["wall"], files, r["n_retried"], r["compile_s"])
