"""Tests of sumo_bridge.network and sumo_bridge.cycle on small synthetic networks.

The networks are built with netconvert from plain XML in tmp_path: every
shape point has x,y,z and coordinates are kept (``--offset.disable-normalization``).
"""

from __future__ import annotations

import argparse
import math
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest

from sumo_bridge.cycle import cycle_from_route, plot_cycle
from sumo_bridge.network import (
    RouteStop,
    SumoNetworkWarning,
    load_network,
    resolve_route,
    route_polyline,
)
from vehicle_model.cycle import Node, OperatingCycle
from vehicle_model.errors import InputError
from vehicle_model.grid import STEP_STRETCH_MAX

ROOT = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- helpers
def build_net(tmp_path, name, nodes, edges, *extra, connections=()):
    """netconvert a plain-XML network; nodes: (id, x, y, z); edges, connections: attribute dicts."""
    import sumolib

    nod = tmp_path / f"{name}.nod.xml"
    edg = tmp_path / f"{name}.edg.xml"
    nod.write_text("<nodes>\n" + "\n".join(
        f'  <node id="{i}" x="{x}" y="{y}" z="{z}"/>' for i, x, y, z in nodes) + "\n</nodes>\n")
    lines = []
    for e in edges:
        attrs = " ".join(f'{k}="{v}"' for k, v in e.items())
        lines.append(f"  <edge {attrs}/>")
    edg.write_text("<edges>\n" + "\n".join(lines) + "\n</edges>\n")
    if connections:
        con = tmp_path / f"{name}.con.xml"
        con.write_text("<connections>\n" + "\n".join(
            "  <connection " + " ".join(f'{k}="{v}"' for k, v in c.items()) + "/>"
            for c in connections) + "\n</connections>\n")
        extra = ("-x", str(con), *extra)
    out = tmp_path / f"{name}.net.xml"
    subprocess.run([sumolib.checkBinary("netconvert"), "-n", str(nod), "-e", str(edg), "-o",
                    str(out), "--offset.disable-normalization", "--no-turnarounds",
                    "--no-warnings", *extra], check=True, capture_output=True)
    return out


def netgenerate_grid(out, number, length_m, lanes=2):
    """``netgenerate --grid`` of number x number junctions, blocks of length_m, into ``out``."""
    import sumolib

    subprocess.run([sumolib.checkBinary("netgenerate"), "--grid", "--grid.number", str(number),
                    "--grid.length", str(length_m), "--default.lanenumber", str(lanes), "-o", str(out)],
                   check=True, capture_output=True)
    return out


def shape(points):
    return " ".join(f"{x:.3f},{y:.3f},{z:.3f}" for x, y, z in points)


@pytest.fixture(scope="module")
def ramp_net(tmp_path_factory):
    """1 km flat, 1 km at 4 %, 1 km flat; a 2-lane first edge and a side edge without trucks."""
    tmp = tmp_path_factory.mktemp("ramp")
    nodes = [("A", 0, 0, 0), ("B", 1000, 0, 0), ("C", 2000, 0, 40), ("D", 3000, 0, 40),
             ("X", 3000, 1000, 40), ("Y", 3000, -1000, 40)]
    edges = [
        dict(id="AB", **{"from": "A"}, to="B", numLanes=2, speed=25),
        dict(id="BC", **{"from": "B"}, to="C", speed=22,
             shape=shape([(1000 + 10 * i, 0, 0.4 * i) for i in range(101)])),
        dict(id="CD", **{"from": "C"}, to="D", speed=25),
        dict(id="DX", **{"from": "D"}, to="X", speed=14, disallow="truck"),
        dict(id="DY", **{"from": "D"}, to="Y", speed=14),
    ]
    return build_net(tmp, "ramp", nodes, edges)


