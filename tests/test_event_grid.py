"""The event-exact grid converges at default settings; the components beyond the report."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vehicle_model import OperatingCycle, load_preset, simulate
from vehicle_model import _step as S
from vehicle_model.cycle import Node
from vehicle_model.errors import InputError
from vehicle_model.grid import STEP_SPEED_MPS, STEP_STRETCH_MAX, event_grid, stretch_step
from vehicle_model.mission import simulate_mission
from vehicle_model.params import report_model
from vehicle_model.road_load import crosswind_drag_area_m2, resistance_force_n

PRESETS = ["conventional-40t-vecto", "conventional-80t", "hybrid-80t", "bev-40t", "bev-80t"]
KEYS = ("fuel_l_per_100km", "electric_energy_kwh_per_km", "time_on_road_s")


def _worst(a, b):
    return max(abs(a[k] - b[k]) / b[k] for k in KEYS if b.get(k))


def stop_and_go_cycle(step_m=None):
    """A delivery round: stops every 120-260 m at 30-50 km/h, 2 m dips to 10 km/h before
    some stops, a 4 % ramp; VECTO rows (the target holds until the next row)."""
    rows = ["<s>,<v>,<grad>,<stop>", "0,0,0,5"]
    s = 0.0
    rng = np.random.default_rng(3)
    for i in range(25):
        v = 30 + 20 * (i % 2)
        gap = float(rng.integers(120, 260))
        rows.append(f"{s + 1:.0f},{v},{4 if i % 5 == 2 else 0},0")
        if i % 3 == 0:
            rows.append(f"{s + gap / 2:.0f},10,0,0")          # a 2 m dip
            rows.append(f"{s + gap / 2 + 2:.0f},{v},0,0")
        s += gap
        rows.append(f"{s:.0f},0,0,{20 + i}")
    return "\n".join(rows) + "\n"


@pytest.mark.parametrize("name", PRESETS)
def test_stop_and_go_with_dips_converges_at_default_step(tmp_path, name):
    p = tmp_path / "stopgo.vdri"
    p.write_text(stop_and_go_cycle())
    v = load_preset(name)
    a = simulate(v, OperatingCycle.from_vdri(p), trace=False).summary
    b = simulate(v, OperatingCycle.from_vdri(p, step_m=0.5), trace=False).summary
    assert _worst(a, b) < 0.005
    # every dip is driven: the reference speed is 10 km/h on each 2 m dip
    c = OperatingCycle.from_vdri(p)
    dips = [float(r.split(",")[0]) for r in stop_and_go_cycle().split()[1:] if r.split(",")[1] == "10"]
    for d in dips:
        k = int(np.argmin(np.abs(c.distance_m - d)))
        assert c.distance_m[k] == d and c.speed_ref_mps[k] == pytest.approx(10 / 3.6)


@pytest.mark.parametrize("cycle", ["UrbanDelivery", "Urban", "Suburban"])
@pytest.mark.parametrize("name", ["conventional-80t", "hybrid-80t", "bev-80t"])
def test_urban_vecto_cycles_converge_at_default_step(cycle, name):
    """Default grid within 0.5 % of a 0.5 m grid (fuel, kWh/km, time on road)."""
    v = load_preset(name)
    a = simulate(v, OperatingCycle.from_resource(cycle), trace=False).summary
    b = simulate(v, OperatingCycle.from_resource(cycle, step_m=0.5), trace=False).summary
    assert _worst(a, b) < 0.005


def test_stretch_step_closed_form():
    """``step`` up to 60 km/h, then ``step v / 60 km/h`` (0.6 s at 10 m), at most 1.5 steps."""
    v = np.array([0.0, 5.0, STEP_SPEED_MPS, 20.0, 25.0, 40.0, np.nan])
    got = stretch_step(10.0, v)
    want = [10.0, 10.0, 10.0, 10.0 * 20.0 / STEP_SPEED_MPS, 15.0, 15.0, 10.0]
    assert got == pytest.approx(want, rel=1e-15)
    assert stretch_step(0.5, 40.0) == pytest.approx(0.5 * STEP_STRETCH_MAX)


def test_event_grid_stretches_fast_stretches_only():
    """A 1 km stretch at 30 km/h, then 1 km at 80 km/h: equal segments <= 10 m, then <= 13.3 m;
    the event at 1000 m stays a point; without target speeds, <= 10 m everywhere."""
    speed = lambda x: np.where(np.asarray(x) < 1000.0, 30 / 3.6, 80 / 3.6)  # noqa: E731
    g = event_grid(2000.0, 10.0, [1000.0], "t", speed_at=speed)
    assert 1000.0 in g and g[0] == 0.0 and g[-1] == 2000.0
    ds = np.diff(g)
    slow, fast = ds[g[:-1] < 1000.0], ds[g[:-1] >= 1000.0]
    assert slow.max() <= 10.0 + 1e-9 and slow.size == 100
    limit = 10.0 * (80 / 3.6) / STEP_SPEED_MPS
    assert fast.max() <= limit + 1e-9 and fast.size == int(np.ceil(1000.0 / limit))
    assert np.diff(event_grid(2000.0, 10.0, [1000.0], "t")).max() <= 10.0 + 1e-9


@pytest.mark.parametrize("cycle", ["LongHaul", "RegionalDelivery", "Interurban", "Coach",
                                   "Construction", "HeavyUrban"])
def test_other_vecto_cycles_converge_at_default_step(cycle):
    """The VECTO cycles beside the urban ones (the default grid stretches above 60 km/h):
    within 0.5 % of a grid whose segments are all <= 0.5 m (fuel, kWh/km, time on road),
    every preset."""
    a = OperatingCycle.from_resource(cycle)
    b = OperatingCycle.from_resource(cycle, step_m=0.5 / STEP_STRETCH_MAX)
    assert np.diff(b.distance_m).max() <= 0.5 + 1e-9
    # the default grid stretches where the target is above 60 km/h (HeavyUrban: 62.9 km/h on
    # short stretches only, so its longest segment is 10 m)
    assert a.step_m <= 10.0 * STEP_STRETCH_MAX + 1e-9
    if a.speed_ref_mps.max() > 70 / 3.6:
        assert a.step_m > 10.0
    for name in PRESETS:
        v = load_preset(name)
        assert _worst(simulate(v, a, trace=False).summary,
                      simulate(v, b, trace=False).summary) < 0.005, name


@pytest.mark.parametrize("p_lo, p_hi", [(0.0, 40e3), (5e3, 18e3), (20e3, 60e3), (0.0, 10e3)])
def test_fuel_floor_is_integrated_exactly_within_a_segment(p_lo, p_hi):
    """Mean over time of max(P(t), P_min) for P linear in time, against quadrature."""
    p_min = 15.6e3
    t = np.linspace(0.0, 1.0, 200001)
    exact = np.trapezoid(np.maximum(p_lo + (p_hi - p_lo) * t, p_min), t)
    got = S.engine_fuel_power(0.5 * (p_lo + p_hi), 0.5 * (p_hi - p_lo), p_min)
    assert got == pytest.approx(exact, rel=1e-8)


def test_hybrid_threshold_is_never_below_minimum_power_and_threshold_charging_charges():
    v = load_preset("hybrid-80t")
    from vehicle_model import kernel as K
    from vehicle_model.simulate import pack_parameters

    p = pack_parameters(v)
    assert p[K.P_ICE_PTH] >= v.engine.power_min_w
    # at SoC_min on a flat light cruise the engine is needed, runs at >= P_th and charges
    # about 8 kW at the wheels: below P_ice,th, so the engine runs at P_th, the rest charges
    f_road = resistance_force_n(v.mass_kg, 20.0, 0.0, v.chassis)
    grade = -(f_road - 8e3 / 20.0) / (v.mass_kg * 9.81)
    cyc = OperatingCycle.from_arrays(np.arange(0, 20001, 10.0), np.full(2001, 20.0),
                                     np.full(2001, grade), step_m=None, anticipate=False)
    s = simulate(v, cyc, soc_initial=v.drive.pack.soc_min, speed_initial_mps=20.0).summary
    assert s["ice_charging_kwh"] > 0.1
    assert s["ice_below_threshold_s"] == 0.0


def test_bev_auxiliaries_from_the_battery_closed_form():
    """Constant speed: P_bat = X + beta X^2 with X = P_em (1 + kappa) + P_aux (Eqs. 13-14, 28)."""
    base = load_preset("bev-40t")
    aux = 3000.0
    v = replace(base, chassis=replace(base.chassis, auxiliary_power_w=aux))
    speed, length = 20.0, 10_000.0
    n = int(length / 10) + 1
    cyc = OperatingCycle.from_arrays(np.arange(n) * 10.0, np.full(n, speed), np.zeros(n),
                                     step_m=None, anticipate=False)
    s = simulate(v, cyc, speed_initial_mps=speed).to_dict()
    d = v.drive
    m = d.machine
    pw = resistance_force_n(v.mass_kg, speed, 0.0, v.chassis) * speed
    x = pw / m.transmission_efficiency * (1 + m.loss_factor) + aux
    beta = d.pack.resistance_ohm / (d.pack_count * d.pack.voltage_v**2)
    e = (x + beta * x * x) * length / speed
    assert s["electric_energy_kwh"] * 3.6e6 == pytest.approx(e, rel=1e-9)
    assert s["energy_breakdown_j"]["auxiliary"] == pytest.approx(aux * length / speed, rel=1e-12)


def test_bev_auxiliaries_at_standstill_are_drawn_and_charged():
    base = load_preset("bev-40t")
    aux = 5000.0
    v = replace(base, chassis=replace(base.chassis, auxiliary_power_standstill_w=aux))
    cyc0 = OperatingCycle.from_resource("RegionalDelivery")
    stop = Node(distance_m=50_000.0, service_time_s=1800.0, id="depot")
    cyc = cyc0.with_nodes(tuple(cyc0.nodes) + (stop,))
    a = simulate_mission(base, cyc, trace=False).to_dict()
    b = simulate_mission(v, cyc, trace=False).to_dict()
    cap = v.drive.energy_capacity_j
    dwell = sum(nd["dwell_time_s"] for nd in b["nodes"])
    assert b["standstill_auxiliary_kwh"] == pytest.approx(aux * dwell / 3.6e6, rel=1e-12)
    for nd in b["nodes"]:               # no charger: the packs drive them for the whole dwell
        assert nd["soc_arrival"] - nd["soc_departure"] == pytest.approx(
            aux * nd["dwell_time_s"] / cap, rel=1e-9, abs=1e-15)
    assert a["soc_final"] > b["soc_final"]
    # with a charger at the stop the charger powers them: its net power charges
    charged = cyc0.with_nodes(tuple(cyc0.nodes) + (replace(stop, charger_power_w=100e3),))
    c = simulate_mission(v, charged, trace=False).to_dict()
    row = [nd for nd in c["nodes"] if nd["id"] == "depot"][0]
    assert row["charger_power_kw"] == pytest.approx(95.0)


def test_crosswind_drag_area_and_its_energy():
    """VECTO's CdA(v) falls with speed towards CdA(0); the kernel's aero work at constant
    speed is 0.5 rho CdA(v) v^2 s within the fit's 0.1 %."""
    v = load_preset("conventional-40t-vecto")
    c = v.chassis
    cda0 = c.drag_coefficient * c.frontal_area_m2
    speeds = np.array([30.0, 60.0, 80.0, 100.0, 130.0]) / 3.6
    cda = crosswind_drag_area_m2(cda0, c.crosswind_coefficients, c.vehicle_height_m, speeds)
    assert cda[0] == cda[1] and (np.diff(cda[1:]) < 0).all() and (cda > cda0).all()
    none = crosswind_drag_area_m2(cda0, (0.0, 0.0, 0.0), c.vehicle_height_m, speeds)
    assert (cda > none).all() and (none > cda0).all()        # yaw and the wind's own speed
    for speed, area in zip(speeds[1:4], cda[1:4], strict=True):
        cyc = OperatingCycle.from_arrays([0.0, 5000.0], [speed, speed], [0.0, 0.0], step_m=10.0,
                                         anticipate=False)
        s = simulate(v, cyc, speed_initial_mps=speed, trace=False).to_dict()
        aero = s["energy_breakdown_j"]["aero"]
        assert aero == pytest.approx(0.5 * c.air_density_kgpm3 * area * speed**2 * 5000.0, rel=1e-3)


