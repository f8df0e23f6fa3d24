"""Bad inputs and output faults of ``truck-energy evaluate``/``cycle`` (issue 10, reliability review).

Every fault is one line ``truck-energy: error: ...`` (exit 2) or, for one
broken truck of a scenario, one line for that truck while the others are
evaluated (exit 1) in every traffic mode. Scenarios are small: a 6 km route
on the shipped intercity-136km network, written into tmp_path.
"""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from sumo_bridge.cli import main

ROOT = Path(__file__).resolve().parents[1]
NET = ROOT / "networks" / "intercity-136km" / "intercity-136km.net.xml.gz"
ROUTE = "depot townA_urban townA_rural_exit"
VTYPES = """
  <vType id="bev" vClass="truck" sigma="0" speedDev="0">
    <param key="truck_energy.vehicle" value="bev-40t"/>
  </vType>
  <vType id="diesel" vClass="truck" sigma="0" speedDev="0">
    <param key="truck_energy.vehicle" value="conventional-40t-vecto"/>
  </vType>
"""
CHARGER = ('<chargingStation id="cs" lane="townA_urban_0" startPos="100" endPos="200" '
           'power="150000" efficiency="0.9"/>')


def vehicle(vid, vtype="bev", edges=ROUTE, depart=0, body=""):
    return (f'  <vehicle id="{vid}" type="{vtype}" depart="{depart}" departSpeed="0">\n'
            f'    <route edges="{edges}"/>\n{body}  </vehicle>\n')


GOOD = vehicle("good", body='    <stop chargingStation="cs" duration="60"/>\n')


def scenario(folder: Path, vehicles: str, *, vtypes: str = VTYPES, charger: str = CHARGER) -> Path:
    """Write s.sumocfg, s.rou.xml, s.add.xml (on the intercity network) and return the .sumocfg."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "s.rou.xml").write_text(f"<routes>{vtypes}{vehicles}</routes>\n")
    (folder / "s.add.xml").write_text(f"<additional>{charger}</additional>\n")
    cfg = folder / "s.sumocfg"
    cfg.write_text(f'<configuration><input><net-file value="{NET}"/><route-files value="s.rou.xml"/>'
                   '<additional-files value="s.add.xml"/></input></configuration>\n')
    return cfg


def bad_toml(folder: Path, kind: str) -> str:
    """A vehicle TOML that the parameter classes reject with a TypeError/ValueError (not InputError)."""
    from vehicle_model.vehicle_io import load_preset, save_vehicle

    path = folder / f"{kind}.toml"
    save_vehicle(load_preset("bev-40t"), path)
    text = path.read_text()
    if kind == "typeerror":
        text = text.replace('kind = "battery_electric"', 'kind = ["battery_electric"]')
    else:
        lines = text.splitlines()
        k = next(i for i, ln in enumerate(lines) if ln.startswith("curb_mass_kg"))
        lines[k] = 'curb_mass_kg = "heavy"'
        text = "\n".join(lines) + "\n"
    path.write_text(text)
    return path.name


def run(capsys, *argv):
    code = main(["evaluate", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def one_error(err: str) -> str:
    """The only line of stderr, which must be a 'truck-energy: error:' line (no traceback)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("truck-energy: error: "), err
    assert "Traceback" not in err
    return lines[0]


def error_lines(err: str) -> list[str]:
    assert "Traceback" not in err
    return [ln for ln in err.splitlines() if ln.startswith("truck-energy: error:")]


@pytest.fixture
def csv_cycle(tmp_path):
    p = tmp_path / "flat5k.csv"
    p.write_text("distance_m,speed_ref_mps,grade\n0,0,0.01\n2500,20,0.01\n5000,20,0.01\n")
    return p


# ------------------------------------------------------------------ global options (exit 2)
@pytest.mark.parametrize("argv, needle", [
    (["--step", "0"], "--step"), (["--step", "-10"], "--step"), (["--step", "nan"], "--step"),
    (["--step", "inf"], "--step"),
    (["--soc-initial", "nan"], "--soc-initial"), (["--soc-initial", "1.5"], "--soc-initial"),
    (["--soc-initial", "-0.1"], "--soc-initial"),
    (["--vehicle", "nosuch"], "nosuch"),
    (["--days-per-year", "nan"], "--days-per-year"), (["--days-per-year", "-1"], "--days-per-year"),
    (["--trips-per-day", "-1"], "--trips-per-day"), (["--service-years", "inf"], "--service-years"),
])
def test_bad_global_option_in_a_scenario_is_exit_2(tmp_path, capsys, argv, needle):
    """N22/N26/N28: a bad global option is one error (exit 2), not a failure of every truck."""
    cfg = scenario(tmp_path, GOOD)
    code, out, err = run(capsys, "-c", cfg, *argv)
    assert code == 2 and out == ""
    assert needle in one_error(err)