@pytest.fixture(scope="module")
def arc_net(tmp_path_factory):
    """300 m straight, a quarter circle of radius 200 m (1 degree points), 300 m straight."""
    tmp = tmp_path_factory.mktemp("arc")
    r, z = 200.0, 10.0
    arc = [(300 + r * math.sin(math.radians(t)), r - r * math.cos(math.radians(t)), z)
           for t in range(0, 91)]
    nodes = [("A", 0, 0, z), ("B", 300, 0, z), ("C", 500, 200, z), ("D", 500, 500, z)]
    edges = [
        dict(id="AB", **{"from": "A"}, to="B", speed=30, spreadType="center"),
        dict(id="BC", **{"from": "B"}, to="C", speed=30, spreadType="center", shape=shape(arc)),
        dict(id="CD", **{"from": "C"}, to="D", speed=30, spreadType="center"),
    ]
    return build_net(tmp, "arc", nodes, edges)


@pytest.fixture(scope="module")
def grid_net(tmp_path_factory):
    """A 4x4 grid of 2-lane streets with elevation (turns have internal junction lanes)."""
    tmp = tmp_path_factory.mktemp("grid")
    nodes, edges = [], []
    for i in range(4):
        for j in range(4):
            nodes.append((f"n{i}{j}", 200 * i, 200 * j, 5 * i + 3 * j))
    for i in range(4):
        for j in range(4):
            for di, dj in ((1, 0), (0, 1), (-1, 0), (0, -1)):
                a, b = i + di, j + dj
                if 0 <= a < 4 and 0 <= b < 4:
                    edges.append(dict(id=f"e{i}{j}_{a}{b}", **{"from": f"n{i}{j}"},
                                      to=f"n{a}{b}", numLanes=2, speed=13.89))
    return build_net(tmp, "grid", nodes, edges)


# --------------------------------------------------------------------------- geometry
def test_ramp_grade_and_elevation(ramp_net):
    c = cycle_from_route(ramp_net, "AB BC CD")
    s = c.distance_m
    interior = (s > 1000 + 80) & (s < 2000 - 80)
    assert np.allclose(c.grade[interior], 0.04, rtol=0.01)
    flat = (s < 1000 - 80) | (s > 2000 + 80)
    assert np.abs(c.grade[flat]).max() < 1e-6
    assert c.elevation_m[0] == pytest.approx(0.0, abs=1e-6)
    assert c.elevation_m[-1] == pytest.approx(40.0, abs=1e-6)
    # the smoothed grades add up to the climb (elevation consistency)
    run = np.diff(c.distance_m) / np.sqrt(1 + c.grade[:-1] ** 2)
    assert np.sum(c.grade[:-1] * run) == pytest.approx(40.0, abs=0.05)
    assert c.speed_ref_mps[0] == 0.0
    assert (c.speed_ref_mps[1:] > 0).all()
    assert set(c.edge_id) >= {"AB", "BC", "CD"}
    assert c.speed_limit_mps[interior].max() == pytest.approx(22.0)


def test_arc_curve_speed(arc_net):
    c = cycle_from_route(arc_net, ["AB", "BC", "CD"])
    pl = route_polyline(load_network(arc_net), ["AB", "BC", "CD"])
    start = pl.edge_start_m("BC")
    end = start + [s.length_m for s in pl.spans if s.edge_id == "BC"][0]
    s = c.distance_m
    interior = (s > start + 40) & (s < end - 40)
    assert interior.sum() > 15
    assert np.allclose(c.speed_curve_mps[interior], math.sqrt(1.5 * 200), rtol=0.015)
    # left turn: positive; the shape is a polygon, so the window's mean curvature varies by a few %
    # with where the grid points fall between its vertices
    assert np.allclose(c.curvature_1pm[interior], 1 / 200, rtol=0.03)
    straight = (s < start - 40) | (s > end + 40)
    assert (c.speed_curve_mps[straight] >= 99).all()
    assert c.speed_ref_mps[interior].max() <= math.sqrt(1.5 * 200) * 1.02


