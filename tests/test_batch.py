"""Batch sweeps (sumo_bridge.batch, `truck-energy batch`)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest

from sumo_bridge.batch import apply_config, load_spec, parse_spec, plan_batch, read_results, run_batch
from sumo_bridge.cli import main
from sumo_bridge.scenario import load_scenario
from vehicle_model.errors import InputError
from vehicle_model.mission import simulate_mission
from vehicle_model.simulate import simulate
from vehicle_model.vehicle_io import load_preset

ROOT = Path(__file__).resolve().parents[1]
INTERCITY = ROOT / "networks" / "intercity-136km" / "intercity-136km.sumocfg"
URBAN = ROOT / "networks" / "urban-delivery" / "urban-delivery.sumocfg"
VDRI = ROOT / "vehicle_model" / "data" / "vecto" / "LongHaul.vdri"

SPEC = f"""
name = "t"
scenarios = ["{INTERCITY}", "broken.sumocfg"]
chunk_size = 2
[grid]
"drive.pack_count" = {{from = 9, to = 12}}
drive.motor_count = [4, 6]
"""


def _write(tmp_path, text=SPEC, name="spec.toml"):
    (tmp_path / "broken.sumocfg").write_text(
        '<configuration><input><net-file value="missing.net.xml"/>'
        '<route-files value="missing.rou.xml"/></input></configuration>')
    p = tmp_path / name
    p.write_text(text)
    return p


def _frame(rep):
    return rep.results.drop(columns=["unit_id"]).sort_values("case_id").reset_index(drop=True)


def test_broken_scenario_is_recorded_and_the_rest_completes(tmp_path, capsys):
    spec = _write(tmp_path)
    code = main(["batch", str(spec), "-o", str(tmp_path / "out"), "--workers", "1", "--no-progress"])
    assert code == 1                                            # some case failed
    out = tmp_path / "out"
    res = pd.read_csv(out / "results.csv")
    broken = res[res["source"] == "broken.sumocfg"]
    assert len(broken) == 1 and broken["error"].str.contains("missing.net.xml|no such file").all()
    ok = res[res["source"] != "broken.sumocfg"]
    # the diesel truck has no drive: one configuration; the BEV: 4 x 2
    assert sorted(ok.groupby("truck").size().items()) == [("bev_80t", 8), ("diesel_80t", 1)]
    assert ok["error"].isna().all() and (ok["energy_kwh_per_km"] > 0).all()
    assert (out / "pareto.csv").is_file() and (out / "tradeoff.png").stat().st_size > 1000
    assert list((out / "results").glob("part-*.parquet"))
    text = capsys.readouterr().out
    assert "1 failed" in text and "Pareto-optimal" in text
    par = pd.read_csv(out / "pareto.csv")
    assert set(par["truck"]) == {"bev_80t", "diesel_80t"}


def test_all_ok_exits_0(tmp_path):
    spec = _write(tmp_path, SPEC.replace(', "broken.sumocfg"', ""))
    assert main(["batch", str(spec), "-o", str(tmp_path / "o"), "--workers", "1", "--no-progress",
                 "--no-plot"]) == 0


def test_invalid_configuration_is_a_failed_case(tmp_path):
    spec = parse_spec({"cycles": [str(VDRI)], "vehicles": ["bev-40t"],
                       "grid": {"drive.pack_count": [0, 4]}}, tmp_path)
    rep = run_batch(spec, tmp_path / "o", workers=1, progress=False, plot=False)
    assert rep.n_cases == 2 and rep.n_failed == 1
    err = rep.results.set_index("drive.pack_count")["error"]
    assert "ElectricDrive.pack_count: must be an integer >= 1" in err[0] and pd.isna(err[4])


def test_interrupted_batch_resumes_without_recomputing(tmp_path):
    spec = load_spec(_write(tmp_path))
    full = run_batch(spec, tmp_path / "full", workers=1, progress=False, plot=False)
    n_units = full.units_computed
    assert n_units >= 5

    seen = []

    def stop_after_two(unit_id, n):
        seen.append(unit_id)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_batch(spec, tmp_path / "part", workers=1, progress=False, on_unit=stop_after_two, plot=False)
    stored = {p.stem[5:] for p in (tmp_path / "part" / "results").glob("part-*.parquet")}
    assert stored == set(seen)
    again = []
    rep = run_batch(spec, tmp_path / "part", workers=1, progress=False, plot=False,
                    on_unit=lambda uid, n: again.append(uid))
    assert not set(again) & set(seen)                           # nothing stored is recomputed
    assert rep.units_computed == n_units - 2 and len(again) == n_units - 2
    assert rep.n_skipped + rep.n_computed == rep.n_cases == full.n_cases
    pd.testing.assert_frame_equal(_frame(rep), _frame(full))
    # a third run computes nothing
    rep3 = run_batch(spec, tmp_path / "part", workers=1, progress=False, plot=False)
    assert rep3.n_computed == 0 and rep3.n_skipped == rep3.n_cases


def test_process_pool_and_dask_local_give_identical_results(tmp_path, capfd):
    spec = load_spec(_write(tmp_path))
    inline = run_batch(spec, tmp_path / "inline", workers=1, progress=False, plot=False)
    pool = run_batch(spec, tmp_path / "pool", workers=2, progress=False, plot=False)
    pd.testing.assert_frame_equal(_frame(pool), _frame(inline))
    capfd.readouterr()
    dask = run_batch(spec, tmp_path / "dask", workers=2, dask_local=True, progress=False, plot=False)
    pd.testing.assert_frame_equal(_frame(dask), _frame(pool))
    err = capfd.readouterr().err            # the cluster's processes write to this stderr too
    assert "Traceback" not in err and "CommClosedError" not in err, err


def test_grid_results_equal_one_by_one_evaluations(tmp_path):
    spec = parse_spec({"scenarios": [str(URBAN)], "cycles": [str(VDRI)], "vehicles": ["bev-40t"],
                       "chunk_size": 3,
                       "grid": {"drive": {"pack_count": [3, 5], "motor_count": [2, 3]},
                                "chassis.payload_kg": {"from": 19000, "to": 24000, "step": 5000}}},
                      tmp_path)
    rep = run_batch(spec, tmp_path / "o", workers=1, progress=False, plot=False)
    res = rep.results
    assert rep.n_failed == 0 and len(res) == 8 * 3               # LongHaul + 2 trucks of urban-delivery
    base = load_preset("bev-40t")
    cycle_rows = res[res["source_kind"] == "cycle"]
    from vehicle_model.cycle import OperatingCycle

    cyc = OperatingCycle.from_file(VDRI, step_m=10.0)
    for _, r in cycle_rows.iterrows():
        cfg = {k: r[k] for k in ("drive.pack_count", "drive.motor_count", "chassis.payload_kg")}
        cfg = {k: int(v) if k.startswith("drive.") else float(v) for k, v in cfg.items()}
        v = apply_config(base, cfg)
        assert v.drive.pack_count == cfg["drive.pack_count"]
        one = simulate_mission(v, cyc, trace=False).summary if cyc.nodes else simulate(v, cyc).summary
        for k in ("electric_energy_kwh", "time_on_road_s", "soc_final", "soh_loss"):
            assert r[k] == one[k], k
    trucks = {t.id: t for t in load_scenario(configuration_file=URBAN, vehicle="bev-40t").trucks}
    for _, r in res[res["source_kind"] == "scenario"].iterrows():
        tc = trucks[r["truck"]]
        v = replace(tc.vehicle, chassis=replace(tc.vehicle.chassis, payload_kg=float(r["chassis.payload_kg"])),
                    drive=replace(tc.vehicle.drive, pack_count=int(r["drive.pack_count"]),
                                  motor_count=int(r["drive.motor_count"])))
        one = simulate_mission(v, tc.cycle, soc_initial=tc.soc_initial, trace=False).summary
        for k in ("electric_energy_kwh", "trip_time_s", "charging_time_s", "soh_loss", "feasible"):
            assert r[k] == one[k], k
    assert read_results(tmp_path / "o")["case_id"].is_unique


@pytest.mark.parametrize("data, message", [
    ({"scenarios": [str(INTERCITY)], "grid": {"drive.pack_count": [6]}, "colour": 1}, "unknown key(s) colour"),
    ({"scenarios": [str(INTERCITY)]}, "empty grid"),
    ({"scenarios": [str(INTERCITY)], "grid": {}}, "empty grid"),
    ({"scenarios": [str(INTERCITY)], "grid": {"drive.pack_count": []}}, "no values"),
    ({"scenarios": [str(INTERCITY)], "grid": {"drive.pack_cnt": [6]}}, "ElectricDrive has no field 'pack_cnt'"),
    ({"scenarios": [str(INTERCITY)], "grid": {"wheels": [6]}}, "dotted path"),
    ({"scenarios": [str(INTERCITY)], "grid": {"drive.pack_count": [6.5]}}, "not an integer"),
    ({"scenarios": [str(INTERCITY)], "grid": {"drive.pack": [6]}}, "is a component"),
    ({"scenarios": [str(INTERCITY)], "grid": {"drive.pack_count": {"from": 6}}}, "needs 'from' and 'to'"),
    ({"scenarios": ["nope.sumocfg"], "grid": {"drive.pack_count": [6]}}, "no such file"),
    ({"cycles": [str(VDRI)], "grid": {"drive.pack_count": [6]}}, "cycles need vehicles"),
    ({"cycles": [str(VDRI)], "vehicles": ["no-such-truck"], "grid": {"drive.pack_count": [6]}},
     "unknown vehicle preset"),
    ({"scenarios": [str(INTERCITY)], "traffic": "heavy", "grid": {"drive.pack_count": [6]}}, "traffic must be"),
    ({"scenarios": [str(INTERCITY)], "objectives": ["beauty"], "grid": {"drive.pack_count": [6]}},
     "objectives"),
])
def test_bad_spec_is_one_clear_error(tmp_path, data, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_spec(data, tmp_path, "spec.toml")


def test_default_outdir_is_in_the_current_folder_and_a_closed_stdout_keeps_the_status(tmp_path):
    import subprocess
    import sys

    spec = tmp_path / "specs" / "s.toml"
    spec.parent.mkdir()
    spec.write_text(f'cycles = ["{VDRI}"]\nvehicles = ["bev-40t"]\n[grid]\n"drive.pack_count" = [0, 4]\n')
    run_dir = tmp_path / "here"
    run_dir.mkdir()
    # stdout is a pipe closed by its reader (`| head -c0`): the failed case still gives exit 1
    proc = subprocess.Popen([sys.executable, "-m", "sumo_bridge.cli", "batch", str(spec), "--workers", "1",
                             "--no-progress", "--no-plot"], cwd=run_dir,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == 1 and "Traceback" not in err, err
    assert (run_dir / "s-results" / "results.csv").is_file()              # ./<name>-results
    assert not (spec.parent / "s-results").exists()


def test_bad_spec_and_unreachable_scheduler_exit_2_before_any_work(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('scenarios = ["x.sumocfg"]\n[grid]\n"drive.pack_count" = [6]\n')
    assert main(["batch", str(bad), "-o", str(tmp_path / "o1")]) == 2
    assert "no such file" in capsys.readouterr().err
    (tmp_path / "bad2.toml").write_text("scenarios = [\n")
    assert main(["batch", str(tmp_path / "bad2.toml")]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    pytest.importorskip("distributed", reason="dask.distributed is not installed (the 'dask' extra)")
    spec = load_spec(_write(tmp_path))
    with pytest.raises(InputError, match="cannot reach the dask scheduler"):
        run_batch(spec, tmp_path / "o2", scheduler="tcp://127.0.0.1:9", scheduler_timeout_s=2, progress=False)
    assert not (tmp_path / "o2").exists()


def test_plan_is_deterministic(tmp_path):
    spec = load_spec(_write(tmp_path))
    a, b = plan_batch(spec), plan_batch(spec)
    assert a.case_ids == b.case_ids and len(set(a.case_ids)) == len(a.case_ids) == 10
    assert [u.unit_id for u in a.units] == [u.unit_id for u in b.units]


def test_traffic_replay_batch(tmp_path):
    cfg = ROOT / "networks" / "intercity-136km" / "intercity-136km-traffic.sumocfg"
    spec = parse_spec({"scenarios": [str(cfg)], "traffic": "replay", "grid": {"drive.pack_count": [12, 13]}},
                      tmp_path)
    rep = run_batch(spec, tmp_path / "o", workers=1, progress=False, plot=False)
    res = rep.results.set_index(["truck", "drive.pack_count"], drop=False)
    assert rep.n_failed == 0 and rep.units_computed == 1 and len(res) == 3     # one SUMO run
    assert (res["traffic"] == "replay").all() and (res["sumo_trip_time_s"] > 0).all()
    static = run_batch(parse_spec({"scenarios": [str(cfg)], "grid": {"drive.pack_count": [12, 13]}}, tmp_path),
                       tmp_path / "s", workers=1, progress=False, plot=False).results
    static = static.set_index(["truck", "drive.pack_count"], drop=False)
    assert set(static["case_id"]).isdisjoint(res["case_id"])
    assert (res["trip_time_s"] != static.loc[res.index, "trip_time_s"]).all()


@pytest.mark.parametrize("seed", range(6))
def test_non_dominated_is_the_pairwise_definition(seed):
    """The blockwise front (sorted order, blocks of 256) against the definition, row by row: ties,
    repeated rows, infinities (NaN objectives) and fronts across several blocks."""
    import numpy as np

    from sumo_bridge.batch.pareto import non_dominated

    rng = np.random.default_rng(seed)
    n, k = (0, 1, 7, 300, 600, 1100)[seed], 1 + seed % 4
    x = rng.integers(0, 5, (n, k)).astype(float) if seed % 2 else rng.random((n, k))
    x[rng.random((n, k)) < 0.05] = np.inf
    dominated = [bool(np.any(np.all(x <= x[i], axis=1) & np.any(x < x[i], axis=1))) for i in range(n)]
    assert non_dominated(x).tolist() == [not d for d in dominated]
