"""One driver in every mode (issue 13): without traffic replay/coupled = none; traffic shows as traffic."""

from __future__ import annotations

import math
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest

from sumo_bridge.traffic import compare_to_none, energy_causes, run_traffic
from vehicle_model import kernel as K
from vehicle_model.driver import ACCEL_COMFORT_MPS2, DECEL_COMFORT_MPS2
from vehicle_model.simulate import pack_parameters
from vehicle_model.timestep import (
    DECEL_FLOOR_MPS2,
    braking_decel_mps2,
    regen_decel_mps2,
    step_braking_j,
    step_friction_j,
    trajectory_friction_j,
    trajectory_friction_parts_j,
)
from vehicle_model.vehicle_io import load_preset

VTYPES = ('<vType id="diesel" vClass="truck" sigma="0.5" speedDev="0" length="16.5" maxSpeed="25" accel="1.3" '
          'decel="4.0" emergencyDecel="7.0" minGap="2.5">'
          '<param key="truck_energy.vehicle" value="conventional-40t-vecto"/></vType>'
          '<vType id="bev" vClass="truck" sigma="0.5" speedDev="0" length="16.5" maxSpeed="25" accel="1.3" '
          'decel="4.0" emergencyDecel="7.0" minGap="2.5">'
          '<param key="truck_energy.vehicle" value="bev-40t"/>'
          '<param key="truck_energy.soc_initial" value="0.6"/></vType>'
          '<vType id="car" vClass="passenger" sigma="0" speedDev="0" length="4.5" maxSpeed="33" accel="2.6" '
          'decel="4.5" emergencyDecel="9.0"/>')


@pytest.fixture(scope="module")
def hilly(tmp_path_factory) -> Path:
    """One-lane road, 80 km/h: 1 km flat, 1 km at +4 %, 0.8 km flat, 1 km at -4 %, 1.2 km flat (all x,y,z)."""
    from sumolib import checkBinary

    d = tmp_path_factory.mktemp("hilly")
    (d / "h.nod.xml").write_text(
        '<nodes><node id="a" x="0" y="0" z="0"/><node id="b" x="1000" y="0" z="0"/>'
        '<node id="c" x="2000" y="0" z="40"/><node id="e" x="2800" y="0" z="40"/>'
        '<node id="f" x="3800" y="0" z="0"/><node id="g" x="5000" y="0" z="0"/></nodes>')
    edges = "".join(f'<edge id="{i}" from="{a}" to="{b}" numLanes="1" speed="22.22"/>'
                    for i, a, b in (("e1", "a", "b"), ("e2", "b", "c"), ("e3", "c", "e"), ("e4", "e", "f"),
                                    ("e5", "f", "g")))
    (d / "h.edg.xml").write_text(f"<edges>{edges}</edges>")
    net = d / "h.net.xml"
    subprocess.run([checkBinary("netconvert"), "-n", str(d / "h.nod.xml"), "-e", str(d / "h.edg.xml"), "-o",
                    str(net), "--offset.disable-normalization", "--no-turnarounds", "true"],
                   check=True, capture_output=True)
    return net


def _routes(net: Path, body: str, name: str) -> Path:
    p = net.parent / name
    p.write_text(f"<routes>{VTYPES}{body}</routes>")
    return p


MISSION = ('<vehicle id="{id}" type="{t}" depart="{dep}" departSpeed="{vs}">'
           '<route edges="e1 e2 e3 e4 e5"/>'
           '<stop lane="e3_0" endPos="500" duration="120"/><stop lane="e5_0" endPos="400" duration="60"/>'
           '</vehicle>')


