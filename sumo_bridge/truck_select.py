"""Which vehicles of a SUMO scenario are trucks, and with which vehicle model.

A vehicle is evaluated when one of these names its model, the first that
applies wins:

1. ``vehicle_map`` (``--vehicle-map lkw=bev-40t,trailer=conventional-80t``):
   the vehicle's vType id (a distribution's drawn member), then the
   ``type=`` it was given (a ``vTypeDistribution`` id), then its vClass;
2. ``vehicle`` (``--vehicle V``): every vehicle of a truck vClass
   (:data:`TRUCK_VCLASSES`, or ``vclasses``/``--vclass``) and every vehicle
   whose vType or own params name a model;
3. the vehicle's own ``<param key="truck_energy.vehicle" value=.../>``;
4. its vType's param (a distribution member's params count).

A vehicle whose ``type`` is defined in no route or additional file has no
vClass: it is a truck only by rule 1 on that id, by its own param or by
``truck_ids`` (then it is a truck with an error, since SUMO refuses it);
the others are counted per vType (:func:`undefined_vtypes`) and said once
(:func:`undefined_vtypes_message`).

:class:`Selection` applies these rules; :meth:`Selection.may_qualify` is the
cheap test on the user's XML that decides what is handed to the router, and
:func:`no_trucks_message` explains an empty result.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from vehicle_model.errors import InputError

__all__ = ["PARAM_SOC_INITIAL", "PARAM_VEHICLE", "Selection", "TRUCK_VCLASSES", "no_trucks_message",
           "parse_vehicle_map", "undefined_vtypes", "undefined_vtypes_message"]

#: vType/vehicle param naming the vehicle model (preset name or TOML file)
PARAM_VEHICLE = "truck_energy.vehicle"
#: vType/vehicle param with the initial state of charge [-]
PARAM_SOC_INITIAL = "truck_energy.soc_initial"
#: SUMO vClasses that are trucks by default (SUMO: ``truck`` rigid, ``trailer`` articulated,
#: ``delivery`` light delivery)
TRUCK_VCLASSES = ("truck", "trailer", "delivery")


def params_of(el) -> dict:
    """``{key: value}`` of the ``<param>`` children of an element (empty for None)."""
    return {p.get("key"): p.get("value") for p in el.findall("param")} if el is not None else {}


def parse_vehicle_map(text) -> dict:
    """``"lkw=bev-40t,trailer=x.toml"`` (or a dict) -> ``{"lkw": "bev-40t", ...}``; InputError if malformed."""
    if not text:
        return {}
    if isinstance(text, dict):
        return dict(text)
    out = {}
    for item in str(text).split(","):
        item = item.strip()
        if not item:
            continue
        key, eq, value = item.partition("=")
        if not eq or not key.strip() or not value.strip():
            raise InputError(f"--vehicle-map: {item!r} is not KEY=PRESET (KEY a vType id or a vClass, "
                             "PRESET a preset name or a vehicle TOML file)")
        out[key.strip()] = value.strip()
    return out


@dataclass
class Selection:
    """The truck rules (module docstring) for one scenario.

    Parameters
    ----------
    vehicle : str, optional
        One model for every truck-class vehicle (``--vehicle``).
    vehicle_map : dict, optional
        vType id / distribution id / vClass -> model.
    vclasses : sequence of str
        The vClasses ``vehicle`` maps (``--vclass``).
    truck_ids : set of str, optional
        Only these vehicles, each a truck whether or not a model is named
        (the model may come from the caller).
    scan : DemandScan
        The user's vTypes and distributions.
    """

    vehicle: str | None = None
    vehicle_map: dict = field(default_factory=dict)
    vclasses: tuple = TRUCK_VCLASSES
    truck_ids: set | None = None
    scan: object = None

    def _vt(self, vtype_id):
        return self.scan.vtypes.get(vtype_id, (None, None))

    def model(self, vid, vtype_id, type_attr, vehicle_params) -> tuple[str | None, str, object] | None:
        """``(spec, owner, file)`` of a vehicle's model, or None when it is not a truck.

        ``spec`` is None for a vehicle of ``truck_ids`` without a model;
        ``owner`` names where the spec comes from (for messages) and ``file``
        the XML file a relative TOML path is resolved against (None: the
        CLI's current folder).
        """
        vt_el, vt_file = self._vt(vtype_id)
        # a vType defined nowhere has no vClass (SUMO refuses the vehicle): only the rules by id apply
        vclass = self.scan.vclass(vtype_id) if self.scan.defined(vtype_id) else None
        for key in (vtype_id, type_attr, vclass):
            if key is not None and key in self.vehicle_map:
                return self.vehicle_map[key], f"--vehicle-map {key}={self.vehicle_map[key]}", None
        named = vehicle_params.get(PARAM_VEHICLE) or params_of(vt_el).get(PARAM_VEHICLE)
        if self.vehicle is not None and (vclass in self.vclasses or named):
            return self.vehicle, "--vehicle", None
        if vehicle_params.get(PARAM_VEHICLE):
            return vehicle_params[PARAM_VEHICLE], f"vehicle {vid!r}: param {PARAM_VEHICLE}", "vehicle"
        if named:
            return named, f"vType {vtype_id!r}: param {PARAM_VEHICLE}", vt_file
        if self.truck_ids is not None and vid in self.truck_ids:
            return None, "", None
        return None

    def may_qualify(self, el) -> bool:
        """Could this ``vehicle``/``trip``/``flow`` of the user's files be a truck (before routing)?"""
        vid = el.get("id", "")
        if self.truck_ids is not None:
            return vid in self.truck_ids or any(t.startswith(vid + ".") for t in self.truck_ids)
        if params_of(el).get(PARAM_VEHICLE):
            return True
        type_attr = el.get("type", "DEFAULT_VEHTYPE")
        if not self.scan.defined(type_attr):
            # its vClass is unknown: a truck only by its vType id in the map (SUMO refuses it;
            # reported once per vType, :func:`undefined_vtypes_message`)
            return type_attr in self.vehicle_map
        for member in self.scan.members(type_attr):
            if self.model(vid, member, type_attr, {}) is not None:
                return True
        return False


def _vehicle_count(scan) -> tuple[Counter, Counter]:
    by_class, by_type = Counter(), Counter()
    for el, _f in scan.vehicles:
        t = el.get("type", "DEFAULT_VEHTYPE")
        members = scan.members(t)
        classes = sorted({scan.vclass(m) for m in members}) or ["passenger"]
        by_class["/".join(classes)] += 1
        by_type[t] += 1
    return by_class, by_type


def no_trucks_message(where: str, selection: Selection, scan, skipped_window: int = 0) -> str:
    """Why no vehicle of the scenario is a truck: what was seen, and what would make one a truck."""
    by_class, by_type = _vehicle_count(scan)
    n = sum(by_class.values())
    if n == 0:
        return (f"{where}: no trucks to evaluate: the route and additional files define no vehicle, "
                "trip or flow")
    seen = ", ".join(f"{c} {k}" for k, c in by_class.most_common(6))
    types = ", ".join(f"{k} {c}" for k, c in by_type.most_common(4))
    classes = ", ".join(selection.vclasses)
    truckish = sum(c for k, c in by_class.items() if set(k.split("/")) & set(selection.vclasses))
    if skipped_window:
        why = (f"{skipped_window} truck(s) depart outside the configuration's begin/end window")
    elif truckish and selection.vehicle is None:
        why = (f"{truckish} of vClass {classes} have no vehicle model: give --vehicle PRESET, "
               f"--vehicle-map VTYPE=PRESET, or a <param key=\"{PARAM_VEHICLE}\" value=\"PRESET\"/> "
               "in their vType")
    else:
        why = (f"none is of vClass {classes} (--vclass) and no vType names a model: give "
               f"--vehicle-map VTYPE=PRESET or VCLASS=PRESET, or a <param key=\"{PARAM_VEHICLE}\" "
               "value=\"PRESET\"/> in the vType")
    return (f"{where}: no trucks to evaluate: seen {n} vehicle/trip/flow element(s) (by vClass: {seen}; "
            f"by type: {types}); {why}")


def undefined_vtypes(scan, skip=None) -> dict:
    """``{type id: (file, [vehicle/trip/flow ids])}`` of the vehicles whose ``type`` no file defines.

    The file is where the first such vehicle is; SUMO refuses every one of
    them when it loads the routes. ``skip(element)``: leave these out (the
    ones that are trucks anyway, each reported with its error).
    """
    out: dict = {}
    for el, f in scan.vehicles:
        t = el.get("type", "DEFAULT_VEHTYPE")
        if not scan.defined(t) and not (skip is not None and skip(el)):
            out.setdefault(t, (f, []))[1].append(el.get("id", ""))
    return out


def _vehicles(n: int) -> str:
    return f"{n:,} vehicle{'s' if n != 1 else ''}"


def undefined_vtypes_message(undefined: dict, configuration=None, more: str = "") -> str:
    """One line naming the vTypes no file defines, how many vehicles use each, and the fix.

    Parameters
    ----------
    undefined : dict
        :func:`undefined_vtypes`.
    configuration : path, optional
        The ``.sumocfg`` (the fix names its ``<additional-files>``).
    more : str
        Said between the fact and the fix (``": SUMO refuses ..."``).
    """
    by_file: dict = {}
    for t, (f, ids) in sorted(undefined.items(), key=lambda kv: -len(kv[1][1])):
        by_file.setdefault(str(f), []).append((t, len(ids)))
    parts, n_types = [], len(undefined)
    for f, items in by_file.items():
        shown = [f"{t!r} ({_vehicles(n)})" for t, n in items[:4]]
        if len(items) > 4:
            rest = sum(n for _t, n in items[4:])
            shown.append(f"{len(items) - 4} more ({_vehicles(rest)})")
        names = shown[0] if len(shown) == 1 else ", ".join(shown[:-1]) + " and " + shown[-1]
        parts.append(f"{f}: vType{'s' if len(items) > 1 else ''} {names}")
    verb, it = ("are", "them") if n_types > 1 else ("is", "it")
    fix = (f"add the file that defines {it} to <additional-files> of {configuration}"
           if configuration is not None else f"give the file that defines {it} with -a")
    return f"{'; '.join(parts)} {verb} not defined in the route or additional files{more}: {fix}"