@pytest.mark.parametrize("argv, needle", [
    (["--step", "0"], "--step"), (["--step", "nan"], "--step"),
    (["--days-per-year", "nan"], "--days-per-year"),
    (["--vehicle", "bev-999t"], "bev-999t"),
])
def test_bad_global_option_on_a_cycle_is_exit_2(csv_cycle, capsys, argv, needle):
    base = ["--cycle", csv_cycle] + ([] if "--vehicle" in argv else ["--vehicle", "bev-40t"])
    code, _out, err = run(capsys, *base, *argv)
    assert code == 2 and needle in one_error(err)


@pytest.mark.parametrize("lane, needle", [("99", "edge 'depot'"), ("-1", "--lane-index")])
def test_lane_index_out_of_range(capsys, lane, needle):
    """N06/N07: a lane index the route does not have names the edge and its lane count."""
    code, _out, err = run(capsys, "-n", NET, "--route", ROUTE, "--vehicle", "bev-40t",
                          "--lane-index", lane)
    line = one_error(err)
    assert code == 2 and needle in line
    if lane == "99":
        assert "1 lane" in line and str(NET) in line


@pytest.mark.parametrize("kind", ["typeerror", "valueerror"])
def test_bad_vehicle_toml_for_a_cycle(tmp_path, csv_cycle, capsys, kind):
    code, _out, err = run(capsys, "--cycle", csv_cycle, "--vehicle", tmp_path / bad_toml(tmp_path, kind))
    assert code == 2 and f"{kind}.toml" in one_error(err)


