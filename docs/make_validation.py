"""Print the validation tables of docs/validation.md (run from the repository root).

``python docs/make_validation.py``: the presets on the VECTO cycles, and the
conventional-40t-vecto truck beside VECTO's own declaration result for the
same truck and payload (vehicle_model/data/vecto/generic_Class5_Tractor_DECL.vsum.csv).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vehicle_model import OperatingCycle, load_preset, simulate  # noqa: E402

VECTO = ROOT / "vehicle_model" / "data" / "vecto"
PRESETS = ["conventional-40t-vecto", "conventional-80t", "hybrid-80t", "bev-40t", "bev-80t"]
CYCLES = ["LongHaul", "RegionalDelivery", "UrbanDelivery"]


def vecto_row(cycle="LongHaul.vdri", loading="19300.0000"):
    with (VECTO / "generic_Class5_Tractor_DECL.vsum.csv").open(encoding="utf-8-sig") as fh:
        for row in csv.DictReader(fh):
            if row["Cycle [-]"] == cycle and row["Loading [kg]"] == loading:
                return row
    raise KeyError(cycle)


def main():
    cycles = {c: OperatingCycle.from_vdri(VECTO / f"{c}.vdri") for c in CYCLES}
    print("## Presets on the VECTO mission cycles (10 m grid, SoC window enforced, start at SoC_max)\n")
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
    r = vecto_row()
    v = load_preset("conventional-40t-vecto")
    s = simulate(v, cycles["LongHaul"], trace=False).summary
    e = {k: x / 3.6e6 for k, x in s["energy_breakdown_j"].items()}
    print("## conventional-40t-vecto on LongHaul beside VECTO 3.3 (generic Class-5 tractor, 19.3 t)\n")
    print("| figure | this model | VECTO |")
    print("|---|---|---|")
    print(f"| fuel [L/100 km] | {s['fuel_l_per_100km']:.2f} | {float(r['FC-Final [l/100km]']):.2f} |")
    print(f"| time [s] | {s['time_on_road_s']:.0f} | {float(r['time [s]']):.0f} |")
    print(f"| E_air [kWh] | {e['aero']:.2f} | {float(r['E_air [kWh]']):.2f} |")
    print(f"| E_roll [kWh] | {e['rolling']:.2f} | {float(r['E_roll [kWh]']):.2f} |")
    print(f"| E_grad [kWh] | {e['potential']:.2f} | {float(r['E_grad [kWh]']):.2f} |")
    print(f"| E_brake (friction) [kWh] | {e['friction_brake']:.2f} | {float(r['E_brake [kWh]']):.2f} |")
    print(f"| transmission loss [kWh] | {e['transmission_loss']:.2f} | "
          f"{float(r['E_gbx_axl_loss [kWh]']):.2f} (gearbox + axle) |")
    print(f"| auxiliaries [kWh] | 0 (not in the model) | {float(r['E_aux_sum [kWh]']):.2f} |")
    print(f"| engine work [kWh] | {e['engine']:.2f} | {float(r['E_fcmap_pos [kWh]']):.2f} (E_fcmap_pos) |")
    print(f"| mean engine efficiency | {e['engine'] / e['fuel']:.3f} | "
          f"{float(r['E_fcmap_pos [kWh]']) / (float(r['FC-Final [g/km]']) * 100.185 * 42.7 / 3600):.3f} |")


if __name__ == "__main__":
    main()