def test_route_length_is_sum_of_lane_lengths(grid_net):
    import sumolib

    ref = sumolib.net.readNet(str(grid_net), withInternal=True)   # sumolib's own reading
    a, b = ref.getEdge("e00_10"), ref.getEdge("e23_33")
    path, cost = ref.getShortestPath(a, b, vClass="truck", withInternal=True)
    ids = [e.getID() for e in path if e.getFunction() == ""]
    net = load_network(grid_net)
    assert resolve_route(net, from_edge="e00_10", to_edge="e23_33", fastest=False) == ids   # sumolib's path
    fast, _t = ref.getFastestPath(a, b, vClass="truck")
    assert resolve_route(net, from_edge="e00_10", to_edge="e23_33") == [e.getID() for e in fast]
    pl = route_polyline(net, ids)
    assert any(s.internal for s in pl.spans)
    assert pl.length_m == pytest.approx(cost, rel=0.005)
    lane_sum = sum(ref.getLane(s.lane_id).getLength() for s in pl.spans)
    assert pl.length_m == pytest.approx(lane_sum, rel=1e-9)
    # the polyline's own 3-D length agrees with SUMO's lane lengths (lane changes excluded)
    seg = np.sqrt(np.diff(pl.x_m) ** 2 + np.diff(pl.y_m) ** 2 + np.diff(pl.z_m) ** 2)
    assert seg.sum() == pytest.approx(pl.length_m, rel=0.005)
    # consecutive lanes are connected in SUMO (or a lane change at the start of an edge)
    for s0, s1 in zip(pl.spans[:-1], pl.spans[1:], strict=True):
        targets = {c.getToLane().getEdge().getID() for c in ref.getLane(s0.lane_id).getOutgoing()}
        targets |= {ref.getLane(c.getViaLaneID()).getEdge().getID()
                    for c in ref.getLane(s0.lane_id).getOutgoing() if c.getViaLaneID()}
        assert s1.edge_id in targets
    c = cycle_from_route(net, from_edge="e00_10", to_edge="e23_33")            # the fastest path's
    fast_pl = route_polyline(net, resolve_route(net, from_edge="e00_10", to_edge="e23_33"))
    assert c.length_m == pytest.approx(fast_pl.length_m, abs=c.step_m)
    assert c.elevation_m[-1] == pytest.approx(3 * 5 + 3 * 3, abs=0.5)
    # shortest paths between every pair of edges of the grid are sumolib's (ties included)
    normal = [e for e in ref.getEdges(withInternal=False)]
    for e1 in normal[::3]:
        for e2 in normal[1::4]:
            want, _cost = ref.getShortestPath(e1, e2, vClass="truck")
            got = net.shortest_path(net.edge_index[e1.getID()], net.edge_index[e2.getID()], "truck")
            assert [net.edge_ids[e] for e in got] == [e.getID() for e in want]
            want, _t = ref.getFastestPath(e1, e2, vClass="truck")
            got = net.shortest_path(net.edge_index[e1.getID()], net.edge_index[e2.getID()], "truck",
                                    fastest=True)
            assert [net.edge_ids[e] for e in got] == [e.getID() for e in want]


@pytest.mark.filterwarnings("ignore::sumo_bridge.network.SumoNetworkWarning")
def test_lane_choice(ramp_net):
    net = load_network(ramp_net)
    # AB_0 (rightmost) has no connection to BC: the walk uses AB_1
    pl = route_polyline(net, "AB BC")
    assert pl.spans[0].lane_id == "AB_1"
    assert route_polyline(net, "AB BC", lane_index=0).spans[0].lane_id == "AB_1"
    assert route_polyline(net, "AB").spans[0].lane_id == "AB_0"
    assert route_polyline(net, "AB", lane_index=1).spans[0].lane_id == "AB_1"
    # a lane index no edge of the route has is an error naming the widest edge (N06/N07)
    with pytest.raises(InputError, match=r"lane index 5 is out of range.*edge 'AB'.*2 lanes"):
        route_polyline(net, "AB", lane_index=5)
    with pytest.raises(InputError, match="lane index must be an integer >= 0"):
        route_polyline(net, "AB", lane_index=-1)


