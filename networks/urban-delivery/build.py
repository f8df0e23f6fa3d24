"""Build the ``urban-delivery`` scenario: a small hilly city grid with a depot.

Run from the repository root::

    python networks/urban-delivery/build.py

* Grid of 7 x 7 junctions (6 x 6 blocks of 200 m), node ``c<i>r<j>`` at
  x = 200 i, y = 200 j (column i, row j). Every street is two-way; edge ids
  are ``c<i>r<j>_to_c<k>r<l>``.
* Arterials: row 3 ("Main Street", east-west) and column 3 ("Market Avenue",
  north-south): 2 lanes per direction, 50 km/h. The outer ring (rows/columns
  0 and 6): 1 lane, 50 km/h. All other streets: 1 lane, 30 km/h.
* Traffic lights (``type="traffic_light"``, netconvert's static programs) at
  every junction on an arterial with four arms (9 in the grid, plus c0r3
  where the depot road joins).
* Depot: a logistics park 3.5 km west of the grid, reached by the two-way
  ``depot_road_out`` / ``depot_road_in`` (1 lane, 50 km/h) and a 150 m yard
  edge ``depot_yard_out`` / ``depot_yard_in`` ending at the dead-end node
  ``depot`` (where trucks turn round). A 150 kW charging station
  ``cs_depot`` is on ``depot_yard_in_0``.
* Terrain: z(x, y) = 40 m + 0.5 % tilt + a 22 m Gaussian hill (sigma 380 m)
  over the city + a 15 m hump on the depot road; grades up to ~4 %. Every
  shape point (every 20 m) carries z.
* Routes: a two-loop delivery tour (loop 1: 3 stops near the west side,
  back to the depot for a 45 min break/charge, loop 2: 5 stops criss-crossing
  the city), built with sumolib shortest paths for vClass truck.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
import _netlib as nl  # noqa: E402

NAME = "urban-delivery"
N = 7
BLOCK_M = 200.0
DEPOT_ROAD_M = 3500.0
YARD_M = 150.0
SHAPE_STEP_M = 20.0
ART = 3  # index of the arterial row and column


def terrain(x: float, y: float) -> float:
    hill = 22.0 * math.exp(-((x - 700.0) ** 2 + (y - 800.0) ** 2) / (2 * 380.0**2))
    hump = 15.0 * math.exp(-((x + 1800.0) ** 2) / (2 * 400.0**2)) if x < 0 else 0.0
    return 40.0 + 0.005 * x + hill + hump


def nid(i: int, j: int) -> str:
    return f"c{i}r{j}"


def line(p, q):
    (x0, y0), (x1, y1) = p, q
    n = max(1, math.ceil(math.hypot(x1 - x0, y1 - y0) / SHAPE_STEP_M))
    return [(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n,
             terrain(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n)) for k in range(n + 1)]


def street_class(i0, j0, i1, j1):
    """(numLanes, speed km/h, priority, kind)."""
    if (j0 == j1 == ART) or (i0 == i1 == ART):
        return 2, 50, 3, "arterial"
    if (j0 == j1 and j0 in (0, N - 1)) or (i0 == i1 and i0 in (0, N - 1)):
        return 1, 50, 2, "ring"
    return 1, 30, 1, "residential"


def build_net():
    nodes, edges = [], []
    pos = {}
    for i in range(N):
        for j in range(N):
            x, y = i * BLOCK_M, j * BLOCK_M
            pos[nid(i, j)] = (x, y)
            on_art = i == ART or j == ART
            four_arms = (0 < i < N - 1 and 0 < j < N - 1) or (i, j) == (0, ART)
            typ = "traffic_light" if on_art and four_arms else "priority"
            nodes.append(dict(id=nid(i, j), x=x, y=y, z=terrain(x, y), type=typ))
    y_d = ART * BLOCK_M
    for name, x in (("depot_gate", -DEPOT_ROAD_M), ("depot", -DEPOT_ROAD_M - YARD_M)):
        pos[name] = (x, y_d)
        nodes.append(dict(id=name, x=x, y=y_d, z=terrain(x, y_d),
                          type="dead_end" if name == "depot" else "priority"))

    def add(a, b, lanes, speed, prio, eid=None):
        edges.append({"id": eid or f"{a}_to_{b}", "from": a, "to": b, "numLanes": lanes,
                      "speed": speed / 3.6, "priority": prio, "shape": line(pos[a], pos[b])})

    for i in range(N):
        for j in range(N):
            for di, dj in ((1, 0), (0, 1)):
                k, m = i + di, j + dj
                if k >= N or m >= N:
                    continue
                lanes, speed, prio, _ = street_class(i, j, k, m)
                add(nid(i, j), nid(k, m), lanes, speed, prio)
                add(nid(k, m), nid(i, j), lanes, speed, prio)
    add("depot", "depot_gate", 1, 30, 1, "depot_yard_out")
    add("depot_gate", "depot", 1, 30, 1, "depot_yard_in")
    add("depot_gate", nid(0, ART), 1, 50, 2, "depot_road_out")
    add(nid(0, ART), "depot_gate", 1, 50, 2, "depot_road_in")
    return nodes, edges


# (edge, endPos fraction of the lane, mass delta kg, loading time s)
LOOP1 = [
    ("c1r4_to_c2r4", 0.6, -2500, 480),
    ("c2r5_to_c1r5", 0.5, -2000, 420),
    ("c1r1_to_c1r2", 0.6, -3000, 600),
]
LOOP2 = [
    ("c5r5_to_c6r5", 0.5, -2200, 420),
    ("c1r0_to_c2r0", 0.6, -2500, 480),
    ("c6r4_to_c6r5", 0.5, -2000, 360),
    ("c0r5_to_c0r6", 0.5, -2600, 540),
    ("c5r0_to_c6r0", 0.5, -2000, 360),
]
STOP_DURATION_S = 600
DEPOT_STOP_S = 2700
BEV_SOC_INITIAL = 0.135


def main():
    nodes, edges = build_net()
    build_dir = nl.prepare_build_dir(HERE)
    net_gz = nl.build_plain_net(build_dir, HERE, NAME, nodes, edges, [
        "--no-turnarounds.except-deadend", "true", "--geometry.remove", "false",
        "--tls.default-type", "static", "--junctions.corner-detail", "5",
    ])

    import sumolib

    net = sumolib.net.readNet(str(net_gz))
    truck = "truck"

    def path(a, b):
        edges_, _cost = net.getShortestPath(net.getEdge(a), net.getEdge(b), vClass=truck)
        if not edges_:
            raise SystemExit(f"no truck path {a} -> {b}")
        return [e.getID() for e in edges_]

    route = ["depot_yard_out"]
    legs = [e for e, *_ in LOOP1] + ["depot_yard_in", "depot_yard_out"] + \
           [e for e, *_ in LOOP2] + ["depot_yard_in"]
    for nxt in legs:
        if nxt == "depot_yard_out" and route[-1] == "depot_yard_in":
            route.append(nxt)  # turn round at the dead end
            continue
        route += path(route[-1], nxt)[1:]
    for a, b in zip(route[:-1], route[1:], strict=True):
        if not net.getEdge(a).getConnections(net.getEdge(b)):
            raise SystemExit(f"route not connected: {a} -> {b}")

    yard_len = net.getEdge("depot_yard_in").getLanes()[0].getLength()
    nl.write_additional(HERE / f"{NAME}.add.xml", [
        "    <!-- 150 kW depot charger at the end of the yard -->",
        nl.charging_station_xml("cs_depot", "depot_yard_in_0", 30.0, yard_len - 5.0, 150_000,
                                0.95, name="depot charger"),
    ])

    def stops():
        out = []
        for k, (e, frac, dm, tl) in enumerate(LOOP1 + LOOP2, start=1):
            lane = f"{e}_0"
            end_pos = round(net.getLane(lane).getLength() * frac, 1)
            out.append(nl.stop_xml(lane=lane, end_pos=end_pos,
                                   duration=STOP_DURATION_S, mass_delta_kg=dm, loading_time_s=tl,
                                   comment=f"delivery stop {k}: unload {-dm} kg (kerbside)",
                                   parking=True))
            if k == len(LOOP1):
                out.append(nl.stop_xml(charging_station="cs_depot", duration=DEPOT_STOP_S,
                                       comment="back at the depot: 45 min break, charge (BEV)"))
        return out

    vtypes = [nl.vtype_xml("conventional-40t-vecto"),
              nl.vtype_xml("bev-40t", params={"truck_energy.soc_initial": f"{BEV_SOC_INITIAL}"})]
    vehicles = [nl.vehicle_xml("diesel_40t", "conventional-40t-vecto", 0, route, stops(),
                               depart_pos="0"),
                nl.vehicle_xml("bev_40t", "bev-40t", 60, route, stops(), depart_pos="0")]
    nl.write_routes(HERE / f"{NAME}.rou.xml", vtypes, vehicles,
                    header="Two 40 t trucks (diesel, BEV), the same two-loop tour: depot -> "
                    "3 stops -> depot (break, BEV charges) -> 5 stops -> depot. "
                    "Generated by build.py.")
    nl.write_sumocfg(HERE / f"{NAME}.sumocfg", f"{NAME}.net.xml.gz", [f"{NAME}.rou.xml"],
                     [f"{NAME}.add.xml"])

    lens = {e.getID(): e.getLength() for e in net.getEdges()}
    i_dep = route.index("depot_yard_in")
    print(dict(name=NAME, edges=len(net.getEdges()), route_edges=len(route),
               tour_m=round(sum(lens[e] for e in route)),
               loop1_m=round(sum(lens[e] for e in route[: i_dep + 1])),
               loop2_m=round(sum(lens[e] for e in route[i_dep + 1:])),
               z_min=round(min(n["z"] for n in nodes), 1),
               z_max=round(max(n["z"] for n in nodes), 1),
               tls=sum(n["type"] == "traffic_light" for n in nodes)))


if __name__ == "__main__":
    main()
