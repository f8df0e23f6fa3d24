"""Multi-node missions (vehicle_model.mission): charging at nodes, feasibility, mass changes, Eqs. 21-27, 33.

Model level only (no SUMO): cycles from arrays (tests.helpers) with nodes on the grid.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.helpers import constant_cycle, preset, vecto_cycle, with_chassis
from vehicle_model.cycle import Node
from vehicle_model.mission import charging_time_s, simulate_mission
from vehicle_model.simulate import simulate

LEG1_M = 50_000.0
LENGTH_M = 150_000.0


def _bev():
    return preset("bev-40t")


def _two_leg_cycle(charger_power_w=0.0, service_time_s=0.0, loading_time_s=0.0, mass_delta_kg=0.0,
                   node_m=LEG1_M, length_m=LENGTH_M):
    c = constant_cycle(speed_mps=20.0, length_m=length_m)
    return c.with_nodes([Node(distance_m=node_m, service_time_s=service_time_s,
                              loading_time_s=loading_time_s, mass_delta_kg=mass_delta_kg,
                              charger_power_w=charger_power_w, id="mid")])


def _relaxed_delta_soc(vehicle, cycle, start_m, end_m):
    """Delta SoC of a leg with the SoC window relaxed (Eq. 17), as the mission plans it."""
    leg = cycle.slice(start_m, end_m)
    r = simulate(vehicle, leg, soc_initial=0.5, enforce_soc_limits=False, speed_initial_mps=0.0,
                 trace=False)
    return r.summary["soc_final"] - 0.5


def _eq26(soc_arr, dsoc_next, vehicle, p_ch_w, t_lu=0.0, t_s=0.0):
    pk, cap = vehicle.drive.pack, vehicle.drive.energy_capacity_j
    t_need = (pk.soc_min - dsoc_next - soc_arr) * cap / p_ch_w
    t_full = (pk.soc_max - soc_arr) * cap / p_ch_w
    return min(max(t_lu, t_s, t_need), t_full)


# ------------------------------------------------------------------ Eq. (26)
def test_bev_must_charge_at_middle_node_eq26():
    v = _bev()
    p_ch = 150e3
    cyc = _two_leg_cycle(charger_power_w=p_ch, service_time_s=600.0)
    res = simulate_mission(v, cyc, soc_initial=0.2)
    s = res.to_dict()
    node = s["nodes"][0]
    dsoc = _relaxed_delta_soc(v, cyc, LEG1_M, LENGTH_M)
    # the second leg needs more than what is left above SoC_min: charging is needed
    assert node["soc_arrival"] + dsoc < v.drive.pack.soc_min
    expected = _eq26(node["soc_arrival"], dsoc, v, p_ch, t_s=600.0)
    assert expected > 600.0  # the energy need governs, not the service time
    # Eq. (26) plans the arrival at exactly SoC_min; the enforced leg then touches SoC_min and the
    # mission's step 3 adds a margin of 1e-6 SoC (1e-6 C / P_ch, here 0.015 s)
    cap = v.drive.energy_capacity_j
    margin_s = 1e-6 * cap / p_ch
    assert expected <= node["charging_time_s"] <= expected + 1.01 * margin_s
    assert node["dwell_time_s"] == node["charging_time_s"]
    # Eq. (20): SoC after charging
    assert node["soc_departure"] == pytest.approx(
        node["soc_arrival"] + node["charging_time_s"] * p_ch / cap, rel=1e-12)
    assert s["feasible"]
    assert s["soc_final"] == pytest.approx(v.drive.pack.soc_min, abs=1e-5)


def test_faster_charger_shortens_charging_as_eq26_says():
    v = _bev()
    t = {}
    for p_ch in (150e3, 300e3):
        res = simulate_mission(v, _two_leg_cycle(charger_power_w=p_ch, service_time_s=60.0),
                               soc_initial=0.2)
        t[p_ch] = res.to_dict()["nodes"][0]["charging_time_s"]
    # same energy need, t_ch = need * C / P_ch: doubling the power halves the time
    assert t[300e3] == pytest.approx(t[150e3] / 2.0, rel=1e-9)
    assert t[300e3] > 60.0


def test_high_soc_service_time_governs():
    v = _bev()
    p_ch = 150e3
    cyc = _two_leg_cycle(charger_power_w=p_ch, service_time_s=300.0, loading_time_s=240.0,
                         node_m=100_000.0, length_m=120_000.0)
    res = simulate_mission(v, cyc, soc_initial=0.9)
    node = res.to_dict()["nodes"][0]
    cap = v.drive.energy_capacity_j
    t_full = (v.drive.pack.soc_max - node["soc_arrival"]) * cap / p_ch
    assert t_full > 300.0
    # no energy is needed for the next leg: t_ch = max(t_lu, t_s)
    assert node["charging_time_s"] == pytest.approx(300.0, rel=1e-12)
    assert node["dwell_time_s"] == pytest.approx(300.0, rel=1e-12)
    assert node["charging_time_s"] == pytest.approx(
        charging_time_s(node["soc_arrival"], -0.01, v.drive.pack.soc_min, v.drive.pack.soc_max, cap,
                        p_ch, 240.0, 300.0), rel=1e-12)


def test_charger_stronger_than_packs_charges_at_pack_limit():
    v = _bev()
    accept = v.drive.pack_count * v.drive.pack.power_charge_max_w
    res = simulate_mission(v, _two_leg_cycle(charger_power_w=10 * accept, service_time_s=60.0),
                           soc_initial=0.2)
    assert res.to_dict()["nodes"][0]["charger_power_kw"] == pytest.approx(accept / 1e3)


# ------------------------------------------------------------------ feasibility
def test_bev_that_cannot_reach_next_node_is_infeasible():
    v = _bev()
    cyc = _two_leg_cycle(charger_power_w=0.0, service_time_s=600.0)
    res = simulate_mission(v, cyc, soc_initial=0.2)
    s = res.to_dict()
    assert not s["feasible"]
    assert s["infeasible_leg"] == 1
    assert LEG1_M < s["infeasible_distance_m"] <= LENGTH_M
    assert s["battery_empty_distance_m"] == pytest.approx(s["infeasible_distance_m"])


def test_feasible_mission_soc_never_below_soc_min():
    v = _bev()
    for p_ch in (150e3, 300e3):
        res = simulate_mission(v, _two_leg_cycle(charger_power_w=p_ch, service_time_s=60.0),
                               soc_initial=0.2)
        assert res.summary["feasible"]
        assert res.trace["soc"].min() >= v.drive.pack.soc_min - 1e-9
        assert res.summary["soc_min"] >= v.drive.pack.soc_min - 1e-9


def test_feasible_mission_on_vecto_cycle_soc_window():
    v = _bev()
    cyc = vecto_cycle("RegionalDelivery")
    res = simulate_mission(v, cyc, soc_initial=0.5)
    assert res.summary["feasible"]
    assert res.trace["soc"].min() >= v.drive.pack.soc_min - 1e-9
    assert res.trace["soc"].max() <= v.drive.pack.soc_max + 1e-9


# ------------------------------------------------------------------ mass (Eq. 4)
def test_unloading_half_the_payload_lowers_next_leg_energy():
    v = preset("conventional-40t-vecto")
    half = v.chassis.payload_kg / 2
    full = simulate_mission(v, _two_leg_cycle(service_time_s=600.0))
    unl = simulate_mission(v, _two_leg_cycle(service_time_s=600.0, mass_delta_kg=-half))
    # the first leg is the same, the second one lighter
    assert unl.legs[0].summary["fuel_kg"] == pytest.approx(full.legs[0].summary["fuel_kg"], rel=1e-12)
    assert unl.legs[1].summary["fuel_kg"] < 0.95 * full.legs[1].summary["fuel_kg"]
    assert unl.summary["fuel_kg"] < full.summary["fuel_kg"]
    # the mass column shows it
    tr = unl.trace
    assert np.allclose(tr.loc[tr["leg"] == 0, "mass_kg"], v.mass_kg)
    assert np.allclose(tr.loc[tr["leg"] == 1, "mass_kg"], v.mass_kg - half)
    assert unl.to_dict()["nodes"][0]["mass_kg"] == pytest.approx(v.mass_kg - half)


def test_unloading_more_than_the_payload_is_an_error():
    from vehicle_model.errors import InputError

    v = preset("conventional-40t-vecto")
    with pytest.raises(InputError, match="negative|more freight"):
        simulate_mission(v, _two_leg_cycle(mass_delta_kg=-(v.chassis.payload_kg + 1000.0)))


def test_off_grid_node_mass_delta_counted_once():
    """Regression: a node off the grid belongs to its grid point only (OperatingCycle.slice)."""
    v = _bev()
    cyc = _two_leg_cycle(node_m=LEG1_M + 4.0, mass_delta_kg=-v.chassis.payload_kg)
    res = simulate_mission(v, cyc, soc_initial=0.9)
    assert res.to_dict()["nodes"][0]["mass_kg"] == pytest.approx(v.mass_kg - v.chassis.payload_kg)


# ------------------------------------------------------------------ Eq. (27), Eq. (33)
def test_trip_time_is_road_time_plus_dwell_eq27():
    v = _bev()
    cyc = constant_cycle(speed_mps=20.0, length_m=60_000.0).with_nodes([
        Node(distance_m=20_000.0, service_time_s=600.0, loading_time_s=900.0, mass_delta_kg=-3000.0,
             id="a"),
        Node(distance_m=40_000.0, service_time_s=300.0, charger_power_w=150e3, id="b"),
    ])
    res = simulate_mission(v, cyc, soc_initial=0.5)
    s = res.to_dict()
    dwell = sum(n["dwell_time_s"] for n in s["nodes"])
    road = sum(leg.summary["time_on_road_s"] for leg in res.legs)
    assert s["time_on_road_s"] == pytest.approx(road, rel=1e-12)
    assert s["trip_time_s"] == pytest.approx(road + dwell, rel=1e-12)
    assert s["nodes"][0]["dwell_time_s"] == pytest.approx(900.0)  # max(t_lu, t_s), no charger
    for n in s["nodes"]:
        assert n["dwell_time_s"] == pytest.approx(max(n["charging_time_s"], n["dwell_time_s"]))
        assert n["departure_time_s"] == pytest.approx(n["arrival_time_s"] + n["dwell_time_s"])
    # the trace's clock includes the dwell times
    assert res.trace["time_s"].iloc[-1] == pytest.approx(s["trip_time_s"], rel=1e-9)


def test_mission_soh_includes_charged_energy_eq33():
    v = _bev()
    res = simulate_mission(v, _two_leg_cycle(charger_power_w=150e3, service_time_s=600.0),
                           soc_initial=0.2)
    s = res.to_dict()
    charged_j = sum(n["charging_time_s"] * n["charger_power_kw"] * 1e3 for n in s["nodes"])
    assert charged_j > 0
    assert s["charged_energy_kwh"] == pytest.approx(charged_j / 3.6e6, rel=1e-12)
    pk, cap = v.drive.pack, v.drive.energy_capacity_j
    expected = (s["battery_throughput_kwh"] * 3.6e6 + charged_j) / (2 * pk.cycle_life * cap)
    assert s["soh_loss"] == pytest.approx(expected, rel=1e-12)
    driving_only = s["battery_throughput_kwh"] * 3.6e6 / (2 * pk.cycle_life * cap)
    assert s["soh_loss"] > driving_only


# ------------------------------------------------------------------ Eq. (21), plug-in hybrid
@pytest.mark.parametrize("service_time_s", [300.0, 20_000.0])
def test_plug_in_hybrid_charging_eq21(service_time_s):
    v = preset("hybrid-80t")
    p_ch = 50e3
    cyc = _two_leg_cycle(charger_power_w=p_ch, service_time_s=service_time_s, loading_time_s=120.0,
                         length_m=100_000.0)
    res = simulate_mission(v, cyc, soc_initial=0.5)
    node = res.to_dict()["nodes"][0]
    pk, cap = v.drive.pack, v.drive.energy_capacity_j
    t_full = max(0.0, (pk.soc_max - node["soc_arrival"]) * cap / p_ch)
    expected = min(max(120.0, service_time_s), t_full)                  # Eq. (21)
    assert node["charging_time_s"] == pytest.approx(expected, rel=1e-12)
    assert node["soc_departure"] == pytest.approx(
        min(node["soc_arrival"] + expected * p_ch / cap, pk.soc_max), rel=1e-12)
    assert node["dwell_time_s"] == pytest.approx(max(120.0, service_time_s, expected))
    if service_time_s > t_full:
        assert node["soc_departure"] == pytest.approx(pk.soc_max)
    else:
        assert node["charging_time_s"] == pytest.approx(service_time_s)


def test_charging_time_function_branches():
    kw = {"soc_min": 0.1, "soc_max": 0.9, "capacity_j": 3.6e9, "charger_power_w": 1e5}
    # need governs: (0.1 + 0.3 - 0.2) * 3.6e9 / 1e5 = 7200 s
    assert charging_time_s(0.2, -0.3, service_time_s=600.0, **kw) == pytest.approx(7200.0)
    # full battery caps it: (0.9 - 0.2) * 3.6e4 = 25200 s
    assert charging_time_s(0.2, -1.5, **kw) == pytest.approx(25200.0)
    # service / loading time governs
    assert charging_time_s(0.8, -0.1, loading_time_s=900.0, service_time_s=600.0, **kw) \
        == pytest.approx(900.0)
    # no charger
    assert charging_time_s(0.2, -0.3, **{**kw, "charger_power_w": 0.0}) == 0.0
    # Eq. (21)
    assert charging_time_s(0.2, -0.3, service_time_s=600.0, plug_in_hybrid=True, **kw) \
        == pytest.approx(600.0)
    assert math.isfinite(charging_time_s(0.95, 0.0, **kw))


def test_conventional_truck_never_charges():
    v = preset("conventional-40t-vecto")
    res = simulate_mission(v, _two_leg_cycle(charger_power_w=150e3, service_time_s=600.0))
    node = res.to_dict()["nodes"][0]
    assert node["charging_time_s"] == 0.0
    assert node["dwell_time_s"] == pytest.approx(600.0)
    assert res.summary["charging_time_s"] == 0.0


def test_with_chassis_helper_payload_affects_mass():
    # sanity of the Eq. (4) mass used above
    v = preset("conventional-40t-vecto")
    assert with_chassis(v, payload_kg=0.0).mass_kg == pytest.approx(v.mass_kg - v.chassis.payload_kg)


def test_mission_trace_fuel_is_cumulative_over_the_mission():
    """Regression: the mission trace's fuel_kg runs on across legs (mission._join_traces)."""
    v = preset("conventional-40t-vecto")
    res = simulate_mission(v, _two_leg_cycle(service_time_s=600.0))
    assert res.trace["fuel_kg"].iloc[-1] == pytest.approx(res.summary["fuel_kg"], rel=1e-9)