def test_lane_change_is_blended(tmp_path):
    """XA leads to AB_0 only, only AB_2 continues to BC: a 2-lane change on AB."""
    z = 5.0
    nodes = [("X", 0, 0, z), ("A", 500, 0, z), ("B", 1500, 0, z), ("C", 2000, 0, z)]
    edges = [dict(id="XA", **{"from": "X"}, to="A", numLanes=1, speed=25),
             dict(id="AB", **{"from": "A"}, to="B", numLanes=3, speed=25),
             dict(id="BC", **{"from": "B"}, to="C", numLanes=1, speed=25)]
    cons = [dict(**{"from": "XA"}, to="AB", fromLane=0, toLane=0),
            dict(**{"from": "AB"}, to="BC", fromLane=2, toLane=0)]
    p = build_net(tmp_path, "lc", nodes, edges, connections=cons)
    net = load_network(p)
    pl = route_polyline(net, "XA AB BC")
    assert [s.lane_id for s in pl.spans if not s.internal] == ["XA_0", "AB_2", "BC_0"]
    lane_sum = sum(net.lane_length(net.lane_by_id(s.lane_id)) for s in pl.spans)
    assert pl.length_m == pytest.approx(lane_sum, rel=1e-9)
    k = [s.lane_id for s in pl.spans].index("AB_2")
    start = pl.spans[k].start_m
    on_ab = (pl.distance_m >= start) & (pl.distance_m <= pl.spans[k].end_m)
    assert pl.y_m[on_ab][0] == pytest.approx(-8.0)  # continues from the junction lane
    assert np.allclose(pl.y_m[pl.distance_m >= start + 200], -1.6)  # 2 lanes: 200 m
    c = cycle_from_route(net, "XA AB BC")
    # (the junction lane :A_0_0 itself is an S of 6.4 m over 8 m: netconvert's geometry)
    on_blend = (c.distance_m > start + 20) & (c.distance_m < start + 150)
    assert c.speed_curve_mps[on_blend].min() > 30.0  # a blended lane change is not a curve
    assert np.abs(c.grade).max() < 1e-9


# --------------------------------------------------------------------------- stops
def test_stops(ramp_net):
    stops = [RouteStop("BC", 500.0, service_time_s=600, id="depot"),
             RouteStop("CD_0", None, service_time_s=60, id="end"),
             Node(distance_m=200.0, service_time_s=30, id="n")]
    c = cycle_from_route(ramp_net, "AB BC CD", stops=stops)
    pl = route_polyline(load_network(ramp_net), "AB BC CD")
    by_id = {n.id: n for n in c.nodes}
    assert by_id["depot"].distance_m == pytest.approx(pl.edge_start_m("BC") + 500.0)
    assert by_id["end"].distance_m == pytest.approx(pl.length_m)
    for k in c.node_index():
        assert c.speed_ref_mps[k] == 0.0
    zero = c.speed_ref_mps == 0
    assert zero.sum() == 4  # start + 3 stops


def test_stop_on_edge_not_in_route(ramp_net):
    with pytest.raises(InputError, match=r"'s1'.*'DY'"):
        cycle_from_route(ramp_net, "AB BC CD", stops=[RouteStop("DY", 10.0, id="s1")])
    with pytest.raises(InputError, match="outside edge"):
        cycle_from_route(ramp_net, "AB BC CD", stops=[RouteStop("BC", 5000.0, id="s2")])


# --------------------------------------------------------------------------- bad input
def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(InputError, match="nope.net.xml"):
        load_network(tmp_path / "nope.net.xml")
    bad = tmp_path / "bad.net.xml"
    bad.write_text("<net><edge id='x'")
    with pytest.raises(InputError, match="bad.net.xml"):
        load_network(bad)
    gz = tmp_path / "bad.net.xml.gz"
    gz.write_bytes(b"\x1f\x8b\x08garbage")
    with pytest.raises(InputError, match="bad.net.xml.gz"):
        load_network(gz)
    empty = tmp_path / "routes.net.xml"
    empty.write_text("<routes/>")
    with pytest.raises(InputError, match="no edges"):
        load_network(empty)


