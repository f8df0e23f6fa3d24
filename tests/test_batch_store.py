"""Batch output folder and resume: content keys, the lock, output errors, unreadable parts, --retry-failed."""

from __future__ import annotations

import errno
import os
import shutil

import pandas as pd
import pytest

from sumo_bridge.batch import load_spec, plan_batch, read_results, run_batch
from sumo_bridge.batch import worker as batch_worker
from sumo_bridge.batch.keys import ContentKeys
from sumo_bridge.batch.storage import OutputLock
from sumo_bridge.cli import main
from tests.batch_helpers import ROOT, table, write_cycle, write_spec
from vehicle_model.errors import InputError


def _run(spec, out, **kw):
    return run_batch(load_spec(spec), out, workers=1, progress=False, plot=False, **kw)


def _errors(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("truck-energy: error: ")]


def test_editing_an_input_recomputes_its_cases_and_only_those(tmp_path):
    write_cycle(tmp_path / "c.csv", grade=0.01)
    write_cycle(tmp_path / "d.csv", grade=0.0)
    (tmp_path / "truck.toml").write_text((ROOT / "vehicle_model" / "presets" / "bev-40t.toml").read_text())
    spec = write_spec(tmp_path, cycles=("c.csv", "d.csv"), vehicles=("truck.toml",), chunk_size=4)
    first = _run(spec, tmp_path / "o")
    assert first.n_computed == 24 and first.n_failed == 0
    assert _run(spec, tmp_path / "o").n_computed == 0                 # unchanged: nothing computed
    # the cycle file is edited in place (same path): its 12 cases are computed again, d.csv's are not
    write_cycle(tmp_path / "c.csv", grade=0.03)
    again = _run(spec, tmp_path / "o")
    assert (again.n_skipped, again.n_computed) == (12, 12)
    fresh = _run(spec, tmp_path / "fresh")
    assert table(again.results).equals(table(fresh.results))
    c_old = first.results[first.results["source"] == "c.csv"]["electric_energy_kwh"].to_numpy()
    c_new = again.results[again.results["source"] == "c.csv"]["electric_energy_kwh"].to_numpy()
    assert (c_new > c_old).all()                                       # steeper: more energy
    # a comment in the vehicle file changes nothing; a value changes every case
    toml = tmp_path / "truck.toml"
    toml.write_text("# a comment\n" + toml.read_text())
    assert _run(spec, tmp_path / "o").n_computed == 0
    assert "payload_kg = 19300.0" in toml.read_text()
    toml.write_text(toml.read_text().replace("payload_kg = 19300.0", "payload_kg = 12345.0", 1))
    assert _run(spec, tmp_path / "o").n_computed == 24
    # the same content under two names: distinct cases, both computed
    shutil.copy(tmp_path / "d.csv", tmp_path / "e.csv")
    spec2 = write_spec(tmp_path, cycles=("d.csv", "e.csv"), vehicles=("truck.toml",), chunk_size=4, name="u")
    plan = plan_batch(load_spec(spec2))
    assert len(set(plan.case_ids)) == len(plan.case_ids) == 24


def test_scenario_key_follows_every_file_it_reads(tmp_path):
    src = ROOT / "networks" / "urban-delivery"
    d = tmp_path / "u"
    shutil.copytree(src, d)
    cfg = d / "urban-delivery.sumocfg"
    key = ContentKeys().scenario(cfg)
    moved = tmp_path / "elsewhere"
    shutil.copytree(d, moved)
    assert ContentKeys().scenario(moved / "urban-delivery.sumocfg") == key     # paths are not the key
    rou = d / "urban-delivery.rou.xml"
    rou.write_text(rou.read_text().replace('value="bev-40t"', 'value="my-bev.toml"'))
    k_rou = ContentKeys().scenario(cfg)
    assert k_rou != key
    (d / "my-bev.toml").write_text((ROOT / "vehicle_model" / "presets" / "bev-40t.toml").read_text())
    k_toml = ContentKeys().scenario(cfg)
    assert k_toml != k_rou                                   # the vehicle file it names now exists
    (d / "my-bev.toml").write_text("# edited\n" + (d / "my-bev.toml").read_text())
    assert ContentKeys().scenario(cfg) != k_toml
    add = d / "urban-delivery.add.xml"
    before = ContentKeys().scenario(cfg)
    add.write_text(add.read_text().replace("<additional", "<!-- x -->\n<additional", 1))
    assert ContentKeys().scenario(cfg) != before


def test_a_second_batch_into_a_locked_folder_refuses_at_once(tmp_path, capsys):
    write_cycle(tmp_path / "c.csv")
    spec = write_spec(tmp_path)
    out = tmp_path / "o"
    out.mkdir()
    with OutputLock(out):
        code = main(["batch", str(spec), "-o", str(out), "--workers", "1", "--no-progress"])
        err = capsys.readouterr().err
        assert code == 2 and _errors(err) == [
            f"truck-energy: error: {out}: another batch is writing here (pid {os.getpid()})"]
        assert not list((out / "results").glob("*"))
    assert main(["batch", str(spec), "-o", str(out), "--workers", "1", "--no-progress", "--no-plot"]) == 0


