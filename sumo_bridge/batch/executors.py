"""Where work units run: this process, a local process pool, or dask.distributed.

Every executor yields ``(unit, frame)`` for each completed unit, in
completion order. A unit whose run raised (the worker process died, a dask
worker was lost, an environment error such as an OSError, MemoryError or
ImportError in the worker) is never a result: it is run again, on a fresh
worker where there is one (a broken process pool is replaced), at most
:data:`MAX_ATTEMPTS` times in all; then :class:`UnitFailed` stops the batch
(the parts already written stay stored).

* :class:`InlineExecutor`: one worker, no dask: the units run in this
  process, in order (numba uses every core).
* :class:`PoolExecutor`: :class:`concurrent.futures.ProcessPoolExecutor`,
  ``spawn`` context (libsumo allows one simulation per process and a worker
  runs one unit at a time); the workers are set up by
  :func:`sumo_bridge.batch.worker.init_worker` (parent watchdog, numba
  threads), and :meth:`close` with ``abort=True`` terminates them.
* :class:`DaskExecutor`: a :class:`distributed.LocalCluster` of processes or
  a scheduler address.
"""

from __future__ import annotations

import os
import warnings
from collections import deque

from sumo_bridge.batch.plan import WorkUnit, one_line
from sumo_bridge.batch.worker import init_worker, run_unit, run_unit_on
from vehicle_model.errors import InputError

__all__ = ["InlineExecutor", "PoolExecutor", "DaskExecutor", "UnitFailed", "MAX_ATTEMPTS"]

#: runs of one unit before the batch gives up on it
MAX_ATTEMPTS = 3
#: pool replacements in a row without a completed unit before the batch gives up
_MAX_BARREN_RESTARTS = 5


class UnitFailed(Exception):
    """A work unit could not be run (``attempts`` times); ``reason`` is the last error."""

    def __init__(self, unit: WorkUnit, reason: str, attempts: int):
        super().__init__(f"{unit.source}: work unit {unit.unit_id} ({len(unit.items)} cases) failed "
                         f"{attempts} times ({reason})")
        self.unit, self.reason, self.attempts = unit, reason, attempts


def _reason(exc: BaseException) -> str:
    return one_line(f"{type(exc).__name__}: {exc}", 300)


class _Attempts:
    """Counts the runs of each unit; warns on a re-run, raises UnitFailed past MAX_ATTEMPTS."""

    def __init__(self):
        self.n: dict = {}

    def failed(self, unit: WorkUnit, exc: BaseException) -> None:
        k = self.n.get(unit.unit_id, 0) + 1
        self.n[unit.unit_id] = k
        if k >= MAX_ATTEMPTS:
            raise UnitFailed(unit, _reason(exc), k)
        warnings.warn(f"{unit.source}: work unit {unit.unit_id} was lost ({_reason(exc)}); running it "
                      f"again (attempt {k + 1} of {MAX_ATTEMPTS})", stacklevel=3)


class InlineExecutor:
    """Runs units in this process, in order (one worker, no dask)."""

    def run(self, units):
        attempts = _Attempts()
        for u in units:
            while True:
                try:
                    frame = run_unit(u, None)
                except Exception as exc:  # noqa: BLE001 - never a result: run it again
                    attempts.failed(u, exc)
                    continue
                yield u, frame
                break

    def close(self, abort: bool = False):
        pass