@pytest.mark.filterwarnings("ignore::sumo_bridge.network.SumoNetworkWarning")
def test_bad_routes(ramp_net):
    net = load_network(ramp_net)
    with pytest.raises(InputError, match="'nowhere'"):
        resolve_route(net, "AB nowhere")
    with pytest.raises(InputError, match="'AB' and 'CD' are not connected"):
        resolve_route(net, "AB CD")
    with pytest.raises(InputError, match="edge 'DX' does not allow vClass truck"):
        resolve_route(net, "CD DX")
    with pytest.raises(InputError, match="'DX'"):
        cycle_from_route(net, from_edge="AB", to_edge="DX")
    assert resolve_route(net, from_edge="AB", to_edge="DY") == ["AB", "BC", "CD", "DY"]
    with pytest.raises(InputError, match="no path"):
        resolve_route(net, from_edge="DY", to_edge="AB")
    with pytest.raises(InputError, match="step_m"):
        cycle_from_route(net, "AB", step_m=0)


def test_flat_network_warns(tmp_path):
    p = build_net(tmp_path, "flat", [("A", 0, 0, 0), ("B", 500, 0, 0)],
                  [dict(id="AB", **{"from": "A"}, to="B", speed=20)])
    with pytest.warns(SumoNetworkWarning, match="no elevation") as rec:
        c = cycle_from_route(p, "AB")
    assert rec[0].filename == __file__  # points at the caller
    assert np.all(c.grade == 0)


def test_grade_clip_warns(tmp_path):
    p = build_net(tmp_path, "steep", [("A", 0, 0, 0), ("B", 300, 0, 0), ("C", 600, 0, 90),
                                      ("D", 900, 0, 90)],
                  [dict(id="AB", **{"from": "A"}, to="B", speed=20),
                   dict(id="BC", **{"from": "B"}, to="C", speed=20),
                   dict(id="CD", **{"from": "C"}, to="D", speed=20)])
    with pytest.warns(SumoNetworkWarning, match=r"clipped.*edge BC"):
        c = cycle_from_route(p, "AB BC CD")
    assert np.abs(c.grade).max() == pytest.approx(0.15)


# --------------------------------------------------------------------------- CLI & plot
def test_cli_cycle(ramp_net, tmp_path, capsys):
    import pandas as pd

    from sumo_bridge import cli_cycle

    parser = argparse.ArgumentParser()
    cli_cycle.add_parser(parser.add_subparsers(dest="command"))
    out, png = tmp_path / "c.csv", tmp_path / "c.png"
    args = parser.parse_args(["cycle", "-n", str(ramp_net), "--from", "AB", "--to", "DY",
                              "--step", "5", "-o", str(out), "--plot", str(png)])
    assert cli_cycle.run(args) == 0
    df = pd.read_csv(out)
    assert list(df.columns) == cli_cycle.CSV_COLUMNS
    # the event-exact grid: no segment longer than the step, stretched above 60 km/h
    # (grid.stretch_step; the CSV has 2 decimals), the grid ends at the route's end, the start
    # from standstill ramps on short segments
    ds = np.diff(df.distance_m.to_numpy())
    assert ds.max() <= 5.0 * STEP_STRETCH_MAX + 0.011 and ds.min() > 0
    whole = cycle_from_route(ramp_net, "AB BC CD DY", step_m=5)
    assert df.distance_m.iloc[-1] == pytest.approx(whole.length_m, abs=0.01)
    assert len(df) == whole.n_points
    assert png.stat().st_size > 10_000
    text = capsys.readouterr().out
    assert "4 edges" in text and "climb 40 m" in text
    with pytest.raises(SystemExit):
        parser.parse_args(["cycle", "-n", "x", "--route", "A", "--from", "B"])
    args = parser.parse_args(["cycle", "-n", str(ramp_net), "--from", "AB"])
    with pytest.raises(InputError, match="--to"):
        cli_cycle.run(args)


def test_plot_cycle_on_vdri(tmp_path):
    c = OperatingCycle.from_vdri(ROOT / "vehicle_model/data/vecto/Urban.vdri")
    plot_cycle(c, tmp_path / "u.png")                  # returns its Figure, writes the PNG
    assert (tmp_path / "u.png").stat().st_size > 10_000