def test_output_folder_errors_are_one_line(tmp_path, capsys):
    write_cycle(tmp_path / "c.csv")
    spec = write_spec(tmp_path)
    a_file = tmp_path / "c.csv"
    for out, why in ((a_file, "not a folder (a file of that name exists)"),
                     (a_file / "sub", "cannot create the output folder (Not a directory)")):
        assert main(["batch", str(spec), "-o", str(out), "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert _errors(err) == [f"truck-energy: error: {out}: {why}"] and "Traceback" not in err


def test_disk_full_is_one_line_and_the_parts_written_stay_valid(tmp_path, monkeypatch, capsys):
    write_cycle(tmp_path / "c.csv")
    spec = write_spec(tmp_path)
    import pyarrow.parquet as pq

    real = pq.write_table                      # the parts are written with pyarrow (storage.part_table)
    writes = []

    def full_after_three(table, path, *a, **kw):
        writes.append(path)
        if len(writes) > 3:                    # a partial file, then ENOSPC (as pyarrow reports it)
            with open(path, "wb") as fh:
                fh.write(b"PAR1")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(table, path, *a, **kw)

    monkeypatch.setattr(pq, "write_table", full_after_three)
    out = tmp_path / "o"
    assert main(["batch", str(spec), "-o", str(out), "--workers", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    (line,) = _errors(err)
    assert "No space left on device" in line and "results/part-" in line and "Traceback" not in err
    monkeypatch.undo()
    assert len(read_results(out)) == 3 and not list((out / "results").glob(".*"))    # no temp files left
    rep = _run(spec, out)
    assert (rep.n_skipped, rep.n_computed) == (3, 9)
    assert table(rep.results).equals(table(_run(spec, tmp_path / "ref").results))


def test_unreadable_parts_are_moved_aside_and_recomputed(tmp_path):
    write_cycle(tmp_path / "c.csv")
    spec = write_spec(tmp_path)
    out = tmp_path / "o"
    ref = _run(spec, out)
    parts = sorted((out / "results").glob("part-*.parquet"))
    parts[0].write_bytes(parts[0].read_bytes()[:40])                   # truncated
    (out / "results" / "part-zzzz.parquet").write_text("not parquet")   # foreign
    with pytest.warns(UserWarning, match="unreadable part .* moved to .*corrupt") as rec:
        rep = _run(spec, out)
    assert len(rec) == 2 and rep.n_computed == 1 and rep.n_skipped == 11
    assert {p.name for p in (out / "corrupt").iterdir()} == {parts[0].name, "part-zzzz.parquet"}
    assert table(rep.results).equals(table(ref.results))


def test_failed_cases_are_kept_until_retry_failed(tmp_path, monkeypatch, capsys):
    write_cycle(tmp_path / "c.csv")
    spec = write_spec(tmp_path, grid='"drive.pack_count" = [0, 3, 4]')      # pack_count 0 is invalid
    real = batch_worker._evaluate_many

    def charger_gone(vehicles, cycle, socs, mission):                     # e.g. an external input missing
        if vehicles[0].drive.pack_count == 4:
            raise InputError("c.csv: the charger database is not reachable")
        return real(vehicles, cycle, socs, mission)

    monkeypatch.setattr(batch_worker, "_evaluate_many", charger_gone)
    first = _run(spec, tmp_path / "o")
    assert first.n_failed == 2
    monkeypatch.undo()
    again = _run(spec, tmp_path / "o")
    assert again.n_computed == 0 and again.n_failed == 2                  # stored failures are results
    out = tmp_path / "o"
    code = main(["batch", str(spec), "-o", str(out), "--workers", "1", "--no-progress", "--no-plot",
                 "--retry-failed"])
    assert code == 1                                                      # pack_count 0 still fails
    assert "3 cases (1 already stored, 2 computed" in capsys.readouterr().out
    res = read_results(out).set_index("drive.pack_count")
    assert len(res) == 3 and res.loc[4, "error"] is None and "pack_count" in res.loc[0, "error"]
    assert read_results(out)["case_id"].is_unique


def test_worker_failures_stored_by_earlier_versions_are_recomputed(tmp_path):
    write_cycle(tmp_path / "c.csv")
    spec = write_spec(tmp_path)
    out = tmp_path / "o"
    ref = _run(spec, out)
    part = sorted((out / "results").glob("part-*.parquet"))[0]
    old = pd.read_parquet(part)
    old = old[["case_id", "unit_id", "source", "source_kind", "truck", "vehicle", "kind", "traffic"]].assign(
        error="worker failed: BrokenProcessPool: A process in the process pool was terminated abruptly")
    old.to_parquet(part, index=False)
    rep = _run(spec, out)
    assert rep.n_computed == 1 and rep.n_failed == 0 and table(rep.results).equals(table(ref.results))


def test_case_digest_is_the_digest_of_the_whole_key():
    """Case ids stay those of earlier versions (stored results are reused): the spliced JSON is the
    canonical JSON of the whole key."""
    from sumo_bridge.batch.keys import case_digest, digest

    rests = [{}, {"source": {"kind": "scenario", "content": "ab", "occurrence": 0}, "truck": "t",
                  "vehicle": "v", "traffic": "none", "soc_initial": 0.8, "step_m": 10.0, "seed": None,
                  "costs": None}, {"d": 2, "zz": [1, 2.5]}, {"a": 1}]
    configs = [{}, {"drive.pack_count": 6, "chassis.payload_kg": 50000.0}, {"x": {"b": 1, "a": [1.5, "s"]}}]
    for rest in rests:
        for config in configs:
            assert case_digest(config, rest) == digest({"config": config, **rest})
