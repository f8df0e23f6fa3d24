"""Copies of SUMO demand files without some vehicles (for a SUMO run that must not fail on them).

SUMO refuses a whole route file when one vehicle in it is broken; the static
loader (:mod:`sumo_bridge.scenario`) reports such a truck on its own and
:func:`sumo_bridge.traffic.run_traffic` (``exclude=``) runs SUMO on the copies
that :func:`filter_demand` writes, so that the other trucks and the
background traffic are still simulated. "Vehicle" means what the static
loader reads as one (:func:`sumo_bridge.demand_scan.scan_demand`): a top-level
``<vehicle>``, ``<trip>`` or ``<flow>``; persons and containers are neither
read nor dropped.
"""

from __future__ import annotations

from pathlib import Path

from sumo_bridge.demand_scan import VEHICLE_TAGS
from sumo_bridge.network import read_xml

__all__ = ["filter_demand"]


def _used_vtypes(root) -> set:
    """vType ids referenced by the elements of a route/additional file."""
    used = set()
    for el in root.iter():
        if el.tag in ("vehicle", "trip", "flow", "person", "personFlow", "container",
                      "containerFlow") and el.get("type"):
            used.add(el.get("type"))
        if el.tag == "vTypeDistribution" and el.get("vTypes"):
            used.update(el.get("vTypes").split())
    return used


def _set_route(vehicle, edges) -> None:
    """Give a ``<vehicle>`` the route ``edges`` as a nested ``<route>`` (a named route is left to others)."""
    import xml.etree.ElementTree as ET

    nested = vehicle.find("route")
    if nested is None:
        vehicle.attrib.pop("route", None)
        nested = ET.Element("route")
        vehicle.insert(0, nested)
    nested.set("edges", " ".join(edges))
    nested.attrib.pop("repeat", None)        # the edges are the whole route, repeats included


def filter_demand(route_files, additional_files, drop_vehicles, folder, routes=None) -> tuple[list, list]:
    """Copies of the demand files without some vehicles, for a SUMO run that must not fail on them.

    SUMO refuses a whole route file when one vehicle in it is broken (an
    unknown edge, a stop off its route, an undefined vType, a vType with a
    bad attribute ...). This writes, into ``folder``, copies of the route and
    additional files without the ``<vehicle>``, ``<trip>`` and ``<flow>``
    elements whose ids are in ``drop_vehicles`` (the elements
    :func:`sumo_bridge.demand_scan.scan_demand` reads; a flow by its own id),
    and without the top-level ``<vType>`` elements that only those
    used (a vType SUMO rejects fails the run even when unused). Background
    traffic, other vTypes, stopping places and every other element are kept
    as they are. Files that need no change are returned unchanged.

    ``routes`` (vehicle id -> edges) gives those ``<vehicle>`` elements that
    route instead of theirs: the route SUMO's router repaired (``duarouter
    --repair``), which the static evaluation uses and which SUMO, without a
    rerouting device, would refuse (``No connection between edge ...``).

    Returns
    -------
    (route_files, additional_files) : tuple of list of Path
    """
    import xml.etree.ElementTree as ET

    ET.register_namespace("xsi", "http://www.w3.org/2001/XMLSchema-instance")
    drop = set(drop_vehicles)
    routes = dict(routes or {})
    files = [(Path(f), "route") for f in route_files] + [(Path(f), "additional") for f in additional_files]
    roots = [(f, kind, read_xml(f, f"SUMO {kind} file")) for f, kind in files]
    dropped_types, used = set(), set()
    for _f, _kind, root in roots:
        for el in list(root):
            if el.tag in VEHICLE_TAGS and el.get("id") in drop:
                dropped_types.add(el.get("type") or "")
                root.remove(el)
                root.set("_changed", "1")
            elif el.tag == "vehicle" and el.get("id") in routes:
                _set_route(el, routes[el.get("id")])
                root.set("_changed", "1")
        used |= _used_vtypes(root)
    unused = dropped_types - used
    out = {"route": [], "additional": []}
    for k, (f, kind, root) in enumerate(roots):
        for el in list(root):
            if el.tag == "vType" and el.get("id") in unused:
                root.remove(el)
                root.set("_changed", "1")
        if root.attrib.pop("_changed", None) is None:
            out[kind].append(f)
            continue
        name = f.name[:-3] if f.suffix == ".gz" else f.name
        copy = Path(folder) / f"{k:02d}-{name}"
        ET.ElementTree(root).write(copy, encoding="UTF-8", xml_declaration=True)
        out[kind].append(copy)
    return out["route"], out["additional"]
