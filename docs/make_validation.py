"""Print the validation tables of docs/validation.md (run from the repository root).

``python docs/make_validation.py [--quick]``: the presets on the VECTO cycles;
the default grid against a grid of segments ≤ 0.5 m on every shipped VECTO cycle and a
stop-and-go cycle (``--quick`` skips it, it takes minutes); the
conventional-40t-vecto truck beside VECTO's own declaration result for the same
truck and payload (vehicle_model/data/vecto/generic_Class5_Tractor_DECL.vsum.csv),
term by term; the sensitivity to the literal reading of Eqs. (7) and (11).
``--sumo`` prints only the grid convergence on every shipped SUMO scenario.
"""

from __future__ import annotations

import csv
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from test_event_grid import stop_and_go_cycle  # noqa: E402

from vehicle_model import OperatingCycle, load_preset, simulate  # noqa: E402
from vehicle_model.cycle import cycle_resources  # noqa: E402
from vehicle_model.engine import fuel_rate_kgps  # noqa: E402
from vehicle_model.grid import STEP_STRETCH_MAX  # noqa: E402
from vehicle_model.params import report_model  # noqa: E402

VECTO = ROOT / "vehicle_model" / "data" / "vecto"
PRESETS = ["conventional-40t-vecto", "conventional-80t", "hybrid-80t", "bev-40t", "bev-80t"]
CYCLES = ["LongHaul", "RegionalDelivery", "UrbanDelivery"]
#: VECTO's diesel density of this result: 291.7726 g/km = 35.0688 L/100 km
DENSITY_KGPL = 0.832
LHV_JPKG = 42.7e6


def vecto_row(cycle="LongHaul.vdri", loading="19300.0000"):
    with (VECTO / "generic_Class5_Tractor_DECL.vsum.csv").open(encoding="utf-8-sig") as fh:
        for row in csv.DictReader(fh):
            if row["Cycle [-]"] == cycle and row["Loading [kg]"] == loading:
                return {k: _number(v) for k, v in row.items()}
    raise KeyError(cycle)


def _number(text):
    try:
        return float(text)
    except ValueError:
        return text


