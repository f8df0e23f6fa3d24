"""Build the ``intercity-136km`` scenario (a synthetic 136 km intercity road).

Run from the repository root::

    python networks/intercity-136km/build.py

A two-lane road (one lane per direction, every edge has its reverse ``-<id>``)
from a depot (0 km) through a service node at 68 km to a destination at
136 km, in the spirit of Fig. 2 of the model report: urban / rural / motorway
speed limits for trucks (50 / 70-80 / 90 km/h), curves of known radius and
climbs/descents of 3-6 %. Everything here is deterministic (no random numbers).

Geometry
--------
* Chainage ``c`` is the *horizontal* distance along the road centre line.
  The heading is integrated from the curvature table ``CURVES`` (circular arcs
  of radius R, straight elsewhere) at 5 m resolution.
* The grade table ``GRADES`` (rise/run, positive uphill) is smoothed with a
  400 m moving average (a vertical curve), and the elevation is its integral.
* Shape points every 10 m on arcs, 50 m elsewhere, each with x, y, z.
* Edges end at every speed-limit change and at the depot / service /
  destination nodes, which get their own short edges (``depot``,
  ``service_68km``, ``destination``) so that stops can be placed on them.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
import _netlib as nl  # noqa: E402

NAME = "intercity-136km"

# (start_km, end_km, truck speed limit km/h, edge id)
ZONES = [
    (0.0, 0.3, 50, "depot"),
    (0.3, 2.5, 50, "townA_urban"),
    (2.5, 6.0, 70, "townA_rural_exit"),
    (6.0, 28.0, 90, "motorway_M1"),
    (28.0, 34.0, 80, "valley_road"),
    (34.0, 46.0, 70, "mountain_pass"),
    (46.0, 64.0, 90, "motorway_M2"),
    (64.0, 66.0, 70, "townB_rural_entry"),
    (66.0, 67.7, 50, "townB_urban_west"),
    (67.7, 68.0, 50, "service_68km"),
    (68.0, 70.0, 50, "townB_urban_east"),
    (70.0, 72.0, 70, "townB_rural_exit"),
    (72.0, 100.0, 90, "motorway_M3"),
    (100.0, 110.0, 80, "hill_road"),
    (110.0, 118.0, 70, "ridge_road"),
    (118.0, 132.0, 90, "motorway_M4"),
    (132.0, 135.7, 50, "townC_urban"),
    (135.7, 136.0, 50, "destination"),
]

# (start_km, arc length m, radius m, +1 left / -1 right)
CURVES = [
    (1.0, 200, 150, +1),
    (4.0, 400, 400, -1),
    (8.0, 800, 600, -1),
    (15.0, 600, 800, +1),
    (22.0, 700, 1000, -1),
    (29.0, 500, 400, +1),
    (31.0, 400, 300, -1),
    (35.0, 300, 200, +1),
    (36.0, 250, 150, -1),
    (37.5, 200, 150, +1),
    (39.0, 300, 250, -1),
    (41.0, 350, 250, +1),
    (43.0, 300, 200, -1),
    (44.5, 250, 300, +1),
    (55.0, 1000, 1000, +1),
    (66.5, 150, 150, -1),
    (78.0, 700, 600, -1),
    (90.0, 900, 800, +1),
    (102.0, 500, 600, -1),
    (105.0, 400, 450, +1),
    (108.0, 300, 350, -1),
    (111.0, 300, 250, +1),
    (113.0, 350, 300, -1),
    (116.0, 300, 200, +1),
    (125.0, 800, 900, -1),
    (134.0, 200, 150, +1),
]

# (start_km, end_km, grade %) -- 0 % elsewhere; smoothed afterwards
GRADES = [
    (0.0, 6.0, 0.5),
    (10.0, 13.0, 4.0),
    (13.0, 16.0, -1.0),
    (20.0, 22.0, -2.0),
    (24.0, 27.0, 1.5),
    (29.0, 33.0, 1.0),
    (34.0, 37.0, 6.0),
    (37.0, 39.0, 2.0),
    (40.0, 44.0, -5.0),
    (44.0, 46.0, -2.0),
    (50.0, 53.0, 3.0),
    (56.0, 59.0, -3.0),
    (60.0, 64.0, -1.5),
    (72.0, 76.0, 1.0),
    (76.0, 81.0, 3.0),
    (84.0, 88.0, -4.0),
    (92.0, 95.0, -1.0),
    (95.0, 99.0, 2.0),
    (101.0, 104.0, 1.0),
    (104.0, 106.0, -2.5),
    (110.0, 112.5, 5.0),
    (112.5, 114.0, 1.0),
    (114.0, 116.0, -3.0),
    (120.0, 126.0, -3.5),
    (128.0, 132.0, -1.0),
]

Z0_M = 180.0
RES_M = 5.0
SMOOTH_M = 400.0
LENGTH_M = 136_000.0


def centreline():
    """Arrays (lists) of chainage, x, y, z, curvature at RES_M resolution."""
    n = int(LENGTH_M / RES_M) + 1
    c = [i * RES_M for i in range(n)]
    kappa = [0.0] * n
    for start_km, arc, radius, side in CURVES:
        for i in range(int(start_km * 1000 / RES_M), int((start_km * 1000 + arc) / RES_M)):
            kappa[i] = side / radius
    g_raw = [0.0] * n
    for a, b, gp in GRADES:
        for i in range(int(a * 1000 / RES_M), min(n, int(b * 1000 / RES_M))):
            g_raw[i] = gp / 100.0
    half = int(SMOOTH_M / RES_M / 2)
    pre = [0.0]
    for v in g_raw:
        pre.append(pre[-1] + v)
    g = []
    for i in range(n):
        lo, hi = max(0, i - half), min(n, i + half + 1)
        g.append((pre[hi] - pre[lo]) / (hi - lo))
    x, y, z, th = [0.0], [0.0], [Z0_M], 0.0
    for i in range(n - 1):
        th_mid = th + 0.5 * kappa[i] * RES_M
        x.append(x[-1] + RES_M * math.cos(th_mid))
        y.append(y[-1] + RES_M * math.sin(th_mid))
        z.append(z[-1] + RES_M * g[i])
        th += kappa[i] * RES_M
    return c, x, y, z, kappa


def main():
    c, x, y, z, kappa = centreline()
    nodes, edges = [], []
    idx = lambda km: int(round(km * 1000 / RES_M))  # noqa: E731

    node_ids = []
    bounds = [ZONES[0][0]] + [zn[1] for zn in ZONES]
    for km in bounds:
        i = idx(km)
        nid = f"n{km:05.1f}km"
        node_ids.append(nid)
        nodes.append(dict(id=nid, x=x[i], y=y[i], z=z[i], type="priority"))
    nodes[0]["type"] = nodes[-1]["type"] = "dead_end"

    for k, (a_km, b_km, speed, eid) in enumerate(ZONES):
        i0, i1 = idx(a_km), idx(b_km)
        pts = []
        i = i0
        while i < i1:
            pts.append((x[i], y[i], z[i]))
            i += 2 if (kappa[i] != 0 or (i + 10 <= i1 and any(kappa[i:i + 10]))) else 10
        pts.append((x[i1], y[i1], z[i1]))
        common = dict(numLanes=1, speed=speed / 3.6, priority=3 if speed >= 90 else 2)
        edges.append({"id": eid, "from": node_ids[k], "to": node_ids[k + 1], **common,
                      "shape": pts})
        edges.append({"id": f"-{eid}", "from": node_ids[k + 1], "to": node_ids[k], **common,
                      "shape": pts[::-1]})

    build_dir = nl.prepare_build_dir(HERE)
    net_gz = nl.build_plain_net(build_dir, HERE, NAME, nodes, edges, [
        "--no-turnarounds", "true", "--geometry.remove", "false",
    ])

    import sumolib

    net = sumolib.net.readNet(str(net_gz), withInternal=True)
    service_len = net.getEdge("service_68km").getLanes()[0].getLength()
    dest_len = net.getEdge("destination").getLanes()[0].getLength()

    nl.write_additional(HERE / f"{NAME}.add.xml", [
        "    <!-- 350 kW truck charger at the service node (68 km) -->",
        nl.charging_station_xml("cs_service_68km", "service_68km_0", 140.0, service_len - 5.0,
                                350_000, 0.95, name="service node 68 km"),
    ])

    route = [zn[3] for zn in ZONES]

    def stops(dest_end):
        return [
            nl.stop_xml(charging_station="cs_service_68km", duration=1800,
                        mass_delta_kg=-20000, loading_time_s=1200,
                        comment="service node at 68 km: unload 20 t, 30 min, charge (BEV)"),
            nl.stop_xml(lane="destination_0", end_pos=dest_end, duration=1800,
                        mass_delta_kg=-30000, loading_time_s=1800,
                        comment="destination at 136 km: unload the remaining 30 t"),
        ]

    vtypes = [nl.vtype_xml("conventional-80t"), nl.vtype_xml("bev-80t")]
    vehicles = [
        nl.vehicle_xml("diesel_80t", "conventional-80t", 0, route, stops(dest_len - 10.0),
                       depart_pos="0"),
        # 35 m further back at the destination so that the two trucks do not block each other
        nl.vehicle_xml("bev_80t", "bev-80t", 60, route, stops(dest_len - 45.0), depart_pos="0"),
    ]
    nl.write_routes(HERE / f"{NAME}.rou.xml", vtypes, vehicles,
                    header="Two 80 t trucks (diesel, BEV), the same delivery: depot (0 km) -> "
                    "service node 68 km (unload 20 t, charge) -> destination 136 km "
                    "(unload 30 t). Generated by build.py.")
    nl.write_sumocfg(HERE / f"{NAME}.sumocfg", f"{NAME}.net.xml.gz", [f"{NAME}.rou.xml"],
                     [f"{NAME}.add.xml"])

    length = sum(net.getEdge(e).getLanes()[0].getLength() for e in route)
    print(dict(name=NAME, edges=len(edges), route_edges=len(route), route_length_m=round(length, 1),
               z_min=round(min(z), 1), z_max=round(max(z), 1), z_end=round(z[-1], 1)))


if __name__ == "__main__":
    main()
