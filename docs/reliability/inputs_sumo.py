"""The review's SUMO scenarios (``sumo/``), batch specs (``batch/``) and tampered regress folders (``reg/``).

Scenarios sit on a copy of the intercity-136km network (``sumo/net.xml.gz``): the 6 km
route ``depot townA_urban townA_rural_exit`` with a 150 kW charger ``cs`` on
``townA_urban``; every per-truck fault is a vehicle ``bad`` next to a good truck
``good_bev`` (a bev-40t that charges 60 s at ``cs``).
"""

from __future__ import annotations

import gzip
import json
import shutil
import subprocess
import sys
from pathlib import Path

from .inputs_files import ROOT, vehicle_toml

NET_SRC = ROOT / "networks" / "intercity-136km" / "intercity-136km.net.xml.gz"
SHIPPED = ROOT / "networks" / "intercity-136km"
ROUTE = "depot townA_urban townA_rural_exit"

VTYPES = """  <vType id="bev" vClass="truck" sigma="0" speedDev="0">
    <param key="truck_energy.vehicle" value="bev-40t"/>
  </vType>
  <vType id="diesel" vClass="truck" sigma="0" speedDev="0">
    <param key="truck_energy.vehicle" value="conventional-40t-vecto"/>
  </vType>
"""
CS = (
    '  <chargingStation id="cs" lane="townA_urban_0" startPos="100" endPos="200" power="150000" '
    'efficiency="0.95"/>\n'
)


def vehicle(
    vid: str, vtype: str = "bev", edges: str = ROUTE, depart: float = 0, body: str = "", attrs: str = ""
) -> str:
    return (
        f'  <vehicle id="{vid}" type="{vtype}" depart="{depart}" departSpeed="0"{attrs}>\n'
        f'    <route edges="{edges}"/>\n{body}  </vehicle>\n'
    )


GOOD = vehicle("good_bev", body='    <stop chargingStation="cs" duration="60"/>\n')


def _stop(attrs: str, params: str = "") -> str:
    inner = "".join(
        f'      <param key="truck_energy.{k}" value="{v}"/>\n'
        for k, v in (p.split("=", 1) for p in params.split(";") if p)
    )
    return f"    <stop {attrs}>\n{inner}    </stop>\n" if inner else f"    <stop {attrs}/>\n"


def _bad(**kw) -> str:
    return vehicle("bad", depart=30, **kw)


def _vtype(vid: str, value: str, attrs: str = 'vClass="truck"') -> str:
    return f'  <vType id="{vid}" {attrs}><param key="truck_energy.vehicle" value="{value}"/></vType>\n'


def _cs_x(attrs: str) -> str:
    return f'  <chargingStation id="csx" lane="townA_urban_0" startPos="300" endPos="400" {attrs}/>\n'


_AT_CSX = _bad(body='    <stop chargingStation="csx" duration="60"/>\n')
_URBAN_STOP = 'lane="townA_urban_0" endPos="1000" duration="60"'

