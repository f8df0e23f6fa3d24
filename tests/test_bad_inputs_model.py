"""Every bad input to the model layer is one InputError naming the file and the element (issue 10).

One case per entry of the reliability catalogue (../shared/reviews/2026-12-15-reliability.md)
that the model layer owns; the inputs are generated in tmp_path. Plus the grid-length
property (a cycle is exactly as long as its route, for any step), the memory guard,
the named cycle resources and a few CLI-level checks (exit 2, one stderr line).
"""

from __future__ import annotations

import math
import pickle
import tomllib

import numpy as np
import pytest
import tomli_w

from sumo_bridge.cli import main
from tests.helpers import VECTO
from vehicle_model import InputError, OperatingCycle, load_preset, load_vehicle, simulate
from vehicle_model import grid as grid_mod
from vehicle_model.battery import ServiceLife
from vehicle_model.cycle import cycle_resources
from vehicle_model.errors import FieldError
from vehicle_model.grid import uniform_grid
from vehicle_model.vehicle_io import preset_path

H = "distance_m,speed_ref_mps,grade\n"


def _good(grade="0.01"):
    """The catalogue's good.csv: 0..5000 m every 100 m, 20 m/s, v = 0 at 0 m."""
    return H + "\n".join(["0,0," + grade] + [f"{d},20,{grade}" for d in range(100, 5001, 100)]) + "\n"


CSV_CASES = {
    # id: (file content, substrings the message must contain besides the file name)
    "C14-grade-100%": (H + "0,0,-1\n5000,20,-1\n",
                       ["row 2, column grade", "-1 (-100 %) is steeper than +-50 %"]),
    "C14b-grade-51%": (H + "0,0,0\n100,20,-0.51\n5000,20,0\n", ["row 3, column grade", "steeper than +-50 %"]),
    "C15-grade+1000%": (H + "0,0,10\n5000,20,10\n", ["row 2, column grade", "steeper than +-50 %"]),
    "C16-grade-1e300": (H + "0,0,0\n100,20,1e300\n5000,20,0\n", ["row 3, column grade", "+-50 %"]),
    "C17-elevation-5m-per-m": ("distance_m,speed_ref_mps,elevation_m\n0,0,0\n1,20,5\n5000,20,6\n",
                               ["rows 2-3, column elevation_m", "steeper than +-100 %"]),
    "C17b-grade0-elevation5pct": (
        "distance_m,speed_ref_mps,grade,elevation_m\n"
        + "\n".join(f"{d},{0 if d == 0 else 20},0,{d * 0.05:.2f}" for d in range(0, 5001, 100)) + "\n",
        ["row 3: the grade and elevation_m columns disagree", "drop grade", "drop elevation_m"]),
    "C18-empty": ("", ["empty cycle file"]),
    "C19-header-only": (H, ["needs at least 2 rows, got 0"]),
    "C20-one-row": (H + "0,20,0\n", ["needs at least 2 rows, got 1"]),
    "C27-comma-decimal": (H + "0,0,0,01\n5000,20,0,01\n", ["row 2: 4 fields, the header has 3", "decimal"]),
    "C28-speed-1e12": (H + "0,0,0\n100,1e12,0\n5000,20,0\n",
                       ["row 3, column speed_ref_mps", "not a plausible target speed"]),
    "C32-tiny-route-1e-9": (H + "0,0,0\n1e-9,20,0\n", ["shorter than 1e-06 m"]),
    "C40-zero-speed-run": (H + "0,0,0\n100,0,0\n200,0,0\n5000,20,0\n",
                           ["rows 2-3, column speed_ref_mps", "0 on consecutive rows"]),
    "C41-limit-zero": ("distance_m,speed_ref_mps,grade,speed_limit_mps\n0,0,0,20\n100,20,0,0\n5000,20,0,20\n",
                       ["row 3, column speed_limit_mps", "must be > 0"]),
    "C42-limit-negative": ("distance_m,speed_ref_mps,grade,speed_limit_mps\n0,0,0,20\n5000,20,0,-3\n",
                           ["row 3, column speed_limit_mps", "must be > 0"]),
    "C44-stop-negative": ("distance_m,speed_ref_mps,grade,stop_s\n0,0,0,0\n1000,0,0,-10\n5000,20,0,0\n",
                          ["row 3, column stop_s", "negative stop time"]),
    "C45-stop-nan": ("distance_m,speed_ref_mps,grade,stop_s\n0,0,0,0\n1000,0,0,nan\n5000,20,0,0\n",
                     ["row 3, column stop_s", "not a finite number"]),
    "C46-stop-inf": ("distance_m,speed_ref_mps,grade,stop_s\n0,0,0,0\n1000,0,0,inf\n5000,20,0,0\n",
                     ["row 3, column stop_s", "not a finite number"]),
    "C47-ragged-row": (H + "0,0,0\n100,20\n5000,20,0\n", ["row 3: 2 fields, the header has 3"]),
    "C48-duplicate-header": ("distance_m,speed_ref_mps,grade,grade\n0,0,0,0.05\n5000,20,0,0.05\n",
                             ["column 'grade' appears twice"]),
    "C52-hex-number": (H + "0,0,0\n100,0x14,0\n5000,20,0\n", ["row 3, column speed_ref_mps: not a number"]),
    "C53-underscore-number": (H + "0,0,0\n100,2_0,0\n5000,20,0\n",
                              ["row 3, column speed_ref_mps: not a number: '2_0'"]),
    "C05-nan-speed": (H + "0,0,0\n100,nan,0\n5000,20,0\n", ["row 3, column speed_ref_mps: not a finite"]),
    "C07-inf-distance": (H + "0,0,0\ninf,20,0\n", ["row 3, column distance_m: not a finite"]),
    "C-overflow-1e400": (H + "0,0,0\n100,20,1e400\n", ["row 3, column grade: not a finite"]),
    "C09-not-increasing": (H + "0,0,0\n200,20,0\n100,20,0\n", ["row 4, column distance_m", "not increasing"]),
    "C-missing-grade-and-elevation": ("distance_m,speed_ref_mps\n0,0\n100,20\n", ["missing column(s) grade"]),
}

