"""Regression of the shipped scenarios against networks/*/expected.json (sumo_bridge.regress)."""

from __future__ import annotations

import copy
import json

import pytest

from sumo_bridge import regress
from sumo_bridge.cli import main

SCENARIOS = regress.scenario_dirs()


def _failures(rows):
    return [r for r in rows if r["status"] in regress.FAILING]


def test_every_shipped_scenario_has_expectations():
    assert {d.name for d in SCENARIOS} >= {"intercity-136km", "urban-delivery", "monaco", "vecto-longhaul",
                                            "vecto-regional", "vecto-urban"}
    for d in SCENARIOS:
        data = json.loads(regress.expected_path(d).read_text())
        assert data["configurations"], d.name
        for modes in data["configurations"].values():
            for trucks in modes.values():
                for truck in trucks.values():
                    for fig in (truck.get("figures") or {}).values():
                        if isinstance(fig["expected"], float):
                            assert "rtol" in fig and "atol" in fig


@pytest.mark.parametrize("scenario", SCENARIOS, ids=[d.name for d in SCENARIOS])
def test_static_figures_match(scenario):
    rows = regress.check_scenario(scenario, traffic=False)
    bad = _failures(rows)
    assert not bad, regress.format_table(bad)
    assert any(r["status"] == "ok" for r in rows)


def test_traffic_figures_match_intercity():
    d = regress.NETWORKS_DIR / "intercity-136km"
    expected = json.loads(regress.expected_path(d).read_text())
    modes = {m for ms in expected["configurations"].values() for m in ms}
    assert {"none", "replay", "coupled"} <= modes
    rows = regress.check_scenario(d, traffic=True)
    bad = _failures(rows)
    assert not bad, regress.format_table(bad)
    assert not [r for r in rows if r["status"] == "skipped"]


def test_drift_is_detected_and_reported():
    d = regress.NETWORKS_DIR / "vecto-longhaul"
    expected = json.loads(regress.expected_path(d).read_text())
    actual = regress.compute_figures(d, traffic=False)
    assert not _failures(regress.compare(expected, actual))
    broken = copy.deepcopy(expected)
    cfg = next(iter(broken["configurations"]))
    truck = next(t for t in broken["configurations"][cfg]["none"].values() if t.get("figures"))
    fig = next(k for k, v in truck["figures"].items() if isinstance(v["expected"], float) and v["expected"] > 1)
    truck["figures"][fig]["expected"] *= 1 + 1e-4
    rows = _failures(regress.compare(broken, actual))
    assert [r["figure"] for r in rows] == [fig]
    assert rows[0]["drift"] == pytest.approx(1e-4, rel=1e-2)
    table = regress.format_table(rows)
    assert fig in table and "DRIFT" in table and "rtol 1e-06" in table


def test_cli_exit_status(tmp_path, capsys):
    assert main(["regress", "vecto-longhaul", "--no-traffic"]) == 0
    assert "vecto-longhaul: ok" in capsys.readouterr().out
    # a copy of the scenario with a tampered expectation fails with status 1
    import shutil

    src = regress.NETWORKS_DIR / "vecto-longhaul"
    dst = tmp_path / "vecto-longhaul"
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("build"))
    data = json.loads((dst / "expected.json").read_text())
    for trucks in data["configurations"].values():
        for t in trucks["none"].values():
            if t.get("figures"):
                t["figures"]["trip_time_s"]["expected"] += 10.0
    (dst / "expected.json").write_text(json.dumps(data))
    assert main(["regress", str(dst), "--no-traffic"]) == 1
    out = capsys.readouterr().out
    assert "trip_time_s" in out and "DRIFT" in out
    assert main(["regress", "no-such-scenario"]) == 2
