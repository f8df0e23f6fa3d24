"""Build a one-road SUMO network that reproduces a VECTO distance cycle (``.vdri``).

Used by ``networks/vecto-*/build.py``.

What is reproduced
------------------
* **Elevation**: VDRI rows are sparse; a row's gradient ``<grad>`` [%] holds
  on ``[s_k, s_k+1)``. With ``g = grad/100`` (rise/run, positive uphill) and
  ``ds`` the distance *along the road*, ``dz = ds*sin(atan g)`` and the
  horizontal advance is ``dx = ds*cos(atan g)``. netconvert's lane length is
  3-D, so the lane length equals the VECTO distance. This is the same
  integration as ``vehicle_model.cycle.OperatingCycle.from_vdri``
  (``dz = ds*g/sqrt(1+g^2)``); z = 0 m at the start of the cycle.
* **Speed limit**: each edge's speed is the VECTO target speed ``<v>`` on it;
  edges are split where the target speed changes. A target of 0 (a stop row)
  keeps the previous speed (the standstill is the ``<stop>``). Speed segments
  shorter than ``MIN_EDGE_M`` are absorbed by the preceding edge (they keep
  its speed) to avoid metre-long edges; the README of each scenario states
  how many.
* **Stops**: every row with ``<stop> > 0`` becomes a SUMO ``<stop lane=...
  endPos=... duration=...>`` (duration = VECTO stop time) and a row of
  ``<name>.stops.csv`` (``distance_m`` from the start of the cycle,
  ``duration_s``).

The road is a straight line along +x (no curvature speed limits), one lane,
open to all vehicle classes, shape points every ``SHAPE_STEP_M`` metres.
Junctions are built without internal lanes (``--no-internal-links``): on a
straight one-lane road they would be 0 m long, but SUMO counts each as 0.1 m
of travelled distance.
"""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _netlib as nl  # noqa: E402

MIN_EDGE_M = 10.0
SHAPE_STEP_M = 25.0


def read_vdri(path: Path):
    text = path.read_text(encoding="utf-8-sig")
    rows = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    header = [h.strip().strip("<>").lower() for h in rows[0].split(",")]
    data = [[float(x) for x in ln.split(",")[: len(header)]] for ln in rows[1:]]
    col = {h: i for i, h in enumerate(header)}
    s = [r[col["s"]] for r in data]
    v = [r[col["v"]] for r in data]
    g = [r[col["grad"]] / 100.0 for r in data]
    stop = [r[col["stop"]] for r in data] if "stop" in col else [0.0] * len(s)
    s0 = s[0]
    return [x - s0 for x in s], v, g, stop


class Profile:
    """Exact (piecewise-linear) x(s), z(s) of the VDRI gradient profile."""

    def __init__(self, s, g):
        self.s = s
        self.g = g
        self.x = [0.0]
        self.z = [0.0]
        for k in range(len(s) - 1):
            ds = s[k + 1] - s[k]
            th = math.atan(g[k])
            self.x.append(self.x[-1] + ds * math.cos(th))
            self.z.append(self.z[-1] + ds * math.sin(th))

    def at(self, d: float):
        import bisect

        k = min(max(bisect.bisect_right(self.s, d) - 1, 0), len(self.s) - 2)
        ds = d - self.s[k]
        th = math.atan(self.g[k])
        return self.x[k] + ds * math.cos(th), self.z[k] + ds * math.sin(th)


def speed_segments(s, v):
    """[(start_m, end_m, speed_kmh)], split where the (non-zero) target changes."""
    vv = []
    last = next(x for x in v if x > 0)
    for x in v:
        if x > 0:
            last = x
        vv.append(last)
    segs = []
    start = 0.0
    for k in range(1, len(s)):
        if vv[k] != vv[k - 1]:
            segs.append([start, s[k], vv[k - 1]])
            start = s[k]
    segs.append([start, s[-1], vv[-1]])
    n_raw = len(segs)
    # absorb short segments into the previous one (the first into the next)
    out = []
    absorbed = 0.0
    n_abs = 0
    for a, b, sp in segs:
        if out and b - a < MIN_EDGE_M:
            out[-1][1] = b
            absorbed += b - a
            n_abs += 1
        else:
            out.append([a, b, sp])
    if len(out) > 1 and out[0][1] - out[0][0] < MIN_EDGE_M:
        absorbed += out[0][1] - out[0][0]
        n_abs += 1
        out[1][0] = out[0][0]
        del out[0]
    merged = []
    for seg in out:
        if merged and merged[-1][2] == seg[2]:
            merged[-1][1] = seg[1]
        else:
            merged.append(seg)
    return merged, n_raw, n_abs, absorbed


def edge_id(a: float, sp: float) -> str:
    return f"km{a / 1000:07.3f}_{sp:g}kmh"