class PoolExecutor:
    """A ``spawn`` process pool of ``workers`` processes, replaced when a worker dies."""

    def __init__(self, workers: int, numba_threads: int | None):
        self.workers, self.numba_threads = workers, numba_threads
        self.pool = None
        self._start()

    def _start(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.pool = ProcessPoolExecutor(max_workers=self.workers,
                                        mp_context=multiprocessing.get_context("spawn"),
                                        initializer=init_worker, initargs=(os.getpid(), self.numba_threads))

    def run(self, units):
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        queue = deque(units)
        inflight: dict = {}
        attempts = _Attempts()
        depth = 2 * self.workers            # keeps every worker busy; the in-flight units share a break
        barren = 0
        while queue or inflight:
            broken = False
            while queue and len(inflight) < depth:
                u = queue.popleft()
                try:
                    inflight[self.pool.submit(run_unit, u, self.numba_threads)] = u
                except BrokenProcessPool:
                    queue.appendleft(u)
                    broken = True
                    break
            done = wait(list(inflight), return_when=FIRST_COMPLETED)[0] if inflight and not broken else set()
            for f in done:
                u = inflight.pop(f)
                exc = f.exception()
                if exc is None:
                    barren = 0
                    yield u, f.result()
                    continue
                broken = broken or isinstance(exc, BrokenProcessPool)
                attempts.failed(u, exc)
                queue.appendleft(u)
            if not broken:
                continue
            # a worker died: every unit still in flight is lost with the pool; finish what finished
            self.pool.shutdown(wait=True, cancel_futures=True)
            for f, u in list(inflight.items()):
                exc = f.exception() if f.done() and not f.cancelled() else None
                if f.done() and not f.cancelled() and exc is None:
                    barren = 0
                    yield u, f.result()
                    continue
                attempts.failed(u, exc or BrokenProcessPool("a worker process died"))
                queue.appendleft(u)
            inflight.clear()
            barren += 1
            if barren > _MAX_BARREN_RESTARTS:
                raise UnitFailed(queue[0], "the worker processes keep dying", barren)
            self._start()

    def close(self, abort: bool = False):
        if self.pool is None:
            return
        if abort:
            procs = list((getattr(self.pool, "_processes", None) or {}).values())
            for p in procs:
                p.terminate()
            for p in procs:
                p.join(5)
                if p.exitcode is None:
                    p.kill()
        self.pool.shutdown(wait=True, cancel_futures=True)
        self.pool = None


class DaskExecutor:
    """dask.distributed: a LocalCluster of ``workers`` processes, or a scheduler address."""

    def __init__(self, address: str | None, workers: int, numba_threads: int | None, timeout_s: float):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise InputError("dask.distributed is not installed (pip install 'dask[distributed]')") from None
        import logging

        self.numba_threads = numba_threads
        self.cluster = None
        self.client = None
        self._cycles: dict = {}          # id(cycle) -> (cycle, its scattered future)
        self._quiet = _QuietDask()
        if address is None:
            # numba's threads are limited in each task (numba.set_num_threads); never NUMBA_NUM_THREADS
            # (the worker processes' own logs: CRITICAL only. At shutdown a worker may still
            # heartbeat to the closing scheduler and log that as an ERROR with a traceback;
            # a lost task is the executor's to re-run and report, never dask's log line)
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.CRITICAL,
                                        preload=["sumo_bridge.batch.worker"])
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(address, timeout=timeout_s)
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError(f"cannot reach the dask scheduler at {address} ({one_line(exc)})") from None

    def _submit(self, u: WorkUnit, attempt: int):
        key = f"unit-{u.unit_id}-{attempt}"
        if u.cycle is None:
            return self.client.submit(run_unit, u, self.numba_threads, pure=False, key=key)
        # the cycle (most of a static unit's bytes) goes to every worker once, not with every task
        hit = self._cycles.get(id(u.cycle))
        if hit is None or hit[0] is not u.cycle or attempt > 0:
            hit = self._cycles[id(u.cycle)] = (u.cycle, self.client.scatter(u.cycle, broadcast=True,
                                                                             hash=False))
        from dataclasses import replace

        return self.client.submit(run_unit_on, replace(u, cycle=None), hit[1], self.numba_threads,
                                  pure=False, key=key)

    def run(self, units):
        from distributed import as_completed

        attempts = _Attempts()
        by_key = {}
        ac = as_completed()
        for u in units:
            f = self._submit(u, 0)
            by_key[f.key] = u
            ac.add(f)
        for f in ac:
            u = by_key.pop(f.key)
            if f.status == "finished":
                frame = f.result()
                f.release()
                yield u, frame
                continue
            try:
                exc = f.exception()
            except Exception as err:  # noqa: BLE001 - e.g. CancelledError: the worker or scheduler went away
                exc = err
            f.release()
            attempts.failed(u, exc or RuntimeError(f"task {f.status}"))
            g = self._submit(u, attempts.n[u.unit_id])
            by_key[g.key] = u
            ac.add(g)

    def close(self, abort: bool = False):
        with self._quiet:
            try:
                if self.client is not None:
                    self.client.close()
            finally:
                if self.cluster is not None:
                    self.cluster.close()


class _QuietDask:
    """Silences distributed's shutdown chatter (heartbeats to a closing scheduler) in this process."""

    _NAMES = ("distributed", "distributed.core", "distributed.worker", "distributed.nanny",
              "distributed.scheduler", "distributed.batched", "distributed.comm")

    def __enter__(self):
        import logging

        self._levels = {n: logging.getLogger(n).level for n in self._NAMES}
        for n in self._NAMES:
            logging.getLogger(n).setLevel(logging.CRITICAL + 1)

    def __exit__(self, *exc):
        import logging

        for n, level in self._levels.items():
            logging.getLogger(n).setLevel(level)
        return False