# ------------------------------------------------------------------ sources exclude each other
@pytest.mark.parametrize("argv", [
    ["-c", "s.sumocfg", "--cycle", "c.csv"],
    ["-c", "s.sumocfg", "--route", "a b"],
    ["-c", "s.sumocfg", "--from", "a", "--to", "b"],
    ["--cycle", "c.csv", "-n", "net.xml", "--route", "a"],
    ["-n", "net.xml", "--route", "a", "-r", "r.rou.xml"],
    ["-n", "net.xml", "--route", "a", "--from", "a", "--to", "b"],
    ["-n", "net.xml", "--from", "a"],
    ["--route", "a b"],
    ["--cycle", "c.csv", "--lane-index", "1"],
    ["--cycle", "c.csv", "--traffic", "replay"],
    [],
])
def test_sources_are_mutually_exclusive(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", *argv, "--vehicle", "bev-40t"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "truck-energy evaluate: error:" in err and "Traceback" not in err


# ------------------------------------------------------------------ --plot default names
def test_plot_without_path_is_named_after_the_cycle(csv_cycle, tmp_path, capsys, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    code, out, err = run(capsys, "--cycle", csv_cycle, "--vehicle", "bev-40t", "--plot")
    assert code == 0, err
    assert (work / "flat5k.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "flat5k.png" in out
    code, _out, err = run(capsys, "--cycle", csv_cycle, "--vehicle", "bev-40t", "-o", "trace.parquet",
                          "--plot")
    assert code == 0, err
    assert (work / "trace.png").is_file() and (work / "trace.parquet").is_file()
    assert sorted(p.name for p in work.iterdir()) == ["flat5k.png", "trace.parquet", "trace.png"]


# ------------------------------------------------------------------ output faults (exit 2)
def _fail_with(err_no):
    def fail(*_a, **_k):
        raise OSError(err_no, os.strerror(err_no))
    return fail


@pytest.mark.parametrize("err_no", [errno.ENOSPC, errno.EACCES, errno.EROFS])
def test_trace_write_fault_is_one_line(csv_cycle, tmp_path, capsys, monkeypatch, err_no):
    """F3/F8/O-write-EACCES: an OSError while writing names the file and the reason."""
    import pyarrow.parquet as pq

    monkeypatch.setattr(pq, "write_table", _fail_with(err_no))        # traces are written with pyarrow
    out_file = tmp_path / "o" / "t.parquet"
    code, _out, err = run(capsys, "--cycle", csv_cycle, "--vehicle", "bev-40t", "-o", out_file)
    assert code == 2
    assert one_error(err) == f"truck-energy: error: {out_file}: {os.strerror(err_no)}"


@pytest.mark.parametrize("err_no", [errno.ENOSPC, errno.EACCES])
def test_scenario_write_fault_is_one_line(tmp_path, capsys, monkeypatch, err_no):
    """F2/F8: summary.csv of a scenario on a full disk / without permission."""
    cfg = scenario(tmp_path / "s", GOOD)
    monkeypatch.setattr(pd.DataFrame, "to_csv", _fail_with(err_no))
    code, out, err = run(capsys, "-c", cfg, "-o", tmp_path / "out")
    assert code == 2
    line = one_error(err)
    assert line == f"truck-energy: error: {tmp_path / 'out' / 'summary.csv'}: {os.strerror(err_no)}"


def test_figure_write_fault_is_one_line(csv_cycle, tmp_path, capsys, monkeypatch):
    """F5: a read-only folder for --plot."""
    from matplotlib.figure import Figure

    monkeypatch.setattr(Figure, "savefig", _fail_with(errno.EROFS))
    code, _out, err = run(capsys, "--cycle", csv_cycle, "--vehicle", "bev-40t", "--plot",
                          tmp_path / "p.png")
    assert code == 2 and one_error(err).endswith(f"p.png: {os.strerror(errno.EROFS)}")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a mode-555 folder")
def test_read_only_folder(csv_cycle, tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        code, _out, err = run(capsys, "--cycle", csv_cycle, "--vehicle", "bev-40t", "-o", ro / "t.parquet")
    finally:
        ro.chmod(0o755)
    assert code == 2 and "Permission denied" in one_error(err)


def test_output_is_a_file_or_a_folder(csv_cycle, tmp_path, capsys):
    """O14 / B28-like: -o naming a file where a folder is needed, and vice versa."""
    cfg = scenario(tmp_path / "s", GOOD)
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    code, _out, err = run(capsys, "-c", cfg, "-o", a_file)
    assert code == 2 and "file.txt: not a directory" in one_error(err)
    code, _out, err = run(capsys, "--cycle", csv_cycle, "--vehicle", "bev-40t", "-o", a_file / "t.parquet")
    assert code == 2 and "file.txt: not a directory" in one_error(err)
    folder = tmp_path / "dir.parquet"
    folder.mkdir()
    code, _out, err = run(capsys, "--cycle", csv_cycle, "--vehicle", "bev-40t", "-o", folder)
    assert code == 2 and one_error(err).endswith(f"dir.parquet: {os.strerror(errno.EISDIR)}")
    code, _out, err = run(capsys, "--cycle", csv_cycle, "--vehicle", "bev-40t", "--plot", tmp_path / "p.xyz")
    assert code == 2 and "p.xyz" in one_error(err)


def test_missing_parent_folders_are_created(tmp_path, capsys, monkeypatch):
    """O19/N38: cycle --plot nodir/c/p.png and -o nodir/x/cycle.csv create their folders."""
    monkeypatch.chdir(tmp_path)
    code = main(["cycle", "-n", str(NET), "--route", ROUTE, "-o", "nodir/x/cycle.csv",
                 "--plot", "nodir/c/p.png"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert pd.read_csv(tmp_path / "nodir" / "x" / "cycle.csv")["distance_m"].iloc[-1] > 5000
    assert (tmp_path / "nodir" / "c" / "p.png").read_bytes()[:4] == b"\x89PNG"
    assert "(None)" not in out + err


def test_cycle_command_write_fault(tmp_path, capsys):
    a_file = tmp_path / "f"
    a_file.write_text("")
    code = main(["cycle", "-n", str(NET), "--route", ROUTE, "-o", str(a_file / "c.csv")])
    assert code == 2 and "not a directory" in one_error(capsys.readouterr().err)
    code = main(["cycle", "-n", str(NET), "--route", ROUTE, "--step", "0"])
    assert code == 2 and "--step" in one_error(capsys.readouterr().err)


# ------------------------------------------------------------------ last resort, warnings
def test_internal_error_is_one_line(csv_cycle, capsys, monkeypatch):
    import importlib

    sim = importlib.import_module("vehicle_model.simulate")   # the module, not the function

    def boom(*_a, **_k):
        raise RuntimeError("boom")

    monkeypatch.setattr(sim, "simulate", boom)
    monkeypatch.delenv("TRUCK_ENERGY_DEBUG", raising=False)
    code, _out, err = run(capsys, "--cycle", csv_cycle, "--vehicle", "bev-40t")
    assert code == 2
    assert one_error(err) == ("truck-energy: error: internal error: RuntimeError: boom (please report; "
                              "run with TRUCK_ENERGY_DEBUG=1 for the traceback)")
    monkeypatch.setenv("TRUCK_ENERGY_DEBUG", "1")
    with pytest.raises(RuntimeError, match="boom"):
        main(["evaluate", "--cycle", str(csv_cycle), "--vehicle", "bev-40t"])


def test_warnings_are_lines_aggregated_per_kind():
    import io
    import warnings

    from sumo_bridge.cli_common import WarningLines

    buf = io.StringIO()
    lines = WarningLines(stream=buf)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = lines.show
        for k in range(45):
            warnings.warn(f"truck{k}: |grade| > 0.15 at {k + 1} grid point(s), clipped", UserWarning,
                          stacklevel=1)
        warnings.warn("route a .. b: the route has no elevation", UserWarning, stacklevel=1)
    lines.flush()
    out = buf.getvalue().splitlines()
    assert out == [
        "truck-energy: warning: truck0: |grade| > 0.15 at 1 grid point(s), clipped "
        "(and 44 more like it: truck1, truck2, truck3, ...)",
        "truck-energy: warning: route a .. b: the route has no elevation",
    ]


def test_warning_of_a_flat_route_is_one_line(tmp_path, capsys):
    from tests.test_sumo_network import build_net

    net = build_net(tmp_path, "flat", [("A", 0, 0, 0), ("B", 1000, 0, 0), ("C", 2000, 0, 0)],
                    [dict(id="AB", **{"from": "A"}, to="B", speed=20),
                     dict(id="BC", **{"from": "B"}, to="C", speed=20)])
    code, _out, err = run(capsys, "-n", net, "--route", "AB BC", "--vehicle", "bev-40t")
    assert code == 0
    (line,) = err.strip().splitlines()
    assert line.startswith("truck-energy: warning: route AB .. BC: the route has no elevation")


# ------------------------------------------------------------------ one broken truck (exit 1)
BROKEN = {
    "edge_unknown": (vehicle("bad", edges="depot NOPE townA_rural_exit"), "unknown edge 'NOPE'"),
    # a truck by its own param (a vehicle of an undefined vType is no truck otherwise: test_scenario_errors.py)
    "undefined_vtype": (vehicle("bad", vtype="nosuch", body='    <param key="truck_energy.vehicle" '
                                                            'value="bev-40t"/>\n'),
                        "vType 'nosuch' is not defined"),
    "cs_missing": (vehicle("bad", body='    <stop chargingStation="ghost" duration="60"/>\n'),
                   "chargingStation 'ghost' is not in the additional files"),
    "stop_edge_not_on_route": (vehicle("bad", body='    <stop lane="motorway_M3_0" duration="60"/>\n'),
                               "'motorway_M3' is not in the route"),
    "stop_endpos_beyond": (vehicle("bad", body='    <stop lane="townA_urban_0" endPos="99999" '
                                               'duration="60"/>\n'), "endPos 99999"),
    "vehicle_no_route": ('  <vehicle id="bad" type="bev" depart="0"/>\n', "has no route"),
    "vtype_mass_text": (vehicle("bad", vtype="light"), "mass: 'heavy' is not a number"),
    "toml_typeerror": (vehicle("bad", vtype="tomlT"), "typeerror.toml"),
    "toml_valueerror": (vehicle("bad", vtype="tomlV"), "valueerror.toml"),
}
EXTRA_VTYPES = VTYPES + """
  <vType id="light" vClass="truck" mass="heavy"><param key="truck_energy.vehicle" value="bev-40t"/></vType>
  <vType id="tomlT" vClass="truck"><param key="truck_energy.vehicle" value="typeerror.toml"/></vType>
  <vType id="tomlV" vClass="truck"><param key="truck_energy.vehicle" value="valueerror.toml"/></vType>
"""


def broken_scenario(folder: Path, vehicles: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    bad_toml(folder, "typeerror")
    bad_toml(folder, "valueerror")
    return scenario(folder, vehicles, vtypes=EXTRA_VTYPES)


@pytest.mark.parametrize("fault", sorted(BROKEN))
def test_one_broken_truck_static(tmp_path, capsys, fault):
    veh, needle = BROKEN[fault]
    cfg = broken_scenario(tmp_path, GOOD + veh)
    code, out, err = run(capsys, "-c", cfg)
    assert code == 1
    line = one_error(err)
    assert line.startswith("truck-energy: error: bad: ") and needle in line, line
    assert "s.rou.xml" in line or ".toml" in line
    assert any(ln.startswith("good ") and ln.rstrip().endswith("yes") for ln in out.splitlines())


@pytest.mark.parametrize("mode", ["replay", "coupled"])
def test_broken_trucks_do_not_stop_a_traffic_run(tmp_path, capsys, mode):
    """N42/R-replay-*: SUMO runs without the broken trucks; the good ones have traffic results."""
    vehicles = GOOD + vehicle("good2", vtype="diesel", depart=30)
    for k, (veh, _needle) in enumerate(BROKEN.values()):
        vehicles += veh.replace('id="bad"', f'id="bad{k}"')
    vehicles += '  <vehicle id="car" depart="5"><route edges="depot townA_urban"/></vehicle>\n'
    cfg = broken_scenario(tmp_path / "s", vehicles)
    code, out, err = run(capsys, "-c", cfg, "--traffic", mode, "--json", "-o", tmp_path / "out")
    assert code == 1
    lines = error_lines(err)
    # besides the errors only notes (the model's driver overriding the trucks' vType, issue 13)
    rest = [ln for ln in err.strip().splitlines() if ln not in lines]
    assert len(lines) == len(BROKEN) and all(ln.startswith("truck-energy: note: ") for ln in rest)
    assert any("model's driver" in ln for ln in rest)
    for k, (_veh, needle) in enumerate(BROKEN.values()):
        line = next(ln for ln in lines if ln.startswith(f"truck-energy: error: bad{k}: "))
        assert needle in line and f"left out of the SUMO {mode} run" in line
    data = json.loads(out)
    comp = {r["truck"]: r for r in data["traffic_comparison"]}
    assert set(comp) == {"good", "good2"}
    for truck in ("good", "good2"):
        assert comp[truck]["status"] == "ok" and comp[truck]["energy_traffic_kwh"] > 0
    trucks = {t["truck"]: t for t in data["trucks"]}
    assert trucks["good"]["feasible"] is True and trucks["good2"]["feasible"] is True
    assert sorted(p.name for p in (tmp_path / "out" / "traces").iterdir()) == ["good.parquet",
                                                                               "good2.parquet"]


def test_undefined_vtype_with_vehicle_option_is_reported(tmp_path, capsys):
    """N27: --vehicle does not hide a vehicle whose vType is not defined: its vClass is unknown, so it
    is no truck, and one note says that SUMO refuses it."""
    cfg = scenario(tmp_path, GOOD + vehicle("bad", vtype="nosuch"))
    code, out, err = run(capsys, "-c", cfg, "--vehicle", "bev-40t")
    (line,) = err.strip().splitlines()
    assert code == 0 and line.startswith("truck-energy: note: ")
    assert "vType 'nosuch' (1 vehicle) is not defined" in line
    assert "scenario s: 1 truck(s)" in out


def test_duplicate_vehicle_ids(tmp_path, capsys):
    """OW4: SUMO rejects duplicate ids: one line naming the file and the id."""
    cfg = scenario(tmp_path, GOOD + vehicle("good", depart=60))
    code, out, err = run(capsys, "-c", cfg)
    assert code == 2 and out == ""
    line = one_error(err)
    assert "s.rou.xml: vehicle 'good' is defined twice" in line


@pytest.mark.parametrize("attrs, needle", [
    ('power="150000" efficiency="5"', "efficiency must be within (0, 1], got '5'"),
    ('power="150000" efficiency="0"', "efficiency must be within (0, 1]"),
    ('power="150000" efficiency="-0.5"', "efficiency must be within (0, 1]"),
    ('power="0"', "power must be a finite number > 0 W"),
    ('power="-5"', "power must be a finite number > 0 W"),
    ('power="nan"', "power must be a finite number > 0 W"),
    ('power="lots"', "power 'lots' is not a number"),
    ('efficiency="0.9"', "no power attribute"),
])
def test_charging_station_range(tmp_path, capsys, attrs, needle):
    """CS1: efficiency 5 would put five times the charger's power into the pack."""
    charger = f'<chargingStation id="cs" lane="townA_urban_0" startPos="100" endPos="200" {attrs}/>'
    cfg = scenario(tmp_path, GOOD, charger=charger)
    code, _out, err = run(capsys, "-c", cfg)
    line = one_error(err)
    assert code == 2
    assert f"{tmp_path / 's.add.xml'}: chargingStation 'cs': {needle}" in line


# ------------------------------------------------------------------ output files of a scenario
def test_trace_names_never_collide(tmp_path, capsys):
    """OW3: 'a/b:c#d' and 'a_b_c_d' get two traces; summary.csv says which is whose."""
    cfg = scenario(tmp_path / "s", vehicle("a/b:c#d") + vehicle("a_b_c_d", vtype="diesel", depart=30))
    out_dir = tmp_path / "out"
    code, out, err = run(capsys, "-c", cfg, "-o", out_dir, "--plot")
    assert code == 0, err
    summary = pd.read_csv(out_dir / "summary.csv").set_index("truck")
    odd, plain = summary.loc["a/b:c#d", "trace_file"], summary.loc["a_b_c_d", "trace_file"]
    assert plain == "traces/a_b_c_d.parquet"
    assert odd.startswith("traces/a_b_c_d-") and odd != plain
    assert "soc" in pd.read_parquet(out_dir / odd).columns            # the BEV
    assert "soc" not in pd.read_parquet(out_dir / plain).columns      # the diesel
    assert (out_dir / (Path(odd).stem + ".png")).is_file() and (out_dir / "a_b_c_d.png").is_file()
    assert f"'a/b:c#d' -> {Path(odd).stem}" in out


def test_reused_output_folder_loses_stale_files(tmp_path, capsys):
    """OW2: a second scenario into the same -o keeps only its own traces and figures."""
    out_dir = tmp_path / "out"
    first = scenario(tmp_path / "a", vehicle("t1") + vehicle("t2", depart=30))
    code, _out, err = run(capsys, "-c", first, "-o", out_dir, "--plot")
    assert code == 0, err
    (out_dir / "notes.txt").write_text("mine")
    second = scenario(tmp_path / "b", vehicle("t1"))
    code, out, err = run(capsys, "-c", second, "-o", out_dir)
    assert code == 0, err
    assert "removed 3 file(s) of an earlier run" in out
    assert sorted(p.name for p in (out_dir / "traces").iterdir()) == ["t1.parquet"]
    assert sorted(p.name for p in out_dir.iterdir()) == ["nodes.csv", "notes.txt", "summary.csv", "traces"]


# ------------------------------------------------------------------ a closed stdout
@pytest.mark.parametrize("broken, status", [(True, 1), (False, 0)])
def test_closed_stdout_keeps_the_exit_status(tmp_path, broken, status):
    """O05: `evaluate -c <one broken truck> | head -c0` exits 1 and still prints the error line."""
    vehicles = GOOD + (vehicle("bad", edges="depot NOPE") if broken else "")
    cfg = scenario(tmp_path, vehicles)
    r, w = os.pipe()
    os.close(r)                      # the reader is gone before the first write
    try:
        proc = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "evaluate", "-c", str(cfg)],
                              stdout=w, stderr=subprocess.PIPE, text=True, timeout=300, cwd=tmp_path)
    finally:
        os.close(w)
    assert proc.returncode == status, proc.stderr
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    if broken:
        assert lines == [next(ln for ln in lines if ln.startswith("truck-energy: error: bad: "))]
    else:
        assert lines == []


def test_configuration_by_shipped_name(capsys):
    """-c takes the name of a shipped scenario (sumo_bridge.resources); an unknown name is one line."""
    code, out, err = run(capsys, "-c", "urban-delivery", "--json")
    assert code == 0, err
    assert {t["truck"] for t in json.loads(out)["trucks"]} == {"diesel_40t", "bev_40t"}
    code, _out, err = run(capsys, "-c", "no-such-scenario")
    assert code == 2 and "no-such-scenario" in one_error(err) and "urban-delivery" in err