def test_network_cache(ramp_net):
    assert load_network(ramp_net) is load_network(str(ramp_net))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cycle_from_route(ramp_net, "AB BC")


# --------------------------------------------------------------------------- shipped networks
NETS = ROOT / "networks"
LONGHAUL = NETS / "vecto-longhaul"
MONACO = NETS / "monaco"
INTERCITY = NETS / "intercity-136km"


@pytest.mark.skipif(not (LONGHAUL / "vecto-longhaul.net.xml.gz").exists(),
                    reason="networks/vecto-longhaul not built")
def test_vecto_longhaul_reproduces_vdri():
    from sumo_bridge.network import read_vehicle_routes

    veh = read_vehicle_routes(LONGHAUL / "vecto-longhaul.rou.xml")[0]
    c = cycle_from_route(LONGHAUL / "vecto-longhaul.net.xml.gz", veh.edges, stops=veh.stops)
    ref = OperatingCycle.from_vdri(ROOT / "vehicle_model/data/vecto/LongHaul.vdri")
    assert c.length_m == pytest.approx(ref.length_m, abs=2 * c.step_m)
    # both grids are event-exact (stops, speed changes, the driver's corners): compare as
    # functions of distance
    z_c = np.interp(ref.distance_m, c.distance_m, c.elevation_m)
    rms = np.sqrt(np.mean((z_c - ref.elevation_m) ** 2))
    assert rms < 1.0
    # speed limits: equal away from VECTO's speed changes (the SUMO edges break within a
    # metre of the row where the target changes)
    k_jump = np.flatnonzero(np.abs(np.diff(ref.speed_limit_mps)) > 0.01)
    jumps = np.concatenate([ref.distance_m[k_jump], ref.distance_m[k_jump + 1]])
    away = np.min(np.abs(ref.distance_m[:, None] - jumps[None, :]), axis=1) > 2.0
    lim_c = c.speed_limit_mps[np.clip(np.searchsorted(c.distance_m, ref.distance_m), 0,
                                      c.n_points - 1)]
    assert np.abs(lim_c - ref.speed_limit_mps)[away].max() < 0.01
    # the reference speed (anticipation on the same events) agrees within 0.5 m/s
    v_c = np.interp(ref.distance_m, c.distance_m, c.speed_ref_mps)
    assert np.abs(v_c - ref.speed_ref_mps)[away].max() < 0.5
    assert len(c.nodes) == len(ref.nodes)
    for a, b in zip(c.nodes, ref.nodes, strict=True):
        assert a.distance_m == pytest.approx(b.distance_m, abs=c.step_m)
        assert a.service_time_s == b.service_time_s


def _monaco_routes():
    from sumo_bridge.network import read_vehicle_routes

    return read_vehicle_routes(MONACO / "monaco-trucks.rou.xml")


@pytest.mark.skipif(not (MONACO / "monaco-trucks.rou.xml").exists()
                    or not (MONACO / "monaco.net.xml.gz").exists(),
                    reason="networks/monaco not built")
def test_monaco_truck_routes():
    """Every Monaco truck route gives a valid cycle (all 60 routes take ~3 s)."""
    net = load_network(MONACO / "monaco.net.xml.gz")
    routes = _monaco_routes()
    assert len(routes) >= 3
    for veh in routes:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SumoNetworkWarning)  # Monaco is steep: clipped
            c = cycle_from_route(net, veh.edges, stops=veh.stops, name=veh.id)
        assert np.abs(c.grade).max() <= 0.15 + 1e-12, veh.id
        stop = np.zeros(c.n_points, dtype=bool)
        stop[0] = True
        stop[c.node_index()] = True
        v = c.speed_ref_mps
        assert np.isfinite(v).all() and (v[~stop] > 0).all(), veh.id
        assert np.isfinite(c.speed_curve_mps).all() and (c.speed_curve_mps > 0).all()
        assert c.elevation_m.max() - c.elevation_m.min() < 700, veh.id


@pytest.mark.skipif(not (INTERCITY / "intercity-136km.net.xml.gz").exists(),
                    reason="networks/intercity-136km not built")