def test_engine_drag_takes_braking_off_the_friction_brake():
    v = load_preset("conventional-40t-vecto")
    cyc = OperatingCycle.from_resource("RegionalDelivery")
    with_drag = simulate(v, cyc, trace=False).to_dict()["energy_breakdown_j"]
    v0 = replace(v, engine=replace(v.engine, drag_force_n=0.0))
    no_drag = simulate(v0, cyc, trace=False).to_dict()["energy_breakdown_j"]
    assert with_drag["engine_drag"] > 1e6 and no_drag["engine_drag"] < 1.0
    assert with_drag["friction_brake"] < no_drag["friction_brake"]


def test_report_presets_have_no_component_beyond_the_report():
    for name in ("conventional-80t", "bev-80t", "hybrid-80t"):
        v = load_preset(name)
        assert report_model(v) == v, name


def test_pto_column_is_refused_unless_zero(tmp_path):
    p = tmp_path / "pto.vdri"
    p.write_text("<s>,<v>,<grad>,<stop>,<PTO>\n0,0,0,2,0\n1,40,0,0,0\n500,0,0,3,1\n900,0,0,0,0\n")
    with pytest.raises(InputError, match=r"row 4, column <PTO>: power take-off"):
        OperatingCycle.from_vdri(p)
    p.write_text("<s>,<v>,<grad>,<stop>,<PTO>\n0,0,0,2,0\n1,40,0,0,0\n500,0,0,3,0\n900,0,0,0,0\n")
    assert len(OperatingCycle.from_vdri(p).nodes) == 2