#: name -> dict(vehicles=..., vtypes=..., add=..., good=..., files={name: text}, cfg=..., rou=..., add_file=...)
SCENARIOS: dict[str, dict] = {
    "ok": dict(vehicles=vehicle("good_diesel", "diesel", depart=30)),
    "all_broken": dict(
        good=False, vehicles=vehicle("b1", edges="depot NOPE") + vehicle("b2", edges="depot NOPE", depart=30)
    ),
    "cfg_no_net": dict(cfg='<configuration><input><route-files value="s.rou.xml"/></input></configuration>\n'),
    "cfg_wrong_root": dict(cfg="<routes/>\n"),
    "cs_eff_gt1": dict(add=_cs_x('power="100000" efficiency="5"'), vehicles=_AT_CSX),
    "cs_eff_095": dict(add=_cs_x('power="100000" efficiency="0.95"'), vehicles=_AT_CSX),
    "cs_eff_5": dict(add=_cs_x('power="100000" efficiency="5"'), vehicles=_AT_CSX),
    "cs_eff_negative": dict(add=_cs_x('power="150000" efficiency="-0.5"'), vehicles=_AT_CSX),
    "cs_missing": dict(vehicles=_bad(body='    <stop chargingStation="cs_ghost" duration="60"/>\n')),
    "cs_no_lane": dict(
        add='  <chargingStation id="csx" startPos="300" endPos="400" power="150000"/>\n', vehicles=_AT_CSX
    ),
    "cs_power_negative": dict(add=_cs_x('power="-150000" efficiency="0.95"'), vehicles=_AT_CSX),
    "cs_power_text": dict(add=_cs_x('power="lots" efficiency="0.95"'), vehicles=_AT_CSX),
    "cs_power_zero": dict(add=_cs_x('power="0" efficiency="0.95"'), vehicles=_AT_CSX),
    "depart_triggered": dict(vehicles=vehicle("bad", depart="triggered")),
    "duplicate_vehicle_ids": dict(vehicles=vehicle("dup", depart=10) + vehicle("dup", "diesel", depart=20)),
    "edge_unknown": dict(vehicles=_bad(edges="depot NO_SUCH_EDGE townA_rural_exit")),
    "empty_rou": dict(rou=""),
    "malformed_add": dict(add_file="<additional><chargingStation"),
    "malformed_cfg": dict(cfg='<configuration><input><net-file value="../net.xml.gz"/>'),
    "malformed_rou": dict(rou="<routes><vType id="),
    "mass_delta_huge_positive": dict(vehicles=_bad(body=_stop(_URBAN_STOP, "mass_delta_kg=1e9"))),
    "mass_delta_negative_mass": dict(vehicles=_bad(body=_stop(_URBAN_STOP, "mass_delta_kg=-100000"))),
    "maxspeed_negative": dict(
        vtypes=_vtype("slow", "bev-40t", 'vClass="truck" maxSpeed="-5"'), vehicles=_bad(vtype="slow")
    ),
    "maxspeed_zero": dict(
        vtypes=_vtype("slow", "bev-40t", 'vClass="truck" maxSpeed="0"'), vehicles=_bad(vtype="slow")
    ),
    "missing_add": dict(
        cfg='<configuration><input><net-file value="../net.xml.gz"/><route-files value="s.rou.xml"/>'
        '<additional-files value="nope.add.xml"/></input></configuration>\n'
    ),
    "missing_net": dict(
        cfg='<configuration><input><net-file value="nope.net.xml.gz"/><route-files '
        'value="s.rou.xml"/></input></configuration>\n'
    ),
    "missing_rou": dict(
        cfg='<configuration><input><net-file value="../net.xml.gz"/><route-files '
        'value="nope.rou.xml"/></input></configuration>\n'
    ),
    "missing_toml": dict(vtypes=_vtype("mt", "missing.toml"), vehicles=_bad(vtype="mt")),
    "net_garbage": dict(net=("garbage.net.xml", b"garbage, not a network\n")),
    "net_not_sumo": dict(net=("other.net.xml", b"<root><foo/></root>\n")),
    "net_truncated": dict(net=("trunc.net.xml.gz", None)),
    "no_vehicles": dict(good=False, vehicles=""),
    "odd_vehicle_id": dict(good=False, vehicles=vehicle("a/b:c#d") + vehicle("a_b_c_d", "diesel", depart=30)),
    "route_disconnected": dict(vehicles=_bad(edges="depot motorway_M1")),
    "route_empty_edges": dict(vehicles=_bad(edges="")),
    "route_reverse_edge": dict(vehicles=_bad(edges="depot -depot")),
    "soc_below_min": dict(vehicles=_bad(body='    <param key="truck_energy.soc_initial" value="0.01"/>\n')),
    "soc_out_of_range": dict(vehicles=_bad(body='    <param key="truck_energy.soc_initial" value="1.5"/>\n')),
    "soc_text": dict(vehicles=_bad(body='    <param key="truck_energy.soc_initial" value="full"/>\n')),
    "speedfactor_huge": dict(vehicles=_bad(attrs=' speedFactor="100"')),
    "speedfactor_negative": dict(vehicles=_bad(attrs=' speedFactor="-1"')),
    "speedfactor_zero": dict(vehicles=_bad(attrs=' speedFactor="0"')),
    "stall_truck": dict(
        vtypes=_vtype("stall", "stall.toml"), vehicles=_bad(vtype="stall"), files={"stall.toml": "stall_bev"}
    ),
    "stop_duration_nan": dict(vehicles=_bad(body=_stop('lane="townA_urban_0" endPos="1000" duration="nan"'))),
    "stop_duration_negative": dict(
        vehicles=_bad(body=_stop('lane="townA_urban_0" endPos="1000" duration="-60"'))
    ),
    "stop_edge_not_on_route": dict(
        vehicles=_bad(body=_stop('lane="motorway_M3_0" endPos="100" duration="60"'))
    ),
    "stop_endpos_beyond": dict(vehicles=_bad(body=_stop('lane="townA_urban_0" endPos="99999" duration="60"'))),
    "stop_endpos_negative_big": dict(
        vehicles=_bad(body=_stop('lane="townA_urban_0" endPos="-99999" duration="60"'))
    ),
    "stop_loading_negative": dict(vehicles=_bad(body=_stop(_URBAN_STOP, "loading_time_s=-100"))),
    "stop_nonexistent_edge": dict(vehicles=_bad(body=_stop('lane="NOPE_0" endPos="10" duration="60"'))),
    "stop_param_nan": dict(vehicles=_bad(body=_stop(_URBAN_STOP, "mass_delta_kg=abc"))),
    "stop_param_nan2": dict(vehicles=_bad(body=_stop(_URBAN_STOP, "mass_delta_kg=nan"))),
    "stops_reverse_order": dict(
        vehicles=_bad(body=_stop('lane="townA_rural_exit_0" endPos="1000" duration="60"') + _stop(_URBAN_STOP))
    ),
    "three_trucks_one_broken": dict(
        good=False,
        vtypes=_vtype("nosuch", "bev-999t"),
        vehicles=vehicle("t1") + vehicle("t2_broken", "nosuch", depart=20) + vehicle("t3", "diesel", depart=40),
    ),
    "toml_typeerror": dict(
        vtypes=_vtype("tomlT", "typeerror.toml"),
        vehicles=_bad(vtype="tomlT"),
        files={"typeerror.toml": "kind_list"},
    ),
    "toml_valueerror": dict(
        vtypes=_vtype("tomlV", "valueerror.toml"),
        vehicles=_bad(vtype="tomlV"),
        files={"valueerror.toml": "ice_curve_strings"},
    ),
    # a truck by its own param: a vehicle of an undefined vType is no truck otherwise (its vClass is unknown)
    "undefined_vtype": dict(vehicles=_bad(vtype="nosuch", body='    <param key="truck_energy.vehicle" '
                                                               'value="bev-40t"/>\n')),
    "unknown_preset": dict(vtypes=_vtype("nosuch", "bev-999t"), vehicles=_bad(vtype="nosuch")),
    "vclass_not_allowed": dict(
        vtypes=_vtype("ped", "bev-40t", 'vClass="pedestrian"'), vehicles=_bad(vtype="ped")
    ),
    "vehicle_no_route": dict(vehicles='  <vehicle id="bad" type="bev" depart="30"/>\n'),
    "vehicle_route_ref_unknown": dict(vehicles='  <vehicle id="bad" type="bev" depart="30" route="ghost"/>\n'),
    "vtype_mass_text": dict(
        vtypes=_vtype("light", "bev-40t", 'vClass="truck" mass="heavy"'), vehicles=_bad(vtype="light")
    ),
    "vtype_mass_too_low": dict(
        vtypes=_vtype("light", "bev-40t", 'vClass="truck" mass="1000"'), vehicles=_bad(vtype="light")
    ),
}