def test_intercity_route_and_stops():
    from sumo_bridge.network import read_vehicle_routes

    veh = read_vehicle_routes(INTERCITY / "intercity-136km.rou.xml",
                              [INTERCITY / "intercity-136km.add.xml"])[0]
    c = cycle_from_route(INTERCITY / "intercity-136km.net.xml.gz", veh.edges, stops=veh.stops)
    assert c.length_m == pytest.approx(136_000, rel=0.01)
    assert [n.id for n in c.nodes] == [veh.stops[0].id, veh.stops[1].id]
    assert c.nodes[0].charger_power_w > 0 and c.nodes[0].mass_delta_kg < 0
    assert c.nodes[0].distance_m == pytest.approx(68_000, rel=0.01)


# --------------------------------------------------------------------------- map routes
@pytest.mark.filterwarnings("ignore::sumo_bridge.network.SumoNetworkWarning")
def test_map_routes_of_trips_and_flows(tmp_path):
    """Trucks given as <trip>/<flow> (routed by SUMO's duarouter) get a route on the HTML map: the
    driven part (departPos .. arrivalPos) of their resolved edges, distances as the cycle's."""
    from sumo_bridge.report_html.sections import sections_from_scenario
    from sumo_bridge.scenario import evaluate_scenario, load_scenario

    netgenerate_grid(tmp_path / "g.net.xml", 3, 200, lanes=1)
    (tmp_path / "d.rou.xml").write_text(
        '<routes><vType id="lkw" vClass="truck">'
        '<param key="truck_energy.vehicle" value="conventional-40t-vecto"/></vType>'
        '<trip id="t" type="lkw" depart="0" from="A0A1" to="C1C2" departPos="30" arrivalPos="50"/>'
        '<flow id="f" type="lkw" begin="0" end="20" number="2" from="A0B0" to="C0C1"/></routes>')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SumoNetworkWarning)
        scn = load_scenario(net_file=tmp_path / "g.net.xml", route_files=[tmp_path / "d.rou.xml"])
        trucks, _net = sections_from_scenario(scn, evaluate_scenario(scn, trace=False))
    assert sorted(t.truck_id for t in trucks) == ["f.0", "f.1", "t"]
    for t, case in zip(trucks, scn.trucks, strict=True):
        x, y, d = t.route_xy
        pl = route_polyline(load_network(scn.net_file), list(case.edges))
        assert d[0] == 0.0 and d[-1] == pytest.approx(case.cycle.length_m, abs=case.cycle.step_m)
        assert np.all(np.diff(d) >= 0)
        # the first point is the departure position on the walked route
        assert x[0] == pytest.approx(np.interp(case.start_m, pl.distance_m, pl.x_m))
        assert y[-1] == pytest.approx(np.interp(case.end_m, pl.distance_m, pl.y_m))
    trip = next(c for c in scn.trucks if c.id == "t")
    assert trip.start_m == pytest.approx(30.0)


@pytest.mark.parametrize("name", ["monaco", "urban-delivery"])
def test_default_grid_converged_on_sumo_routes(name):
    """Issue 12: the default (10 m, event-exact) grid within 0.5 % of a 0.5 m grid on a SUMO
    scenario's trucks (curves, junction turns, stops; docs/validation.md, "SUMO routes")."""
    from sumo_bridge.resources import main_configuration
    from sumo_bridge.scenario import evaluate_scenario, load_scenario

    cfg = main_configuration(NETS / name)
    out = {}
    for step in (10.0, 0.5):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scn = load_scenario(configuration_file=cfg, step_m=step)
            out[step] = {ev.id: ev.result.summary for ev in evaluate_scenario(scn, trace=False)}
    assert out[10.0].keys() == out[0.5].keys() and out[10.0]
    for tid, a in out[10.0].items():
        b = out[0.5][tid]
        for key in ("fuel_l", "electric_energy_kwh", "trip_time_s"):
            if b.get(key):
                assert a[key] == pytest.approx(b[key], rel=0.005), (tid, key)