def build(name: str, vdri_name: str, scenario_dir: Path, title: str) -> dict:
    vdri = nl.VECTO_DIR / vdri_name
    s, v, g, stop = read_vdri(vdri)
    prof = Profile(s, g)
    segs, n_raw, n_abs, absorbed = speed_segments(s, v)

    build_dir = nl.prepare_build_dir(scenario_dir)
    nodes, edges = [], []
    for i, (a, b, _sp) in enumerate(segs):
        if i == 0:
            x, z = prof.at(a)
            nodes.append(dict(id=f"n_km{a / 1000:07.3f}", x=x, y=0.0, z=z, type="priority"))
        x, z = prof.at(b)
        nodes.append(dict(id=f"n_km{b / 1000:07.3f}", x=x, y=0.0, z=z, type="priority"))
    nodes[0]["type"] = nodes[-1]["type"] = "dead_end"
    for i, (a, b, sp) in enumerate(segs):
        n = max(1, math.ceil((b - a) / SHAPE_STEP_M - 1e-9))
        pts = []
        for j in range(n + 1):
            d = a + (b - a) * j / n
            x, z = prof.at(d)
            pts.append((x, 0.0, z))
        edges.append({"id": edge_id(a, sp), "from": nodes[i]["id"], "to": nodes[i + 1]["id"],
                      "numLanes": 1, "speed": sp / 3.6, "shape": pts})
    net_gz = nl.build_plain_net(build_dir, scenario_dir, name, nodes, edges, [
        "--no-turnarounds", "true", "--geometry.remove", "false",
        # no junction-internal lanes: SUMO gives each (0 m long) internal lane a length of
        # 0.1 m, which would add 0.1 m per edge boundary (65 m on UrbanDelivery) to the
        # distance a vehicle travels, but not to the 3-D polyline.
        "--no-internal-links", "true",
    ])

    # distances along the built route (edge lanes + internal via lanes)
    import sumolib

    net = sumolib.net.readNet(str(net_gz), withInternal=True)
    edge_ids = [e["id"] for e in edges]
    start_of = {}
    dist = 0.0
    for k, eid in enumerate(edge_ids):
        e = net.getEdge(eid)
        start_of[eid] = dist
        dist += e.getLanes()[0].getLength()
        if k + 1 < len(edge_ids):
            via = e.getConnections(net.getEdge(edge_ids[k + 1]))[0].getViaLaneID()
            while via:
                lane = net.getLane(via)
                dist += lane.getLength()
                cons = lane.getOutgoing()
                via = cons[0].getViaLaneID() if cons else ""
    route_len = dist

    stops = []
    for sk, t in zip(s, stop, strict=True):
        if t <= 0:
            continue
        # the edge that contains distance sk (a < sk <= b); s = 0 is on the first edge
        k = next((i for i, (a, b, _) in enumerate(segs) if a < sk <= b), 0)
        eid = edge_ids[k]
        lane_len = net.getEdge(eid).getLanes()[0].getLength()
        pos = min(max(sk - start_of[eid], 0.1), lane_len)
        stops.append((sk, t, f"{eid}_0", pos))

    with open(scenario_dir / f"{name}.stops.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["distance_m", "duration_s", "lane", "end_pos_m"])
        for sk, t, lane, pos in stops:
            w.writerow([f"{sk:.1f}", f"{t:g}", lane, f"{pos:.2f}"])

    def stop_elems():
        return [nl.stop_xml(lane=lane, end_pos=pos, duration=t,
                            comment=f"VECTO stop at s = {sk:.0f} m, {t:g} s")
                for sk, t, lane, pos in stops]

    vtypes = [nl.vtype_xml("conventional-40t-vecto"), nl.vtype_xml("bev-40t")]
    vehicles = [
        nl.vehicle_xml("diesel_40t", "conventional-40t-vecto", 0, edge_ids, stop_elems(),
                       depart_pos="0"),
        nl.vehicle_xml("bev_40t", "bev-40t", 300, edge_ids, stop_elems(), depart_pos="0"),
    ]
    nl.write_routes(scenario_dir / f"{name}.rou.xml", vtypes, vehicles,
                    header=f"{title}: the road of VECTO {vdri_name}, stops = VECTO stop rows. "
                    "Generated by build.py.")
    nl.write_sumocfg(scenario_dir / f"{name}.sumocfg", f"{name}.net.xml.gz", [f"{name}.rou.xml"])

    zs = [n["z"] for n in nodes]
    info = dict(name=name, vdri=vdri_name, vdri_length_m=s[-1], route_length_m=route_len,
                edges=len(edges), speed_segments_raw=n_raw, absorbed=n_abs,
                absorbed_m=absorbed, z_min=min(zs), z_max=max(zs), z_end=zs[-1],
                stops=len(stops))
    print(info)
    return info
