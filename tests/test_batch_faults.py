"""Batch under faults: a killed pool worker, environment errors in a unit, signals to the batch.

The faults are injected with the test-only ``TRUCK_ENERGY_TEST_FAULT``
variable (sumo_bridge.batch.worker): a worker that SIGKILLs itself, a unit
that raises an OSError, units that sleep so that a signal lands mid-run.
"""

from __future__ import annotations

import signal

import pytest

from sumo_bridge.batch import BatchAborted, load_spec, read_results, run_batch
from sumo_bridge.batch.worker import FAULT_ENV
from sumo_bridge.cli import main
from tests.batch_helpers import cli, session_processes, table, wait_for, write_cycle, write_spec


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A 12-case spec (one case per unit) and its uninterrupted results (in-process)."""
    d = tmp_path_factory.mktemp("small")
    write_cycle(d / "c.csv")
    spec = write_spec(d)
    ref = run_batch(load_spec(spec), d / "ref", workers=1, progress=False, plot=False)
    assert ref.n_failed == 0 and ref.n_cases == 12 and ref.units_computed == 12
    return spec, table(ref.results)


def test_a_sigkilled_pool_worker_is_rerun_and_nothing_is_lost(small, tmp_path, monkeypatch):
    spec, ref = small
    faults = tmp_path / "faults"
    faults.mkdir()
    monkeypatch.setenv(FAULT_ENV, f"sigkill:{faults}")

    def arm(unit_id, n):                       # after the first stored part: a worker kills itself
        (faults / "arm").write_text("1")

    with pytest.warns(UserWarning, match="was lost .*BrokenProcessPool"):
        rep = run_batch(load_spec(spec), tmp_path / "o", workers=2, progress=False, plot=False, on_unit=arm)
    assert (faults / "fired-0").exists()                       # a worker did die mid-batch
    assert rep.n_failed == 0 and rep.n_computed == 12
    assert table(rep.results).equals(ref)
    stored = read_results(tmp_path / "o")
    assert len(stored) == 12 and stored["error"].isna().all()
    # a re-run finds everything stored
    again = run_batch(load_spec(spec), tmp_path / "o", workers=2, progress=False, plot=False)
    assert again.n_computed == 0 and again.n_skipped == 12


def test_an_environment_error_is_rerun_then_stops_the_batch_with_exit_2(small, tmp_path, monkeypatch, capsys):
    spec, ref = small
    faults = tmp_path / "faults"
    faults.mkdir()
    monkeypatch.setenv(FAULT_ENV, f"oserror:{faults}")
    # a transient error (one fault): the unit is run again, nothing fails
    (faults / "arm").write_text("1")
    with pytest.warns(UserWarning, match="was lost .*OSError.*attempt 2 of 3"):
        rep = run_batch(load_spec(spec), tmp_path / "a", workers=1, progress=False, plot=False)
    assert rep.n_failed == 0 and table(rep.results).equals(ref)
    # a persistent one after the first part: the batch stops, the finished part stays
    for f in faults.iterdir():
        f.unlink()

    def arm(unit_id, n):
        (faults / "arm").write_text("100")

    with pytest.warns(UserWarning), pytest.raises(BatchAborted, match=r"failed 3 times \(OSError: .*test "
                                                  r"fault.*the finished parts are stored in"):
        run_batch(load_spec(spec), tmp_path / "b", workers=1, progress=False, plot=False, on_unit=arm)
    kept = read_results(tmp_path / "b")
    assert len(kept) == 1 and kept["error"].isna().all()      # no failure stored, the finished part kept
    # the CLI: one line, exit 2
    capsys.readouterr()
    code = main(["batch", str(spec), "-o", str(tmp_path / "b"), "--workers", "1", "--no-progress"])
    err = capsys.readouterr().err
    errors = [ln for ln in err.splitlines() if ln.startswith("truck-energy: error: ")]
    assert code == 2 and len(errors) == 1 and "failed 3 times" in errors[0] and "Traceback" not in err
    # fixed environment: the re-run completes, identical to an uninterrupted run
    monkeypatch.delenv(FAULT_ENV)
    rep = run_batch(load_spec(spec), tmp_path / "b", workers=1, progress=False, plot=False)
    assert rep.n_skipped == 1 and rep.n_computed == 11 and table(rep.results).equals(ref)


@pytest.mark.parametrize("sig, status, dask", [(signal.SIGTERM, 143, False), (signal.SIGINT, 130, False),
                                               (signal.SIGKILL, -9, False), (signal.SIGINT, 130, True)],
                         ids=["SIGTERM", "SIGINT", "SIGKILL", "SIGINT-dask-local"])
def test_a_signalled_batch_stops_its_workers_and_resumes_identically(small, tmp_path, sig, status, dask):
    spec, ref = small
    out = tmp_path / "o"
    proc = cli(["batch", spec, "-o", out, "--workers", "2", "--no-progress", "--no-plot"]
               + (["--dask-local"] if dask else []), env={FAULT_ENV: "sleep:0.4"})
    try:
        wait_for(lambda: list((out / "results").glob("part-*.parquet")), 120, "the first part")
        assert proc.poll() is None, proc.communicate()
        assert len(session_processes(proc.pid)) >= 3          # the batch, 2 workers (+ resource tracker)
        if sig == signal.SIGINT:
            import os

            os.killpg(proc.pid, sig)                           # Ctrl-C reaches the whole process group
        else:
            proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == status, err
    if sig != signal.SIGKILL:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "resume" in lines[0] and "Traceback" not in err, err
    # no worker or resource tracker is left behind (after SIGKILL the workers notice their parent died)
    wait_for(lambda: not session_processes(proc.pid), 20, "the batch's processes to exit")
    if sig != signal.SIGKILL:      # a writer killed by SIGKILL cannot remove its half-written file
        assert not list((out / "results").glob(".*.tmp"))
    stored = table(read_results(out))           # a half-written part is never read as a result
    assert 0 < len(stored) < 12
    assert stored.equals(ref[ref["case_id"].isin(stored["case_id"])].reset_index(drop=True))
    rep = run_batch(load_spec(spec), out, workers=1, progress=False, plot=False)
    assert rep.n_skipped == len(stored) and table(rep.results).equals(ref)
    assert not list((out / "results").glob(".*.tmp"))       # the resumed run removed what was left