BINARY_CASES = {
    "C24-utf16-bom": (_good().encode("utf-16"), "UTF-16 byte-order mark"),
    "C33-binary": (bytes([0xAA, 0x17, 0xFE]) * 100, "byte 0xaa on line 1"),
    "C34-nul-byte": (_good().replace("20,", "20\x00,", 1).encode(), "NUL byte"),
    "C35-latin1": (("# caf\u00e9\n" + _good()).encode("latin-1"), "byte 0xe9 on line 1"),
}

VDRI = "<s>,<v>,<grad>,<stop>\n"
VDRI_CASES = {
    "V04-short-row": (VDRI + "0,0,0,2\n1,60,0\n5000,0,0,0\n", ["row 3: 3 fields, the header has 4"]),
    "V05-header-only": (VDRI, ["needs at least 2 rows, got 0"]),
    "V06-one-row": (VDRI + "0,60,0,0\n", ["needs at least 2 rows, got 1"]),
    "V08-nan": (VDRI + "0,0,0,2\n1,nan,0,0\n5000,0,0,0\n", ["row 3, column <v>: not a finite number"]),
    "V09-stop-negative": (VDRI + "0,0,0,2\n1,60,0,0\n2000,60,0,-50\n5000,0,0,0\n",
                          ["row 4, column <stop>", "negative stop time"]),
    "V10-not-increasing": (VDRI + "0,0,0,2\n10,50,0,0\n5,50,0,0\n", ["row 4, column <s>", "not increasing"]),
    "V12-grad-1000%": (VDRI + "0,0,0,2\n1,60,1000,0\n5000,0,0,0\n",
                       ["row 3, column <grad>", "1000 % is steeper than +-50 %"]),
    "V12b-grad-60%": (VDRI + "0,0,0,2\n1,60,-60,0\n5000,0,0,0\n", ["row 3, column <grad>", "-60 % is steeper"]),
    "V13-s-1e11": (VDRI + "0,0,0,2\n1,60,0,0\n1e11,0,0,0\n", ["grid points", "MAX_GRID_POINTS"]),
    "V14-negative-v": (VDRI + "0,0,0,2\n1,-60,0,0\n5000,0,0,0\n", ["row 3, column <v>", "negative"]),
    "V-speed-1000kmh": (VDRI + "0,0,0,2\n1,1000,0,0\n5000,0,0,0\n",
                        ["row 3, column <v>: 1000 km/h is not a plausible"]),
    "V-extra-field": (VDRI + "0,0,0,2\n1,60,0,0,7\n5000,0,0,0\n", ["row 3: 5 fields, the header has 4"]),
}