CFG = (
    '<configuration><input><net-file value="{net}"/><route-files value="s.rou.xml"/>'
    '<additional-files value="s.add.xml"/></input></configuration>\n'
)


def write_scenario(sumo: Path, name: str) -> Path:
    s = SCENARIOS[name]
    d = sumo / name
    d.mkdir(parents=True, exist_ok=True)
    vehicles = (GOOD if s.get("good", True) else "") + s.get("vehicles", "")
    rou = s.get("rou", f"<routes>\n{VTYPES}{s.get('vtypes', '')}{vehicles}</routes>\n")
    (d / "s.rou.xml").write_text(rou)
    (d / "s.add.xml").write_text(s.get("add_file", f"<additional>\n{CS}{s.get('add', '')}</additional>\n"))
    net = "../net.xml.gz"
    if "net" in s:
        net, content = s["net"]
        if content is None:  # a gzip stream cut in the middle
            content = NET_SRC.read_bytes()[: NET_SRC.stat().st_size // 2]
        (d / net).write_bytes(content)
    (d / "s.sumocfg").write_text(s.get("cfg", CFG.format(net=net)))
    for fname, stem in s.get("files", {}).items():
        (d / fname).write_text(vehicle_toml(stem))
    return d / "s.sumocfg"


def write_scenarios(sumo: Path) -> None:
    sumo.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(NET_SRC, sumo / "net.xml.gz")
    for name in SCENARIOS:
        write_scenario(sumo, name)
    # shipped scenarios as folders of the work tree (kill.toml, the traffic batches)
    for name in ("intercity-136km", "urban-delivery"):
        if not (sumo / name).exists():
            shutil.copytree(
                ROOT / "networks" / name,
                sumo / name,
                ignore=shutil.ignore_patterns("build", "*.py", "__pycache__"),
            )
    assert gzip.open(sumo / "net.xml.gz").read(5)


# ----------------------------------------------------------------------------- batch specs
def _spec(*lines: str, grid: str = '"drive.pack_count" = [2, 3]') -> str:
    return "\n".join([*lines, "[grid]", grid]) + "\n" if grid is not None else "\n".join(lines) + "\n"


_CYC = 'cycles = ["../cyc/good.csv"]\nvehicles = ["bev-40t"]'
#: the reduced kill spec: 5 pack counts x 5 motor counts x 4 payloads x 2 trucks = 200 cases, 100 units
KILL_CASES = 200
BATCH = {
    "base.toml": _spec('name = "base"', _CYC),
    "unknown_key.toml": _spec(_CYC, 'colour = "red"'),
    "empty_grid.toml": _spec(_CYC, grid=""),
    "no_grid.toml": _spec(_CYC, grid=None),
    "empty_axis.toml": _spec(_CYC, grid='"drive.pack_count" = []'),
    "bad_path.toml": _spec(_CYC, grid='"drive.pack.colour" = [1, 2]'),
    "wrong_type.toml": _spec(_CYC, grid='"drive.pack_count" = [6.5]'),
    "str_value.toml": _spec(_CYC, grid='"chassis.payload_kg" = ["heavy"]'),
    "range_inf.toml": _spec(_CYC, grid='"chassis.payload_kg" = {from = 0, to = 1e12}'),
    "range_step0.toml": _spec(_CYC, grid='"chassis.payload_kg" = {from = 0, to = 10, step = 0}'),
    "range_negstep.toml": _spec(_CYC, grid='"chassis.payload_kg" = {from = 0, to = 10, step = -1}'),
    "range_nan.toml": _spec(_CYC, grid='"chassis.payload_kg" = [nan]'),
    "missing_file.toml": _spec('scenarios = ["nope.sumocfg"]'),
    "unknown_preset.toml": _spec('cycles = ["../cyc/good.csv"]', 'vehicles = ["bev-999t"]'),
    "vehicle_valueerror.toml": _spec(
        'cycles = ["../cyc/good.csv"]',
        'vehicles = ["../veh/ice_curve_strings.toml"]',
        grid='"chassis.payload_kg" = [10000.0, 19300.0]',
    ),
    "not_toml.toml": "this is not toml\n",
    "chunk0.toml": _spec(_CYC, "chunk_size = 0"),
    "traffic_bad.toml": _spec('scenarios = ["../sumo/ok/s.sumocfg"]', 'traffic = "heavy"'),
    "faulty.toml": _spec(_CYC, grid='"drive.pack_count" = [0, 3]\n"chassis.payload_kg" = [19300.0, -50000.0]'),
    "broken_scenario.toml": _spec('scenarios = ["../sumo/edge_unknown/s.sumocfg"]'),
    "broken_scenario_valueerror.toml": _spec(
        'scenarios = ["../sumo/toml_valueerror/s.sumocfg"]', grid='"chassis.payload_kg" = [10000.0, 19300.0]'
    ),
    "scen_toml_typeerror.toml": _spec(
        'scenarios = ["../sumo/toml_typeerror/s.sumocfg"]', grid='"chassis.payload_kg" = [10000.0, 19300.0]'
    ),
    "replay_broken.toml": _spec('scenarios = ["../sumo/edge_unknown/s.sumocfg"]', 'traffic = "replay"'),
    "edit.toml": _spec('name = "edit"', 'cycles = ["../cyc/edit_cycle.csv"]', 'vehicles = ["bev-40t"]'),
    "kill.toml": _spec(
        'name = "kill"',
        'scenarios = ["../sumo/intercity-136km/intercity-136km.sumocfg"]',
        'vehicles = ["bev-80t"]',
        "chunk_size = 2",
        grid='"drive.pack_count" = {from = 6, to = 10}\n"drive.motor_count" = {from = 3, to = 7}\n'
        '"chassis.payload_kg" = [50000.0, 52000.0, 54000.0, 56000.0]',
    ),
    "traffic_replay.toml": _spec(
        'name = "traffic_replay"',
        'traffic = "replay"',
        'scenarios = ["../sumo/intercity-136km/intercity-136km-traffic.sumocfg", '
        '"../sumo/urban-delivery/urban-delivery-traffic.sumocfg"]',
        grid='"chassis.drag_coefficient" = [0.5, 0.55]',
    ),
    "traffic_coupled.toml": _spec(
        'name = "traffic_coupled"',
        'traffic = "coupled"',
        'scenarios = ["../sumo/urban-delivery/urban-delivery-traffic.sumocfg"]',
        grid='"chassis.drag_coefficient" = [0.5, 0.55]',
    ),
}
BAD_BATCH_CYCLES = ("binary.csv", "vdri_one_row.vdri", "latin1.csv", "tiny_dist.csv", "nonincr.csv")


def write_batches(batch: Path) -> None:
    batch.mkdir(parents=True, exist_ok=True)
    for name, text in BATCH.items():
        (batch / name).write_text(text)
    for c in BAD_BATCH_CYCLES:
        (batch / f"cyc_{c}.toml").write_text(
            _spec(f'cycles = ["../cyc/good.csv", "../cyc/{c}"]', 'vehicles = ["bev-40t"]')
        )
    if (batch / "unr.toml").exists():
        (batch / "unr.toml").chmod(0o644)
    shutil.copyfile(batch / "base.toml", batch / "unr.toml")
    (batch / "unr.toml").chmod(0)


# ----------------------------------------------------------------------------- regress folders
_STATIC, _TRAFFIC = "intercity-136km.sumocfg", "intercity-136km-traffic.sumocfg"


def _trucks(d, cfg=_STATIC, mode="none"):
    return d["configurations"][cfg][mode]


def _figs(d, truck="bev_80t", cfg=_STATIC, mode="none"):
    return _trucks(d, cfg, mode)[truck]["figures"]


def _scale(fig: dict, factor: float, **extra):
    fig["expected"] *= factor
    fig.update(extra)


def _shift(fig: dict, delta: float):
    fig["expected"] += delta


def _tamper_traffic(d):
    _scale(_figs(d, cfg=_TRAFFIC, mode="replay")["trip_time_s"], 1.002)


#: folder -> tampering of expected.json (a function of the parsed file, or the new text)
TAMPER = {
    "t_untampered": lambda d: None,
    "t_addfig": lambda d: _figs(d).update(no_such_figure={"expected": 1.0, "rtol": 1e-6, "atol": 1e-6}),
    "t_addtruck": lambda d: _trucks(d).update(ghost_truck=json.loads(json.dumps(_trucks(d)["bev_80t"]))),
    "t_badjson": '{"scenario": "intercity-136km", "configurations": {',
    "t_bool": lambda d: _figs(d)["feasible"].update(expected=False),
    "t_cfgname": lambda d: d["configurations"].update(renamed=d["configurations"].pop(_STATIC)),
    "t_delfig": lambda d: _figs(d).pop("time_on_road_s"),
    "t_deltruck": lambda d: _trucks(d).pop("diesel_80t"),
    "t_empty": "",
    "t_error": lambda d: _trucks(d).update(bev_80t={"error": "tampered: this truck used to fail"}),
    "t_fig_not_dict": lambda d: _figs(d, "diesel_80t").update(fuel_l=77.1),
    "t_fuel_1e-8": lambda d: _scale(_figs(d, "diesel_80t")["fuel_l"], 1 + 1e-8),
    "t_fuel_1pct": lambda d: _scale(_figs(d, "diesel_80t")["fuel_l"], 1.01),
    "t_hugetol": lambda d: _scale(_figs(d, "diesel_80t")["fuel_l"], 2.0, rtol=10.0),
    "t_list": "[]",
    "t_nan": lambda d: _figs(d, "diesel_80t")["fuel_l"].update(expected="nan"),
    "t_negtol": lambda d: _figs(d, "diesel_80t")["fuel_l"].update(rtol=-1.0),
    "t_nocfg": lambda d: d.pop("configurations"),
    "t_node": lambda d: _shift(_figs(d)["nodes[0:cs_service_68km].charging_time_s"], 60.0),
    "t_noexpected": None,
    "t_nullfigs": lambda d: _trucks(d)["bev_80t"].update(figures=None),
    "t_string": lambda d: _figs(d)["kind"].update(expected="hybrid"),
    "t_strval": lambda d: _figs(d, "diesel_80t")["fuel_l"].update(expected="77.1"),
    "t_traffic": _tamper_traffic,
}


def _copy_scenario(dst: Path) -> None:
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(SHIPPED, dst, ignore=shutil.ignore_patterns("build", "*.py", "__pycache__", "README.md"))


def regress_base(work: Path) -> dict:
    """expected.json of the installed package (``regress --update`` on a copy), once per work folder.

    The tamperings apply to fresh figures, so that a drift of the model itself (the shipped
    expected.json, checked by G-installed-*) does not decide the tampering trials.
    """
    base = work / "reg" / "_base"
    if not (base / ".done").exists():
        _copy_scenario(base)
        p = subprocess.run(
            [sys.executable, "-m", "sumo_bridge.cli", "regress", "--update", str(base)],
            capture_output=True,
            text=True,
            cwd=work,
        )
        if p.returncode != 0:
            from .model import failed_step

            raise failed_step("the set-up `truck-energy regress --update` of a copy", p.returncode, p.stderr)
        (base / ".done").write_text("")
    return json.loads((base / "expected.json").read_text())


def regress_folder(work: Path, name: str) -> Path:
    """reg/<name> (TAMPER) or reg2/intercity-136km (name "samename"): a copy with one tampering."""
    d = work / "reg2" / "intercity-136km" if name == "samename" else work / "reg" / name
    tamper = _tamper_traffic if name == "samename" else TAMPER[name]
    _copy_scenario(d)
    path = d / "expected.json"
    if tamper is None:
        path.unlink()
    elif isinstance(tamper, str):
        path.write_text(tamper)
    else:
        data = regress_base(work)
        tamper(data)
        path.write_text(json.dumps(data, indent=1))
    return d


def write_all(work: Path) -> None:
    """sumo/ and batch/ (reg/ folders are written by the trials: regress_folder)."""
    write_scenarios(work / "sumo")
    write_batches(work / "batch")