def presets_table(cycles):
    print("## Presets on the VECTO mission cycles (default grid, SoC window enforced, start at "
          "SoC_max)\n")
    print("| preset | cycle | km | h on road | L/100 km | kWh/km | SoC used | SoH loss per trip |"
          " battery empty at km |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in PRESETS:
        v = load_preset(name)
        for c, cyc in cycles.items():
            s = simulate(v, cyc, trace=False).summary
            kwh = s.get("electric_energy_kwh_per_km")
            soc = (s["soc_initial"] - s["soc_final"]) if "soc_final" in s else None
            empty = s.get("battery_empty_distance_m")
            soh = s.get("soh_loss")
            print(f"| {name} | {c} | {s['distance_m'] / 1000:.1f} | {s['time_on_road_s'] / 3600:.2f} | "
                  f"{s['fuel_l_per_100km']:.1f} | {'' if kwh is None else f'{kwh:.3f}'} | "
                  f"{'' if soc is None else f'{100 * soc:.1f} %'} | "
                  f"{'' if soh is None else f'{100 * soh:.4f} %'} | "
                  f"{'' if empty is None else f'{empty / 1000:.1f}'} |")
    print()


def convergence_table():
    print("## Default grid (10 m, event-exact, up to 15 m above 60 km/h) against a ≤ 0.5 m grid\n")
    print("Δ = (default − fine) / fine; fuel L/100 km, battery kWh/km, time on road; the fine "
          f"grid at `step_m` 0.5 / {STEP_STRETCH_MAX:g}, so that no segment is longer than 0.5 m.\n")
    print("| cycle | points (default / ≤ 0.5 m) | preset | fuel Δ | kWh/km Δ | time Δ |")
    print("|---|---|---|---|---|---|")
    tmp = Path(tempfile.mkdtemp()) / "StopAndGo.vdri"
    tmp.write_text(stop_and_go_cycle())
    worst = 0.0
    for name in [*cycle_resources(), "StopAndGo"]:
        def read(step, name=name):
            if name == "StopAndGo":
                return OperatingCycle.from_vdri(tmp, step_m=step)
            return OperatingCycle.from_resource(name, step_m=step)
        a_c, b_c = read(10.0), read(0.5 / STEP_STRETCH_MAX)
        for p in PRESETS:
            v = load_preset(p)
            a = simulate(v, a_c, trace=False).summary
            b = simulate(v, b_c, trace=False).summary
            cells = []
            for k in ("fuel_l_per_100km", "electric_energy_kwh_per_km", "time_on_road_s"):
                if b.get(k):
                    d = 100.0 * (a[k] - b[k]) / b[k]
                    worst = max(worst, abs(d))
                    cells.append(f"{d:+.3f} %")
                else:
                    cells.append("")
            print(f"| {name} | {a_c.n_points} / {b_c.n_points} | {p} | " + " | ".join(cells) + " |")
    print(f"\nLargest |Δ|: {worst:.3f} %.\n")


def sumo_convergence_table():
    """The default grid against a ≤ 0.5 m grid on every truck of every shipped SUMO scenario."""
    import warnings

    from sumo_bridge.resources import main_configuration, shipped_scenarios
    from sumo_bridge.scenario import evaluate_scenario, load_scenario

    print("## SUMO routes: default grid (10 m, event-exact, up to 15 m above 60 km/h) against a "
          "≤ 0.5 m grid\n")
    print("Every truck of every shipped scenario (`--traffic none`, its own vehicle); Δ = (default "
          "− fine) / fine of the mission's fuel [L] or battery energy [kWh] and trip time; the "
          "largest |Δ| over the scenario's trucks.\n")
    print("| scenario | trucks | points (default / ≤ 0.5 m, all trucks) | fuel: largest abs. Δ | "
          "kWh: largest abs. Δ | time: largest abs. Δ |")
    print("|---|---|---|---|---|---|")
    worst = 0.0
    for folder in shipped_scenarios():
        name, cfg = folder.name, main_configuration(folder)
        runs = {}
        fine = 0.5 / STEP_STRETCH_MAX       # no segment longer than 0.5 m
        for step in (10.0, fine):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                scn = load_scenario(configuration_file=cfg, step_m=step)
                runs[step] = {ev.id: ev for ev in evaluate_scenario(scn, trace=False) if ev.ok}
        pts = [sum(ev.case.cycle.n_points for ev in runs[s].values()) for s in (10.0, fine)]
        dmax = {"fuel_l": 0.0, "electric_energy_kwh": 0.0, "trip_time_s": 0.0}
        for tid, a in runs[10.0].items():
            b = runs[fine].get(tid)
            if b is None:
                continue
            for k in dmax:
                va, vb = a.result.summary.get(k), b.result.summary.get(k)
                if vb:
                    dmax[k] = max(dmax[k], abs(100.0 * (va - vb) / vb))
        worst = max(worst, dmax["fuel_l"], dmax["electric_energy_kwh"])
        print(f"| {name} | {len(runs[10.0])} | {pts[0]} / {pts[1]} | {dmax['fuel_l']:.3f} % | "
              f"{dmax['electric_energy_kwh']:.3f} % | {dmax['trip_time_s']:.3f} % |")
    print(f"\nLargest energy |Δ|: {worst:.3f} %.\n")


def vecto_table(cycles):
    r = vecto_row()
    v = load_preset("conventional-40t-vecto")
    s = simulate(v, cycles["LongHaul"], trace=False).to_dict()
    e = {k: x / 3.6e6 for k, x in s["energy_breakdown_j"].items()}
    km = s["distance_m"] / 1000.0
    print("## conventional-40t-vecto on LongHaul beside VECTO 3.3 (generic Class-5 tractor, "
          "19.3 t)\n")
    print(f"Fuel in litres at VECTO's {DENSITY_KGPL} kg/L for both; VECTO's FC-Map = FC-AUXc = "
          f"FC-WHTCc = FC-AAUX = FC-Final = {r['FC-Final [g/km]']:.4f} g/km (no correction "
          "factor acts on this result).\n")
    vs = {"air": r["E_air [kWh]"], "roll": r["E_roll [kWh]"], "grad": r["E_grad [kWh]"],
          "inertia": r["E_inertia [kWh]"], "brake": r["E_brake [kWh]"],
          "trans": r["E_gbx_axl_loss [kWh]"] + r["E_ret_loss [kWh]"], "aux": r["E_aux_sum [kWh]"],
          "drag": -r["E_clutch_neg [kWh]"]}
    ours = {"air": e["aero"], "roll": e["rolling"], "grad": e["potential"], "inertia": e["kinetic"],
            "brake": e["friction_brake"], "trans": e["transmission_loss"], "aux": e["auxiliary"],
            "drag": e["engine_drag"]}
    labels = {"air": "E_air (aero)", "roll": "E_roll", "grad": "E_grad (potential)",
              "inertia": "E_inertia (kinetic)", "brake": "E_brake (friction brake)",
              "trans": "E_gbx_axl_loss + E_ret_loss (transmission, retarder)",
              "aux": "E_aux_sum (auxiliaries)", "drag": "−E_clutch_neg (engine drag)"}
    print("| term [kWh] | this model | VECTO | Δ |")
    print("|---|---|---|---|")
    total_o = total_v = 0.0
    for k in vs:
        total_o += ours[k]
        total_v += vs[k]
        print(f"| {labels[k]} | {ours[k]:.2f} | {vs[k]:.2f} | {ours[k] - vs[k]:+.2f} |")
    print(f"| **sum of the sinks** | {total_o:.2f} | {total_v:.2f} | {total_o - total_v:+.2f} |")
    eng_v = r["E_fcmap_pos [kWh]"]
    print(f"| engine positive work (ours: crank; VECTO: E_fcmap_pos) | {e['engine']:.2f} | "
          f"{eng_v:.2f} | {e['engine'] - eng_v:+.2f} |")
    print(f"| sum of the sinks − engine work (round-off; VECTO: transients, engine inertia) | "
          f"{total_o - e['engine']:+.2f} | {total_v - eng_v:+.2f} | |")
    fuel_o_g = s["fuel_kg"] * 1000.0 / km
    fuel_v_g = r["FC-Final [g/km]"]
    eta_o = e["engine"] / (s["fuel_kg"] * LHV_JPKG / 3.6e6)
    eta_v = eng_v / (fuel_v_g * r["distance [km]"] * LHV_JPKG / 3.6e9)
    print(f"| mean engine efficiency (work / fuel x {LHV_JPKG / 1e6:g} MJ/kg) | {eta_o:.4f} | "
          f"{eta_v:.4f} | {100 * (eta_o / eta_v - 1):+.2f} % |")
    print(f"| fuel [g/km] | {fuel_o_g:.2f} | {fuel_v_g:.2f} | {100 * (fuel_o_g / fuel_v_g - 1):+.2f} % |")
    print(f"| fuel [L/100 km] at {DENSITY_KGPL} kg/L | {fuel_o_g / DENSITY_KGPL / 10:.2f} | "
          f"{r['FC-Final [l/100km]']:.2f} | {100 * (fuel_o_g / fuel_v_g - 1):+.2f} % |")
    print(f"| time [s] | {s['time_on_road_s']:.0f} | {r['time [s]']:.0f} (incl. "
          f"{r['StopTimeShare [%]'] * r['time [s]'] / 100:.0f} s standing) | |")
    w = e["engine"] / eng_v
    print(f"\nFuel ratio = work ratio / efficiency ratio: {w:.4f} / {eta_o / eta_v:.4f} = "
          f"{w / (eta_o / eta_v):.4f} (= {fuel_o_g / fuel_v_g:.4f}).\n")
    rd = vecto_row("RegionalDelivery.vdri", "12900.0000")
    print(f"VECTO's public RegionalDelivery rows are of an older {rd['distance [km]']:.1f} km cycle "
          f"({rd['FC-Final [l/100km]']:.2f} L/100 km at 12.9 t), not the 100 km file shipped here; "
          "no public VECTO figure exists for the shipped UrbanDelivery with this truck.\n")


def literal_table():
    """Engine kept at P_ice,min while braking (literal Eqs. 7 + 11) against fuel cut-off."""
    print("## Sensitivity: the engine at P_ice,min while braking (literal Eqs. 7 and 11)\n")
    print("Extra fuel = fuel flow at P_ice,min x the time of every braking segment "
          "(wheel force < 0), the report's model (report_model), default grid.\n")
    print("| preset | cycle | fuel cut-off L/100 km | engine at P_ice,min L/100 km | Δ |")
    print("|---|---|---|---|---|")
    tmp = Path(tempfile.mkdtemp()) / "StopAndGo.vdri"
    tmp.write_text(stop_and_go_cycle())
    lo = hi = None
    for p in ("conventional-40t-vecto", "conventional-80t"):
        v = report_model(load_preset(p))
        rate = float(fuel_rate_kgps(v.engine, v.engine.power_min_w))
        for name in ("LongHaul", "RegionalDelivery", "Interurban", "Suburban", "UrbanDelivery",
                     "Urban", "HeavyUrban", "StopAndGo"):
            cyc = (OperatingCycle.from_vdri(tmp) if name == "StopAndGo"
                   else OperatingCycle.from_resource(name))
            res = simulate(v, cyc)
            tr = res.trace
            dt = np.diff(tr["time_s"].to_numpy())
            brk = tr["wheel_force_n"].to_numpy()[:-1] < 0
            extra = rate * float(np.sum(dt[brk]))
            base = res.summary["fuel_kg"]
            d = 100 * extra / base
            lo = d if lo is None else min(lo, d)
            hi = d if hi is None else max(hi, d)
            km = res.summary["distance_m"] / 1e5
            dens = v.engine.fuel_density_kgpm3
            print(f"| {p} (report) | {name} | {base / dens * 1000 / km:.2f} | "
                  f"{(base + extra) / dens * 1000 / km:.2f} | {d:+.1f} % |")
    print(f"\nRange: {lo:+.1f} % to {hi:+.1f} %.\n")


def main():
    quick = "--quick" in sys.argv
    if "--sumo" in sys.argv:
        sumo_convergence_table()
        return
    cycles = {c: OperatingCycle.from_resource(c) for c in CYCLES}
    presets_table(cycles)
    vecto_table(cycles)
    literal_table()
    if not quick:
        convergence_table()


if __name__ == "__main__":
    main()