def test_a_truck_that_stalls_ends_its_mission_and_its_later_legs_are_not_simulated(monkeypatch):
    """N configurations at once, the small packs run empty on the first leg (a BEV stalls there): the
    legs after it are simulated for the others only, and the stalled trucks' summaries are those of
    the first leg alone (what the summary adds up; nothing after the stall leaks in)."""
    from vehicle_model import mission
    from vehicle_model.mission import simulate_mission_columns
    from vehicle_model.variants import with_params

    cyc = constant_cycle(speed_mps=20.0, length_m=LENGTH_M).with_nodes([
        Node(distance_m=LEG1_M, charger_power_w=300e3, service_time_s=600.0, id="a"),
        Node(distance_m=100_000.0, charger_power_w=300e3, service_time_s=600.0, id="b")])
    vs = [with_params(_bev(), {"drive.pack_count": k}) for k in (1, 1, 6, 8)]
    lanes = []
    real = mission.run_batch_raw

    def counting(params, leg, enforce_soc_limits=True):
        lanes.append((leg.name.rsplit("leg", 1)[-1], len(params)))
        return real(params, leg, enforce_soc_limits=enforce_soc_limits)

    monkeypatch.setattr(mission, "run_batch_raw", counting)
    cols = simulate_mission_columns(vs, cyc, soc_initial=0.3)
    stalled = ~cols["feasible"]
    assert stalled.tolist() == [True, True, False, False] and (cols["infeasible_leg"][stalled] == 0).all()
    assert {n for leg, n in lanes if leg != "0"} == {2}            # legs 1 and 2: the two that went on
    leg0 = cyc.slice(0.0, LEG1_M)
    for i in np.flatnonzero(stalled):
        alone = simulate(vs[i], leg0, soc_initial=0.3, speed_initial_mps=cyc.speed_ref_mps[0],
                         trace=False).to_dict()
        for key in ("time_on_road_s", "distance_m", "soc_final", "soc_min", "electric_energy_kwh",
                    "battery_empty_distance_m"):
            assert cols[key][i] == pytest.approx(alone[key], rel=1e-12)
        assert cols["trip_time_s"][i] == pytest.approx(alone["time_on_road_s"], rel=1e-12)
        assert np.isfinite([cols[k][i] for k in ("charging_time_s", "soh_loss", "energy_traction_j")]).all()
        assert cols["nodes"]["offsets"][i + 1] == cols["nodes"]["offsets"][i]    # no node reached
