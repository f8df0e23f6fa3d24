"""Check every scenario in ``networks/``: nets load, SUMO runs clean, trucks arrive.

Run from the repository root (after ``python networks/build_all.py``)::

    python networks/check_all.py

For each ``*.sumocfg``:

* the net loads with ``sumolib.net.readNet(path, withInternal=True)``;
* ``sumo -c X.sumocfg --no-step-log --end 10`` reports no error / warning;
* a full run (no other traffic) ends with every vehicle arrived, no teleport,
  and every ``<stop>`` of the route file served (``--stop-output``).

For the ``vecto-*`` roads the route's lanes, including the internal (junction)
via lanes, are walked with ``lane.getShape3D()``; elevation against 3-D
distance is compared with the VDRI-integrated elevation (RMS and max error)
and the route length with the VECTO cycle length.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import _netlib as nl  # noqa: E402
import _vecto  # noqa: E402


def route_polyline(net, edge_ids):
    """[(distance_m, z_m)] along the route, internal via lanes included."""
    out = []
    dist = 0.0

    def add_lane(lane):
        nonlocal dist
        pts = lane.getShape3D()
        if not out:
            out.append((0.0, pts[0][2]))
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            dist += math.dist(a, b)
            out.append((dist, b[2]))

    for k, eid in enumerate(edge_ids):
        e = net.getEdge(eid)
        add_lane(e.getLanes()[0])
        if k + 1 < len(edge_ids):
            via = e.getConnections(net.getEdge(edge_ids[k + 1]))[0].getViaLaneID()
            while via:
                lane = net.getLane(via)
                add_lane(lane)
                cons = lane.getOutgoing()
                via = cons[0].getViaLaneID() if cons else ""
    return out


def check_vecto(name: str, vdri: str) -> dict:
    import sumolib

    d = HERE / name
    net = sumolib.net.readNet(str(d / f"{name}.net.xml.gz"), withInternal=True)
    root = ET.parse(d / f"{name}.rou.xml").getroot()
    edges = root.find("vehicle").find("route").get("edges").split()
    poly = route_polyline(net, edges)
    s, _v, g, _stop = _vecto.read_vdri(nl.VECTO_DIR / vdri)
    prof = _vecto.Profile(s, g)
    length = poly[-1][0]
    # compare at every shape point, distance rescaled to the VECTO length
    err = [z - prof.at(dd * s[-1] / length)[1] for dd, z in poly]
    err_raw = [z - prof.at(min(dd, s[-1]))[1] for dd, z in poly]
    rms = math.sqrt(sum(e * e for e in err_raw) / len(err_raw))
    return dict(name=name, vdri_length_m=s[-1], route_length_m=round(length, 2),
                length_error_pct=round(100 * (length - s[-1]) / s[-1], 4),
                rms_z_error_m=round(rms, 3), max_abs_z_error_m=round(max(map(abs, err_raw)), 3),
                rms_z_error_rescaled_m=round(math.sqrt(sum(e * e for e in err) / len(err)), 3),
                points=len(poly))


def run_sumo(cfg: Path) -> dict:
    sumo = nl.sumo_binary("sumo")
    short = subprocess.run([sumo, "-c", cfg.name, "--no-step-log", "--end", "10"], cwd=cfg.parent,
                           capture_output=True, text=True)
    msgs = [ln for ln in (short.stdout + short.stderr).splitlines()
            if ln.startswith(("Warning", "Error"))]
    with tempfile.TemporaryDirectory() as tmp:
        trip, stops = Path(tmp) / "trip.xml", Path(tmp) / "stops.xml"
        full = subprocess.run([sumo, "-c", cfg.name, "--no-step-log", "--duration-log.statistics",
                               "--tripinfo-output", str(trip), "--stop-output", str(stops)],
                              cwd=cfg.parent, capture_output=True, text=True)
        log = full.stdout + full.stderr
        msgs_full = [ln for ln in log.splitlines() if ln.startswith(("Warning", "Error"))]
        trips = ET.parse(trip).getroot().findall("tripinfo")
        served = len(ET.parse(stops).getroot().findall("stopinfo"))
    routes = []
    for rf in ET.parse(cfg).getroot().find("input").find("route-files").get("value").split(","):
        routes.append(ET.parse(cfg.parent / rf).getroot())
    n_veh = sum(len(r.findall("vehicle")) for r in routes)
    n_stops = sum(len(v.findall("stop")) for r in routes for v in r.findall("vehicle"))
    teleports = re.search(r"Teleports: (\d+)", log)
    route_len = re.search(r"RouteLength: ([\d.]+)", log)
    return dict(cfg=cfg.name, rc=(short.returncode, full.returncode),
                messages_end10=msgs, messages_full=msgs_full[:5], n_messages_full=len(msgs_full),
                vehicles=n_veh, arrived=len(trips), stops=n_stops, stops_served=served,
                teleports=int(teleports.group(1)) if teleports else 0,
                mean_route_length_m=float(route_len.group(1)) if route_len else None,
                max_duration_s=max((float(t.get("duration")) for t in trips), default=None))


def net_summary(path: Path) -> dict:
    import sumolib

    net = sumolib.net.readNet(str(path), withInternal=True)
    normal = [e for e in net.getEdges(withInternal=False)]
    zs = [p[2] for e in normal for ln in e.getLanes() for p in ln.getShape3D()]
    return dict(net=path.name, edges=len(normal), edge_length_km=round(
        sum(e.getLength() for e in normal) / 1000, 2), z_min=round(min(zs), 1),
        z_max=round(max(zs), 1), size_kb=round(path.stat().st_size / 1024))


def main() -> int:
    ok = True
    for net in sorted(HERE.glob("*/*.net.xml.gz")):
        print(net_summary(net))
    for name, vdri in (("vecto-longhaul", "LongHaul.vdri"), ("vecto-regional",
                       "RegionalDelivery.vdri"), ("vecto-urban", "UrbanDelivery.vdri")):
        r = check_vecto(name, vdri)
        print(r)
        ok &= r["rms_z_error_m"] < 1.0 and abs(r["length_error_pct"]) < 0.5
    # the *-traffic.sumocfg scenarios add background traffic (networks/make_traffic.py):
    # cars may be teleported in queues there, which is SUMO's business, not the network's
    for cfg in sorted(c for c in HERE.glob("*/*.sumocfg") if not c.stem.endswith("-traffic")):
        r = run_sumo(cfg)
        print(r)
        ok &= (r["rc"] == (0, 0) and not r["messages_end10"] and r["arrived"] == r["vehicles"]
               and r["stops_served"] == r["stops"] and r["teleports"] == 0)
    print("ALL OK" if ok else "SOME CHECKS FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
