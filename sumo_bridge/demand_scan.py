"""The user's SUMO demand as written, before routing: vTypes, distributions and vehicles.

:func:`scan_demand` reads the route and additional files in SUMO's load order
(additional files first) into a :class:`DemandScan`: every ``<vType>`` (also
inside a ``<vTypeDistribution>``), every distribution with its members, and
every top-level ``<vehicle>``/``<trip>``/``<flow>`` (:data:`VEHICLE_TAGS`;
persons and containers are not read). The scan answers what a ``type=``
stands for (a distribution's members), a vType's vClass with SUMO's defaults
(:data:`SUMO_DEFAULT_VTYPES`, :data:`DEFAULT_VCLASS`) and whether a type is
defined at all; :func:`_repeats` reads the ``repeat`` of routes, which
duarouter drops.

:mod:`sumo_bridge.demand` routes what the scan found with SUMO's duarouter
and re-exports every name of this module.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from vehicle_model.errors import InputError

__all__ = ["DEFAULT_LENGTH_M", "DEFAULT_VCLASS", "DemandScan", "SUMO_DEFAULT_VTYPES", "VEHICLE_TAGS",
           "scan_demand"]

#: SUMO 1.28's default vType length per vClass [m] (measured with libsumo
#: ``vehicletype.getLength`` on vTypes with only a vClass)
DEFAULT_LENGTH_M = {"passenger": 5.0, "private": 5.0, "taxi": 5.0, "evehicle": 5.0, "army": 5.0,
                    "truck": 7.1, "trailer": 16.5, "delivery": 6.5, "bus": 12.0, "coach": 14.0,
                    "emergency": 6.5, "motorcycle": 2.2, "moped": 2.1, "bicycle": 1.6}
#: vClass of a vType without one (SUMO's default)
DEFAULT_VCLASS = "passenger"
#: vType ids SUMO defines itself (vClass passenger unless the id says otherwise)
SUMO_DEFAULT_VTYPES = {"": "passenger", "DEFAULT_VEHTYPE": "passenger", "DEFAULT_PEDTYPE": "pedestrian",
                       "DEFAULT_BIKETYPE": "bicycle", "DEFAULT_CONTAINERTYPE": "ignoring",
                       "DEFAULT_TAXITYPE": "taxi", "DEFAULT_RAILTYPE": "rail"}

#: the elements read as vehicles (top level of a route/additional file), as SUMO loads them
VEHICLE_TAGS = ("vehicle", "trip", "flow")


@dataclass
class DemandScan:
    """What the user's route and additional files define (before routing).

    Attributes
    ----------
    vtypes : dict
        vType id -> (element, file).
    distributions : dict
        vTypeDistribution id -> (member vType ids, file).
    vehicles : list of tuple
        (element, file) of every ``vehicle``/``trip``/``flow`` in load order
        (additional files first, as SUMO loads them).
    sources : dict
        vehicle/trip/flow id -> file.
    """

    vtypes: dict = field(default_factory=dict)
    distributions: dict = field(default_factory=dict)
    vehicles: list = field(default_factory=list)
    sources: dict = field(default_factory=dict)
    roots: list = field(default_factory=list)

    def members(self, type_id: str) -> list[str]:
        """The vType ids a ``type=`` attribute can stand for (a distribution's members)."""
        if type_id in self.distributions:
            return list(self.distributions[type_id][0])
        return [type_id]

    def vclass(self, vtype_id: str) -> str:
        """SUMO vClass of a vType id (``passenger`` when the vType has none)."""
        el = self.vtypes.get(vtype_id, (None, None))[0]
        if el is None:
            return SUMO_DEFAULT_VTYPES.get(vtype_id, DEFAULT_VCLASS)
        return el.get("vClass", DEFAULT_VCLASS)

    def defined(self, type_id: str) -> bool:
        return type_id in self.vtypes or type_id in self.distributions or type_id in SUMO_DEFAULT_VTYPES


def _read(path):
    from sumo_bridge.network import read_xml

    return read_xml(path, "SUMO route/additional file")


def _check_kind(f: Path, root, kind: str) -> None:
    """InputError when a SUMO configuration (:func:`sumo_bridge.sumocfg.is_configuration`) or a
    network was given as a route/additional file."""
    from sumo_bridge.sumocfg import is_configuration

    if is_configuration(root):
        raise InputError(f"{f}: a SUMO configuration, not {kind}: use -c {f}")
    if root.tag == "net":
        raise InputError(f"{f}: a SUMO network, not {kind}: use -n {f}")


def scan_demand(route_files, additional_files) -> DemandScan:
    """Read the vTypes, distributions and vehicles of the demand files (see :class:`DemandScan`).

    Raises
    ------
    InputError
        An unreadable file; a SUMO configuration or network among them; a vehicle id
        defined twice (SUMO refuses the whole scenario).
    """
    scan = DemandScan()
    kinds = [(f, "an additional file") for f in additional_files] + [(f, "a route file") for f in route_files]
    for f, kind in kinds:
        f = Path(f)
        root = _read(f)
        _check_kind(f, root, kind)
        scan.roots.append((f, root))
        for dist in root.iter("vTypeDistribution"):
            members = [vt.get("id") for vt in dist.findall("vType")]
            members += [m for m in (dist.get("vTypes") or "").split() if m]
            scan.distributions[dist.get("id")] = (members, f)
        for vt in root.iter("vType"):
            scan.vtypes[vt.get("id")] = (vt, f)
        for el in root:
            if el.tag not in VEHICLE_TAGS:
                continue
            vid = el.get("id", "")
            if vid in scan.sources:
                also = "" if scan.sources[vid] == f else f" (also in {scan.sources[vid]})"
                raise InputError(f"{f}: {el.tag} {vid!r} is defined twice{also}; vehicle ids must be unique")
            scan.sources[vid] = f
            scan.vehicles.append((el, f))
    return scan


def _repeats(scan: DemandScan) -> dict:
    """vehicle/flow id -> the ``repeat`` of its route (duarouter drops it); only ids with repeat > 0."""
    named = {}
    for _f, root in scan.roots:
        for r in root.iter("route"):
            if r.get("id") and r.get("repeat"):
                named[r.get("id")] = r.get("repeat")
    out = {}
    for el, f in scan.vehicles:
        nested = el.find("route")
        text = nested.get("repeat") if nested is not None else named.get(el.get("route", ""))
        if text:
            try:
                n = int(text)
            except ValueError:
                raise InputError(f"{f}: {el.tag} {el.get('id')!r}: route repeat {text!r} is not an "
                                 "integer") from None
            if n > 0:
                out[el.get("id")] = n
    return out