def _raises(path, reader, parts, **kw):
    with pytest.raises(InputError) as exc:
        reader(path, **kw)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: "), msg
    for part in parts:
        assert part in msg, msg
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize("case", list(BINARY_CASES))
@pytest.mark.parametrize("suffix", [".csv", ".vdri"])
def test_non_utf8_cycle_files(tmp_path, case, suffix):
    data, part = BINARY_CASES[case]
    p = tmp_path / f"bad{suffix}"
    p.write_bytes(data)
    _raises(p, OperatingCycle.from_file, ["not a UTF-8 text file", part])


CYCLE_CASES = {**{k: (".csv", *v) for k, v in CSV_CASES.items()},
               **{k: (".vdri", *v) for k, v in VDRI_CASES.items()}}


@pytest.mark.parametrize("case", list(CYCLE_CASES))
def test_bad_cycle_file(tmp_path, case):
    suffix, text, parts = CYCLE_CASES[case]
    p = tmp_path / f"bad{suffix}"
    p.write_text(text)
    _raises(p, OperatingCycle.from_file, parts)


def test_bom_crlf_blanks_and_comments_are_accepted(tmp_path):
    """C23 (UTF-8 BOM), C50 (blanks), C51 (CRLF); the row numbers count every line."""
    ref = tmp_path / "ref.csv"
    ref.write_text(_good())
    p = tmp_path / "bom.csv"
    text = "# a comment\r\n" + _good().replace(",", " , ").replace("\n", "\r\n")
    p.write_bytes(text.encode("utf-8-sig"))
    a, b = OperatingCycle.from_file(ref), OperatingCycle.from_file(p)
    assert np.array_equal(a.speed_ref_mps, b.speed_ref_mps) and np.array_equal(a.grade, b.grade)
    bad = tmp_path / "bad.csv"
    bad.write_text("# comment\n\n" + H + "0,0,0\n100,x,0\n")
    _raises(bad, OperatingCycle.from_csv, ["row 5, column speed_ref_mps: not a number: 'x'"])


@pytest.mark.parametrize("suffix, what", [(".csv", "cycle file"), (".vdri", "VECTO cycle")])
def test_directory_and_missing_cycle_file(tmp_path, suffix, what):
    d = tmp_path / f"adir{suffix}"
    d.mkdir()
    _raises(d, OperatingCycle.from_file, [f"cannot read {what} (Is a directory)"])
    _raises(tmp_path / f"nope{suffix}", OperatingCycle.from_file, [f"cannot read {what} (No such file"])


@pytest.mark.parametrize("step", [0, -10, math.nan, math.inf, -math.inf, "10", True])
def test_bad_step_names_the_option(tmp_path, step):
    """N14-N16, N18, N19: every constructor refuses the step with the option's name."""
    csv = tmp_path / "good.csv"
    csv.write_text(_good())
    vdri = tmp_path / "good.vdri"
    vdri.write_text(VDRI + "0,0,0,2\n1,60,0,0\n5000,0,0,0\n")
    for path in (csv, vdri):
        _raises(path, OperatingCycle.from_file, ["step_m (--step) must be"], step_m=step)
    with pytest.raises(InputError, match=r"step_m \(--step\)"):
        OperatingCycle.from_arrays([0, 100], [0, 10], [0, 0], step_m=step)


def test_csv_speed_limit_caps_the_reference_speed(tmp_path):
    """C43: the limit caps v_ref (as in SUMO cycles, where v_ref = min(limit, curve speed))."""
    rows = "\n".join(f"{d},{0 if d == 0 else 20},0.01,5" for d in range(0, 5001, 100))
    p = tmp_path / "lim.csv"
    p.write_text("distance_m,speed_ref_mps,grade,speed_limit_mps\n" + rows + "\n")
    c = OperatingCycle.from_csv(p)
    assert c.speed_ref_mps.max() == pytest.approx(5.0)
    assert (c.speed_ref_mps <= c.speed_limit_mps + 1e-12).all()
    s = simulate(load_preset("bev-40t"), c).summary
    assert s["mean_speed_kmh"] < 18.0