def _run(net, rou, mode, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_traffic(net_file=net, route_files=[rou], mode=mode, **kw)


@pytest.fixture(scope="module")
def alone(hilly):
    """Two trucks far apart (no traffic), each mode; the comparison tables."""
    body = (MISSION.format(id="diesel_t", t="diesel", dep=0, vs=0)
            + MISSION.format(id="bev_t", t="bev", dep=2000, vs=0))
    rou = _routes(hilly, body, "alone.rou.xml")
    out = {}
    for mode in ("replay", "coupled"):
        info = {}
        runs = _run(hilly, rou, mode, info=info)
        out[mode] = (runs, compare_to_none(runs), info)
    return out


@pytest.mark.parametrize("mode", ["replay", "coupled"])
def test_without_traffic_the_modes_give_none(alone, mode):
    runs, table, _ = alone[mode]
    assert set(table["status"]) == {"ok"}
    for row in table.to_dict(orient="records"):
        assert abs(row["energy_delta_pct"]) < 2.0, row
        t0, t1 = row["time_on_road_none_s"], row["time_on_road_traffic_s"]
        assert abs(t1 / t0 - 1.0) < 0.02, row
        assert row["friction_forced_kwh"] == pytest.approx(0.0, abs=1e-9)
        assert row["delta_forced_braking_kwh"] == pytest.approx(0.0, abs=1e-9)
        assert row["waits"] == 0 and row["stops_traffic"] == row["stops_none"] == 2
    bev = table.set_index("truck").loc["bev_t"]
    # the BEV regenerates on the descent and at the stops as in none (no friction forced by SUMO)
    assert bev["friction_share_traffic"] <= bev["friction_share_none"] + 0.02


def test_model_driver_overrides_the_vtype(alone, hilly):
    runs, _, info = alone["replay"]
    assert any("model's driver" in o and "--driver sumo" in o for o in info["overridden"])
    for run in runs.values():
        v, t = run.speed_mps, run.time_s
        a = np.diff(v) / np.diff(t)
        assert a.max() <= ACCEL_COMFORT_MPS2 + 1e-6            # not the vType's 1.3 m/s^2
        assert -a.min() <= run.decel_mps2 + 0.05                 # the driver's braking, not SUMO's 4.0
        assert run.driver == "model"
    # SUMO's own driver keeps the vType: accelerates at 1.3 m/s^2 and dawdles (sigma 0.5)
    rou = _routes(hilly, MISSION.format(id="diesel_t", t="diesel", dep=0, vs=0), "sumo.rou.xml")
    info = {}
    runs = _run(hilly, rou, "replay", driver="sumo", info=info)
    a = np.diff(runs["diesel_t"].speed_mps)
    assert a.max() > 1.0
    assert not any("model's driver" in o for o in info["overridden"])


def test_coupled_follows_the_command_and_the_powertrain(alone):
    runs, _, _ = alone["coupled"]
    for run in runs.values():
        v, cmd, amax = run.speed_mps, run.speed_command_mps, run.accel_max_mps2
        ok = np.isfinite(cmd[:-1])
        assert np.all(v[1:][ok] <= cmd[:-1][ok] + 1e-6)          # SUMO applied min(command, safe)
        assert np.all(cmd[:-1][ok] <= v[:-1][ok] + np.maximum(amax[:-1][ok], 0.0) + 1e-6)


def test_start_at_sumo_departspeed(hilly):
    rou = _routes(hilly, MISSION.format(id="fast", t="diesel", dep=0, vs=15), "fast.rou.xml")
    runs = _run(hilly, rou, "coupled")
    run = runs["fast"]
    assert run.speed_mps[0] == pytest.approx(15.0, abs=0.01)
    assert run.base_cycle.speed_ref_mps[0] == pytest.approx(15.0)
    row = compare_to_none(runs).iloc[0]
    assert abs(row["energy_delta_pct"]) < 2.0
    assert row["speed_shortfall_max_mps"] < 1.0               # no 'shortfall' from a start at 0


def test_a_car_braking_hard_ahead_is_attributed_to_traffic(hilly):
    body = ('<vehicle id="car" type="car" depart="0" departSpeed="20"><route edges="e1 e2 e3 e4 e5"/></vehicle>'
            + MISSION.format(id="bev_t", t="bev", dep=3, vs=20))
    rou = _routes(hilly, body, "brake.rou.xml")
    events = {}

    def script(ls, t):
        ids = ls.vehicle.getIDList()
        if "car" not in ids or "bev_t" not in ids:
            return
        if "t0" not in events and ls.vehicle.getDistance("car") > 300:
            events["t0"] = t
            ls.vehicle.setSpeed("car", 0.0)               # an emergency stop at its decel (4.5 m/s^2)
        elif "t0" in events and "t1" not in events and t > events["t0"] + 20:
            events["t1"] = t
            ls.vehicle.setSpeed("car", -1.0)
    runs = _run(hilly, rou, "coupled", step_callback=script)
    run = runs["bev_t"]
    assert run.ok and run.collisions == 0
    assert "t1" in events
    row = compare_to_none(runs).set_index("truck").loc["bev_t"]
    assert row["friction_forced_kwh"] > 0.05                  # braking beyond regeneration, forced
    assert row["delta_forced_braking_kwh"] > 0.05
    assert row["friction_share_traffic"] > row["friction_share_none"]
    assert row["energy_traffic_kwh"] > row["energy_none_kwh"]
    causes = sum(row[f"delta_{k}_kwh"] for k in ("route", "ends", "stop_go", "forced_braking", "speed",
                                                      "other"))
    assert causes == pytest.approx(row["energy_traffic_kwh"] - row["energy_none_kwh"], abs=1e-9)


def test_energy_causes_add_up_and_separate():
    none = {"fuel_energy_kwh": 100.0, "energy_breakdown_j": {
        "traction": 3.6e8, "aero": 1.0e8, "rolling": 1.5e8, "potential": 0.0, "kinetic": 0.0,
        "braking": 1.1e8, "friction_brake": 1.1e8, "regenerated": 0.0}}
    traffic = {"fuel_energy_kwh": 110.0, "energy_breakdown_j": {
        "traction": 3.96e8, "aero": 0.9e8, "rolling": 1.5e8, "potential": 0.0, "kinetic": 0.0,
        "braking": 1.56e8, "friction_brake": 1.56e8, "regenerated": 0.0}}
    c = energy_causes(none, traffic, forced_friction_j=0.18e8)
    k = 100.0 / 3.6e8
    assert c["speed_kwh"] == pytest.approx(k * -0.1e8)
    assert c["forced_braking_kwh"] == pytest.approx(k * 0.18e8)
    assert c["stop_go_kwh"] == pytest.approx(k * (0.46e8 - 0.18e8))
    assert c["route_kwh"] == pytest.approx(0.0) and c["ends_kwh"] == pytest.approx(0.0)
    assert sum(c.values()) == pytest.approx(10.0)
    # inserted slower than departSpeed: less kinetic energy at the start is the truck's to supply
    slow = {**traffic, "energy_breakdown_j": {**traffic["energy_breakdown_j"], "kinetic": 0.2e8}}
    c2 = energy_causes(none, slow, forced_friction_j=0.18e8)
    assert c2["ends_kwh"] == pytest.approx(k * 0.2e8) and c2["route_kwh"] == pytest.approx(0.0)


def test_regeneration_aware_braking_rate():
    bev, diesel = load_preset("bev-80t"), load_preset("conventional-40t-vecto")
    p = pack_parameters(bev)
    m = p[K.P_MASS0]
    ft, pw = K.drive_constants(p)[3], K.drive_constants(p)[5]
    for v in (5.0, 13.9, 22.0):
        road = m * K.GRAVITY * p[K.P_CRR] + p[K.P_CAERO] * v * v
        expect = (min(ft, -pw / v) + road) / m                # Eq. (16) limit + Eq. (2) road load
        assert regen_decel_mps2(p, v, 0.0, m, 0.5) == pytest.approx(expect, rel=1e-9)
        assert regen_decel_mps2(p, v, 0.0, m, p[K.P_SOC_MAX]) == pytest.approx(road / m, rel=1e-9)
        b = braking_decel_mps2(p, v, m)
        assert b == pytest.approx(min(DECEL_COMFORT_MPS2, max(DECEL_FLOOR_MPS2, expect)))
    assert braking_decel_mps2(p, 22.0, m) < DECEL_COMFORT_MPS2      # 80 t at 80 km/h: regen binds
    pd_ = pack_parameters(diesel)
    assert braking_decel_mps2(pd_, 22.0, pd_[K.P_MASS0]) == DECEL_COMFORT_MPS2


def test_step_friction_is_the_energy_balance():
    diesel = load_preset("conventional-40t-vecto")
    p = pack_parameters(diesel)
    m = p[K.P_MASS0]
    v0, v1, dt = 20.0, 16.0, 2.0
    vbar = 0.5 * (v0 + v1)
    road = m * K.GRAVITY * p[K.P_CRR] + p[K.P_CAERO] * vbar * vbar
    expect = (m * (v0 - v1) / dt - road) * vbar * dt           # Eq. (1): all braking is friction
    assert step_friction_j(p, v0, v1, dt, 0.0, m, 0.5) == pytest.approx(expect, rel=1e-12)
    assert step_friction_j(p, v1, v0, dt, 0.0, m, 0.5) == 0.0
    bev = pack_parameters(load_preset("bev-40t"))
    assert step_friction_j(bev, 20.0, 19.5, 1.0, 0.0, bev[K.P_MASS0], 0.5) == 0.0  # regeneration takes it
    assert math.isfinite(step_friction_j(bev, 20.0, 10.0, 1.0, 0.0, bev[K.P_MASS0], 0.5))


def test_forced_friction_beyond_the_drivers_rate():
    """The cause 'forced braking' is the friction a hard step costs beyond braking it at the driver's
    rate: none for a diesel (its friction brake takes all braking at any rate, so a hard stop costs
    what the stop costs: stop-and-go), all of it for a BEV whose driver's rate regenerates, all of
    it where the driver's rate needs no brake (uphill: the road load slows the truck)."""
    a_d = DECEL_COMFORT_MPS2
    v = np.array([20.0, 16.0, 12.0, 8.0, 8.0])               # 4 m/s^2 steps, then cruise
    dt = np.ones(5)
    for name, flat_extra in (("conventional-40t-vecto", 0.0), ("bev-40t", None)):
        p = pack_parameters(load_preset(name))
        m = np.full(5, p[K.P_MASS0])
        flat = np.zeros(5)
        fric = trajectory_friction_j(p, v, dt, flat, m, 0.5)
        ex = trajectory_friction_parts_j(p, v, dt, flat, m, 0.5, a_d)[1]
        assert np.all(fric[:3] > 0.0) and np.all(ex >= 0.0) and np.all(ex <= fric + 1e-9)
        if flat_extra is not None:
            assert ex[:3] == pytest.approx(np.zeros(3), abs=1e-6 * fric[:3].max())   # diesel: all braking
        else:
            # the driver's rate from each step's speed regenerates within the limits: all of it is extra
            for i in range(3):
                assert step_friction_j(p, v[i], v[i] - a_d, 1.0, 0.0, m[i], 0.5) == 0.0
            assert ex[:3] == pytest.approx(fric[:3], rel=1e-12)
        # a gentle step is never extra; the braking work is the whole of Eq. 1's braking
        assert trajectory_friction_parts_j(p, np.array([20.0, 19.6]), np.ones(2), np.zeros(2), m[:2], 0.5,
                                           a_d)[1][0] == 0.0
        road = m[0] * K.GRAVITY * p[K.P_CRR] + p[K.P_CAERO] * 18.0 ** 2
        assert step_braking_j(p, 20.0, 16.0, 1.0, 0.0, m[0]) == pytest.approx((m[0] * 4.0 - road) * 18.0,
                                                                              rel=1e-12)
    # uphill at 6 %: braking at the driver's rate needs no brake, the hard step's friction is all extra
    p = pack_parameters(load_preset("conventional-40t-vecto"))
    m = np.full(2, p[K.P_MASS0])
    up = np.full(2, 0.06)
    assert step_braking_j(p, 20.0, 20.0 - a_d, 1.0, 0.06, m[0]) == 0.0
    ex = trajectory_friction_parts_j(p, np.array([20.0, 14.0]), np.ones(2), up, m, 0.5, a_d)[1]
    assert ex[0] == pytest.approx(trajectory_friction_j(p, np.array([20.0, 14.0]), np.ones(2), up, m, 0.5)[0])
    assert ex[0] > 0.0


def test_cli_driver_flag_and_cause_table(hilly, capsys):
    from sumo_bridge.cli import main

    rou = _routes(hilly, MISSION.format(id="bev_t", t="bev", dep=0, vs=0), "cli.rou.xml")
    assert main(["evaluate", "-n", str(hilly), "-r", str(rou), "--traffic", "coupled"]) == 0
    out, err = capsys.readouterr()
    assert "energy difference traffic - none by cause" in out and "forced friction kWh" in out
    assert "model's driver" in err
    assert main(["evaluate", "-n", str(hilly), "-r", str(rou), "--traffic", "replay", "--driver", "sumo",
                 "--json"]) == 0
    out, err = capsys.readouterr()
    import json

    row = json.loads(out)["traffic_comparison"][0]
    assert row["driver"] == "sumo" and row["status"] == "ok"
    assert "model's driver" not in err
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "-n", str(hilly), "-r", str(rou), "--driver", "sumo"])
    assert exc.value.code == 2
    assert "--driver goes with --traffic" in capsys.readouterr().err


def test_cli_soc_initial_reaches_the_sumo_run_and_the_comparison(hilly, capsys, monkeypatch):
    """``--soc-initial`` overrides the vType's ``truck_energy.soc_initial`` (0.6) in the SUMO run
    (the coupled driver's limits), in the comparison with ``none`` and in the evaluation."""
    import json

    import sumo_bridge.traffic as T
    from sumo_bridge.cli import main

    seen = {}
    original = T.compare_to_none

    def spy(runs, *a, **kw):
        seen.update({vid: run.soc_initial for vid, run in runs.items()})
        return original(runs, *a, **kw)

    monkeypatch.setattr(T, "compare_to_none", spy)
    rou = _routes(hilly, MISSION.format(id="bev_s", t="bev", dep=0, vs=0), "soc.rou.xml")
    assert main(["evaluate", "-n", str(hilly), "-r", str(rou), "--traffic", "coupled",
                 "--soc-initial", "0.9", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert seen == {"bev_s": 0.9}
    (truck,) = doc["trucks"]
    assert truck["soc_initial"] == pytest.approx(0.9)
    row = doc["traffic_comparison"][0]
    assert row["status"] == "ok"