def test_csv_grade_or_elevation(tmp_path):
    """C17b: consistent columns are accepted (the grade drives the model); either one alone works."""
    d = np.arange(0, 5001, 100)
    v = np.where(d == 0, 0, 20)
    z = 100.0 + 0.02 * d / math.sqrt(1 + 0.02**2)
    both = tmp_path / "both.csv"
    both.write_text("distance_m,speed_ref_mps,grade,elevation_m\n"
                    + "\n".join(f"{a},{b},0.02,{c:.3f}" for a, b, c in zip(d, v, z, strict=True)) + "\n")
    elev = tmp_path / "elev.csv"
    elev.write_text("distance_m,speed_ref_mps,elevation_m\n"
                    + "\n".join(f"{a},{b},{c:.6f}" for a, b, c in zip(d, v, z, strict=True)) + "\n")
    cb, ce = OperatingCycle.from_csv(both), OperatingCycle.from_csv(elev)
    assert np.allclose(cb.grade, 0.02, rtol=0, atol=1e-12)
    assert cb.elevation_m[0] == pytest.approx(100.0) and cb.elevation_m[-1] == pytest.approx(z[-1], abs=1e-3)
    assert np.allclose(ce.grade, 0.02, atol=1e-5)


# --------------------------------------------------------------------------- grid length
LENGTHS = [1e-3, 1.0, 5.0, 10.0, 5000.0, 12345.678, 100185.0]
STEPS = [0.7, 1.0, 3.0, 10.0, 33.3, 3000.0, 1e9]


@pytest.mark.parametrize("length", LENGTHS)
def test_grid_ends_at_the_route_end(length):
    """N17, N43, C22, V07, P9: the grid never extends the route, for any step."""
    for step in STEPS:
        g, h = uniform_grid(length, step, "t")
        assert g[0] == 0.0 and g.size >= 2
        assert g[-1] == pytest.approx(length, rel=1e-12, abs=0)
        assert h <= step and np.allclose(np.diff(g), h, rtol=1e-9, atol=0)
        whole = length / step
        if abs(whole - round(whole)) < 1e-12 and round(whole) >= 1:
            # a whole number of steps keeps the requested step, as before (bit-identical grids)
            assert h == step and np.array_equal(g, np.arange(g.size) * step)
        else:
            assert g.size == math.ceil(length / step) + 1


def test_simulated_distance_equals_the_route_length(tmp_path):
    v = load_preset("bev-40t")
    cycles = [OperatingCycle.from_arrays([0, L], [0, 10], [0, 0], step_m=s)
              for L in (1e-3, 1.0, 10.0, 5000.0, 12345.678) for s in (1.0, 3.0, 10.0, 3000.0, 1e9)
              if L / s < 2e4]
    csv = tmp_path / "good.csv"
    csv.write_text(_good())
    cycles += [OperatingCycle.from_csv(csv, step_m=s) for s in (3000.0, 1e9, 7.0)]
    short = tmp_path / "short.csv"
    short.write_text(H + "0,0,0\n5,20,0\n")
    cycles.append(OperatingCycle.from_csv(short))              # C22: 5 m at the default 10 m
    one = tmp_path / "one_m.vdri"
    one.write_text(VDRI + "0,0,0,1\n1,60,0,0\n")
    cycles.append(OperatingCycle.from_vdri(one))                # V07: 1 m at the default 10 m
    for c in cycles:
        route = c.length_m
        s = simulate(v, c).summary
        assert s["route_length_m"] == route
        assert s["distance_m"] == pytest.approx(route, rel=1e-12)
    assert cycles[-2].length_m == 5.0 and cycles[-1].length_m == 1.0
    assert [c.length_m for c in cycles[-5:-2]] == [5000.0, 5000.0, 5000.0]
    # N17: --step 1e9 keeps every row of the file (event-exact grid: the rows are grid points, plus the
    # driver's corners and the ramp subdivisions; no uniform points at a step of 1e9 m)
    rows = np.arange(0.0, 5001.0, 100.0)
    assert np.isin(rows, cycles[-4].distance_m).all()
    assert cycles[-4].n_points < 2 * len(rows)


def test_shipped_vdri_lengths_are_the_file_lengths():
    for name in cycle_resources():
        text = (VECTO / f"{name}.vdri").read_text(encoding="utf-8-sig").split()
        s = [float(r.split(",")[0]) for r in text[1:]]
        assert OperatingCycle.from_resource(name).length_m == pytest.approx(s[-1] - s[0], rel=1e-12)


def test_coarse_step_keeps_a_point_between_standstills(tmp_path):
    """N44: a step longer than the distance between two standstills still drives: the
    midpoint between them is a grid point (event-exact grid), with a positive target."""
    p = tmp_path / "g.vdri"
    p.write_text(VDRI + "0,0,0,2\n1,60,0,0\n5000,0,0,0\n")
    c = OperatingCycle.from_vdri(p, step_m=7000)
    # 0, the corner where 60 km/h is reached at 0.5 m/s^2, the midpoint, where braking starts, end are
    # grid points (the ramps between them are subdivided too: cycle_grid.RAMP_SUBDIVISIONS)
    x = (60 / 3.6) ** 2 / (2 * 0.5)
    events = np.array([0.0, x, 2500.0, 5000.0 - x, 5000.0])
    idx = [int(np.argmin(np.abs(c.distance_m - e))) for e in events]
    np.testing.assert_allclose(c.distance_m[idx], events, rtol=1e-12)
    np.testing.assert_allclose(c.speed_ref_mps[idx], [0.0, 60 / 3.6, 60 / 3.6, 60 / 3.6, 0.0], rtol=1e-12)
    assert c.speed_ref_mps[1:-1].min() > 0                    # it drives between the standstills


def test_memory_guard(tmp_path, monkeypatch):
    """R01, C30, C31, V13: the grid size is refused before anything is allocated."""
    long = tmp_path / "long2000.csv"
    long.write_text(H + "0,0,0\n2000000,20,0\n")
    msg = _raises(long, OperatingCycle.from_csv, ["2e+09 grid points", "MAX_GRID_POINTS", "use --step 0.21"],
                  step_m=0.001)
    assert "GB" in msg
    for dist in ("1e12", "1e15"):
        p = tmp_path / f"huge{dist}.csv"
        p.write_text(H + f"0,0,0\n{dist},20,0\n")
        _raises(p, OperatingCycle.from_csv, ["grid points"])
    # the module constant is the limit
    monkeypatch.setattr(grid_mod, "MAX_GRID_POINTS", 100)
    good = tmp_path / "good.csv"
    good.write_text(_good())
    # (5 km; above 60 km/h its segments stretch, grid.stretch_step: 452 points, not 501)
    _raises(good, OperatingCycle.from_csv, ["452 grid points"])
    assert OperatingCycle.from_csv(good, step_m=100).n_points < 100
    vdri = tmp_path / "g.vdri"
    vdri.write_text(VDRI + "0,0,0,2\n1,60,0,0\n5000,0,0,0\n")
    _raises(vdri, OperatingCycle.from_vdri, ["grid points", "MAX_GRID_POINTS"], step_m=1.0)
    assert OperatingCycle.from_vdri(vdri, step_m=1000).n_points <= 100


# --------------------------------------------------------------------------- vehicle TOML
def _edit(preset, path, value):
    data = tomllib.loads(preset_path(preset).read_text())
    *tables, key = path.split(".")
    t = data
    for name in tables:
        t = t[name]
    if callable(value):
        value(t, key)
    else:
        t[key] = value
    return data


def _set_item(i, x):
    def f(t, key):
        t[key][i] = x
    return f


N40 = [0.05 + 0.95 * i / 39 for i in range(40)]
TOML_CASES = {
    # id: (preset, dotted field, new value, expected element prefix, expected text)
    "T-kind_list": ("bev-40t", "kind", ["battery_electric"], "kind", "must be one of"),
    "T-name_table": ("bev-40t", "name", {"x": 1}, "name", "must be a string"),
    "T-description_number": ("bev-40t", "description", 5, "description", "must be a string"),
    "T-cycle_life_tiny": ("bev-40t", "drive.pack.cycle_life", 1e-9, "drive.pack.cycle_life:", "not plausible"),
    "T-cycle_life_nan": ("bev-40t", "drive.pack.cycle_life", math.nan, "drive.pack.cycle_life:", "finite"),
    "T-em_power_absurd": ("bev-40t", "drive.machine.power_max_w", 1e15, "drive.machine.power_max_w:",
                          "1e+15 W is not plausible"),
    "T-em_regen_absurd": ("bev-40t", "drive.machine.power_regen_max_w", 1e12,
                          "drive.machine.power_regen_max_w:", "not plausible"),
    "T-pack_power_absurd": ("bev-40t", "drive.pack.power_discharge_max_w", 1e12,
                            "drive.pack.power_discharge_max_w:", "not plausible"),
    "T-ice_power_absurd": ("conventional-40t-vecto", "engine.power_max_w", 1e15, "engine.power_max_w:",
                           "not plausible"),
    "T-wheel_tiny": ("bev-40t", "chassis.wheel_radius_m", 1e-9, "chassis.wheel_radius_m:", "not plausible"),
    "T-wheel_huge": ("bev-40t", "chassis.wheel_radius_m", 30.0, "chassis.wheel_radius_m:", "not plausible"),
    "T-ice_curve_strings": ("conventional-40t-vecto", "engine.efficiency_curve_efficiency", _set_item(2, "a"),
                            "engine.efficiency_curve_efficiency:", "value 3 is not a number: 'a'"),
    "T-ice_curve_nested": ("conventional-40t-vecto", "engine.efficiency_curve_efficiency",
                           _set_item(2, [0.3]), "engine.efficiency_curve_efficiency:",
                           "value 3 is not a number"),
    "T-ice_curve_scalar": ("conventional-40t-vecto", "engine.efficiency_curve_efficiency", 0.4,
                           "engine.efficiency_curve_efficiency:", "expected a list of numbers"),
    "T-ice_curve_too_many": ("hybrid-80t", "engine", lambda t, k: t[k].update(
        efficiency_curve_power_norm=N40, efficiency_curve_efficiency=[0.4] * 40),
        "engine.efficiency_curve_power_norm:", "40 points"),
    "T-table_number": ("bev-40t", "chassis.curb_mass_kg", {"a": 1}, "chassis.curb_mass_kg:",
                       "expected a number"),
    "T-str_number": ("bev-40t", "chassis.curb_mass_kg", "14479", "chassis.curb_mass_kg:", "expected a number"),
    "T-bool_number": ("bev-40t", "drive.pack.voltage_v", True, "drive.pack.voltage_v:", "expected a number"),
    "T-eta_gt1": ("bev-40t", "drive.machine.transmission_efficiency", 1.5,
                  "drive.machine.transmission_efficiency:", "within (0, 1]"),
    "T-eta_zero_ice": ("conventional-40t-vecto", "engine.transmission_efficiency", 0.0,
                       "engine.transmission_efficiency:", "within (0, 1]"),
    "T-missing_value": ("bev-40t", "chassis", lambda t, k: t[k].pop("wheel_radius_m"),
                        "chassis.wheel_radius_m:", "missing value"),
    "T-pack_not_table": ("bev-40t", "drive.pack", 3, "[drive.pack]", "must be a table"),
}


@pytest.mark.parametrize("case", list(TOML_CASES))
def test_bad_vehicle_toml_names_file_table_field(tmp_path, case):
    preset, field, value, element, what = TOML_CASES[case]
    p = tmp_path / "truck.toml"
    p.write_text(tomli_w.dumps(_edit(preset, field, value)))
    with pytest.raises(InputError) as exc:
        load_vehicle(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: {element}"), msg
    assert what in msg, msg


def test_plausibility_bounds_accept_their_limits(tmp_path):
    for field, value in (("chassis.wheel_radius_m", 2.5), ("chassis.wheel_radius_m", 0.1),
                         ("drive.pack.cycle_life", 100.0), ("drive.machine.power_max_w", 5e6)):
        p = tmp_path / "t.toml"
        p.write_text(tomli_w.dumps(_edit("bev-40t", field, value)))
        load_vehicle(p)


def test_field_error_pickles():
    e = pickle.loads(pickle.dumps(FieldError("Chassis", "wheel_radius_m", "must be > 0")))
    assert (e.owner, e.field, e.what, str(e)) == ("Chassis", "wheel_radius_m", "must be > 0",
                                                  "Chassis.wheel_radius_m: must be > 0")


@pytest.mark.parametrize("field, option", [("trips_per_day", "--trips-per-day"),
                                           ("days_per_year", "--days-per-year"),
                                           ("years", "--service-years")])
@pytest.mark.parametrize("value", [math.nan, math.inf, -1.0, "5"])
def test_service_life_names_the_option(field, option, value):
    """N23 (trips -1), N25 (days nan)."""
    with pytest.raises(InputError) as exc:
        ServiceLife(**{field: value})
    assert f"{option} ({field})" in str(exc.value)


# --------------------------------------------------------------------------- resources
def test_cycle_resources():
    names = cycle_resources()
    assert names == sorted(p.stem for p in VECTO.glob("*.vdri")) and "LongHaul" in names
    a = OperatingCycle.from_resource("LongHaul")
    b = OperatingCycle.from_vdri(VECTO / "LongHaul.vdri")
    assert a.name == "LongHaul" and np.array_equal(a.speed_ref_mps, b.speed_ref_mps)
    assert np.array_equal(OperatingCycle.from_file("LongHaul").grade, b.grade)
    # the longest segment: 20 m, stretched on LongHaul's 85 km/h stretches (grid.stretch_step)
    assert OperatingCycle.from_resource("longhaul.vdri", step_m=20.0).step_m == pytest.approx(
        20.0 * 85.0 / 60.0, rel=1e-3)
    with pytest.raises(InputError) as exc:
        OperatingCycle.from_file("LongHual")
    assert str(exc.value).startswith("LongHual: ") and ", ".join(names) in str(exc.value)


def test_resource_name_never_hides_a_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "LongHaul").write_text(_good())         # an existing file without suffix: its format
    with pytest.raises(InputError, match=r"^LongHaul: unknown cycle format ''"):
        OperatingCycle.from_file("LongHaul")
    with pytest.raises(InputError, match="unknown cycle format"):  # a path is never a resource name
        OperatingCycle.from_file(str(tmp_path / "sub" / "Urban"))


# --------------------------------------------------------------------------- CLI
def _files(tmp_path):
    u16 = tmp_path / "u16.csv"
    u16.write_bytes((H + "0,0,0\n100,20,0\n").encode("utf-16"))
    cd = tmp_path / "cd.csv"
    cd.write_text(H + "0,0,0,01\n5000,20,0,01\n")
    one = tmp_path / "one.vdri"
    one.write_text(VDRI + "0,60,0,0\n")
    good = tmp_path / "dot.csv"
    good.write_text(H + "0,0,0.01\n5000,20,0.01\n")
    kl = tmp_path / "kl.toml"
    kl.write_text(tomli_w.dumps(_edit("bev-40t", "kind", ["battery_electric"])))
    return u16, cd, one, good, kl


@pytest.mark.parametrize("case", ["C24", "C27", "V06", "T-kind_list", "N18", "N25", "R01", "unknown-cycle"])
def test_cli_one_line_exit_2(tmp_path, capsys, case):
    u16, cd, one, good, kl = _files(tmp_path)
    vdri = tmp_path / "g.vdri"
    vdri.write_text(VDRI + "0,0,0,2\n1,60,0,0\n5000,0,0,0\n")
    argv, element = {
        "C24": (["--cycle", str(u16)], f"{u16}: not a UTF-8 text file"),
        "C27": (["--cycle", str(cd)], f"{cd}: row 2: 4 fields"),
        "V06": (["--cycle", str(one)], f"{one}: a cycle needs at least 2 rows"),
        "T-kind_list": (["--cycle", str(good), "--vehicle", str(kl)], f"{kl}: kind"),
        "N18": (["--cycle", str(vdri), "--step", "0"], "--step"),
        "N25": (["--cycle", str(good), "--days-per-year", "nan"], "--days-per-year"),
        "R01": (["--cycle", str(good), "--step", "0.0001"], "grid points"),
        "unknown-cycle": (["--cycle", "NoSuchCycle"], "NoSuchCycle: no such cycle file"),
    }[case]
    if "--vehicle" not in argv:
        argv += ["--vehicle", "bev-40t"]
    assert main(["evaluate", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("truck-energy: error: "), err
    assert element in err[0], err[0]


def test_cli_named_cycle_and_step_longer_than_the_route(tmp_path, capsys):
    import json

    assert main(["evaluate", "--cycle", "UrbanDelivery", "--vehicle", "bev-40t", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["cycle"] == "UrbanDelivery" and s["distance_m"] == pytest.approx(99999.0, rel=1e-12)
    good = _files(tmp_path)[3]
    for step in ("3000", "1e9"):
        assert main(["evaluate", "--cycle", str(good), "--vehicle", "bev-40t", "--step", step, "--json"]) == 0
        s = json.loads(capsys.readouterr().out)
        assert s["distance_m"] == 5000.0 and s["route_length_m"] == 5000.0
