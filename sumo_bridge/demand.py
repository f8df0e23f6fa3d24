"""SUMO demand as SUMO resolves it: trips, flows, distributions and repairs routed by ``duarouter``.

The project does not re-implement SUMO's demand rules. :func:`resolve_demand`
hands the user's route and additional files to SUMO's own router
(``duarouter --ignore-errors --repair``, with the configuration's seed and
begin/end) and reads back what it wrote: one ``<vehicle>`` with a routed
``<route edges>`` per vehicle SUMO would insert. The user's files are read
first by :func:`sumo_bridge.demand_scan.scan_demand` (vTypes, distributions,
vehicles as written; its names are importable from here as well).

What duarouter resolves
    ``<trip>`` (``from``/``to``, ``via``, ``fromTaz``/``toTaz`` with the TAZ
    in an additional file, ``fromJunction``/``toJunction`` with
    ``--junction-taz``), ``<flow>`` (``number``, ``period``,
    ``vehsPerHour``, ``probability``; ids ``flow.0``, ``flow.1``, ... as in
    SUMO), ``route="id"`` references into any file, ``<routeDistribution>``,
    ``<vTypeDistribution>`` (the output names the drawn member vType),
    vehicles in additional files, sparse or disconnected routes
    (``--repair``). It keeps ``departPos``, ``departSpeed``,
    ``arrivalPos`` and the stops.

What it does not
    ``repeat`` on a route is dropped by duarouter 1.28 (measured): it is
    re-applied here from the input (:func:`_repeats`). Random choices
    (``probability`` flows, distributions) are drawn with the
    configuration's seed, but with duarouter's random number stream, which
    need not be the one ``sumo`` draws from: the traffic modes take the
    route SUMO itself gives the truck at departure.

Messages
    duarouter reports per vehicle on stderr (``Warning: ... vehicle 'x'
    ...``). ``Repaired route of vehicle 'x'`` becomes a note of that truck;
    every other message naming a vehicle (an unknown edge, which
    ``--ignore-errors`` would silently drop from the route, an unknown
    vType or stopping place, no path) is that truck's error, since SUMO
    rejects such a vehicle.

Only what may be a truck is routed
    :func:`resolve_demand` takes a predicate on the vType (or distribution)
    id and the vehicle's own params; vehicles that cannot qualify (cars,
    buses, persons) are not handed to duarouter, so a 20,000-car scenario
    routes only its trucks.

Cache
    The routed demand is cached on disk under :func:`cache_dir`, keyed by the
    content of the network, of the filtered demand given to duarouter, the
    duarouter version and its options (a second run reads the result).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from sumo_bridge.demand_scan import (  # noqa: F401 - re-exported: importable from here as before
    DEFAULT_LENGTH_M,
    DEFAULT_VCLASS,
    SUMO_DEFAULT_VTYPES,
    VEHICLE_TAGS,
    DemandScan,
    _repeats,
    scan_demand,
)
from vehicle_model.errors import InputError

__all__ = ["DEFAULT_LENGTH_M", "DemandScan", "ResolvedDemand", "ResolvedVehicle", "VEHICLE_TAGS",
           "cache_dir", "file_digest", "resolve_demand", "scan_demand"]

#: environment variable: folder of the on-disk caches (default ``$XDG_CACHE_HOME/sumo-truck-energy``)
CACHE_ENV = "TRUCK_ENERGY_CACHE"
_DEMAND_TAGS = ("vType", "vTypeDistribution", "route", "routeDistribution")
_PLACE_TAGS = ("busStop", "trainStop", "containerStop", "parkingArea", "chargingStation", "taz", "tazs",
               "overheadWireSegment")
_MESSAGE = re.compile(r"^(Warning|Error): (.*)$")
_VTYPE = re.compile(r"vType '([^']+)'")
_SUBJECT = re.compile(r"(?:vehicle|trip|flow|Vehicle|Trip|Flow|for) '([^']+)'")
#: duarouter messages about checks the project makes itself: duarouter 1.28 rejects a stop whose
#: default startPos (endPos - 0.1 m) is negative, which sumo accepts (the shipped VECTO roads)
_CHECKED_HERE = ("Invalid start or end position for stop",)
#: duarouter options that define the result (part of the cache key)
_OPTIONS = ("--ignore-errors", "--repair", "--no-step-log", "--write-license", "false")


# --------------------------------------------------------------------------- cache
def cache_dir(kind: str) -> Path:
    """The on-disk cache folder ``<root>/<kind>`` (created); root from ``TRUCK_ENERGY_CACHE``,
    else ``$XDG_CACHE_HOME/sumo-truck-energy``, else ``~/.cache/sumo-truck-energy``; a root
    that cannot be created falls back to the system's temporary folder."""
    root = os.environ.get(CACHE_ENV)
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(base, "sumo-truck-energy")
    for cand in (Path(root), Path(tempfile.gettempdir()) / "sumo-truck-energy"):
        try:
            (cand / kind).mkdir(parents=True, exist_ok=True)
            return cand / kind
        except OSError:
            continue
    raise InputError(f"{root}: cannot create the cache folder (set {CACHE_ENV} to a writable folder)")


_DIGESTS: dict = {}


def file_digest(path) -> str:
    """SHA-256 of a file's bytes (memoised per path, size and modification time)."""
    p = Path(path)
    st = p.stat()
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    hit = _DIGESTS.get(key)
    if hit is None:
        h = hashlib.sha256()
        with open(p, "rb") as fh:
            while block := fh.read(1 << 20):
                h.update(block)
        hit = _DIGESTS[key] = h.hexdigest()
    return hit


# --------------------------------------------------------------------------- resolve
@dataclass(frozen=True)
class ResolvedVehicle:
    """One vehicle as duarouter resolved it.

    Parameters
    ----------
    id : str
        SUMO id (``flow.N`` for a flow's vehicles).
    element : xml.etree.ElementTree.Element
        Its ``<vehicle>`` in duarouter's output (routed ``<route edges>``,
        stops, ``depart``, ``departPos``, ``departSpeed``, ``arrivalPos``).
    vtype : str
        The vType (a distribution's drawn member).
    type_attr : str
        The ``type`` attribute in the user's file (a distribution id stays one).
    source : pathlib.Path
        The user's file that defines it.
    notes : tuple of str
        Repairs (``route repaired ...``).
    error : str or None
        Why SUMO would reject it (one line naming the file and element).
    """

    id: str
    element: object
    vtype: str
    type_attr: str
    source: Path
    notes: tuple = ()
    error: str | None = None
    repeat: int = 0


@dataclass
class ResolvedDemand:
    """The output of :func:`resolve_demand`.

    Attributes
    ----------
    vehicles : list of ResolvedVehicle
        In departure order (duarouter's), plus vehicles duarouter dropped (with ``error``).
    vtypes : dict
        vType id -> element of duarouter's output (members of distributions included).
    scan : DemandScan
    cached : bool
        True when the result came from the cache.
    messages : list of str
        duarouter messages that name no vehicle.
    """

    vehicles: list
    vtypes: dict
    scan: DemandScan
    cached: bool = False
    messages: list = field(default_factory=list)


def _flow_of(vid: str, flows: set) -> str | None:
    base, dot, tail = vid.rpartition(".")
    return base if dot and tail.isdigit() and base in flows else None


def _depart_key(el) -> float:
    text = el.get("depart") if el.tag != "flow" else el.get("begin", "0")
    try:
        v = float(text)
        return v if math.isfinite(v) else 0.0
    except (TypeError, ValueError):
        return 0.0


def _write_inputs(scan: DemandScan, keep, folder: Path, additional_files, bad_types=frozenset()):
    """The filtered demand (vTypes, routes, qualifying vehicles) and the stopping places/TAZ, as files."""
    demand = ET.Element("routes")
    for _f, root in scan.roots:
        for el in root:
            if el.tag in _DEMAND_TAGS and not (el.tag == "vType" and el.get("id") in bad_types):
                if el.tag == "vTypeDistribution" and any(vt.get("id") in bad_types
                                                         for vt in el.findall("vType")):
                    continue
                demand.append(el)
    picked = [(el, f) for el, f in scan.vehicles if keep(el)]
    picked.sort(key=lambda item: _depart_key(item[0]))          # duarouter wants them sorted
    for el, _f in picked:
        demand.append(el)
    rou = folder / "demand.rou.xml"
    ET.ElementTree(demand).write(rou, encoding="UTF-8", xml_declaration=True)
    adds = []
    places = ET.Element("additional")
    for f in additional_files:
        root = next(r for p, r in scan.roots if p == Path(f))
        for el in root:
            if el.tag in _PLACE_TAGS:
                places.append(el)
    if len(places):
        add = folder / "places.add.xml"
        ET.ElementTree(places).write(add, encoding="UTF-8", xml_declaration=True)
        adds.append(add)
    return rou, adds


def _duarouter_version() -> str:
    from sumolib import checkBinary

    exe = checkBinary("duarouter")
    try:
        out = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError) as exc:
        raise InputError(f"duarouter: cannot run SUMO's router ({exc}); is eclipse-sumo installed?") from None
    return out.splitlines()[0].strip() if out else "unknown"


def resolve_demand(net_file, route_files, additional_files=(), *, keep=None, seed=None,
                   begin_s=None, end_s=None, where: str = "scenario", scan=None) -> ResolvedDemand:
    """Route the demand with SUMO's ``duarouter`` and read the result (see module docstring).

    Parameters
    ----------
    net_file : path
    route_files, additional_files : sequence of path
        As SUMO gets them (additional files are loaded first).
    keep : callable, optional
        ``keep(element) -> bool`` for a ``vehicle``/``trip``/``flow`` element
        of the user's files: only those are routed (default all).
    seed : int, optional
        duarouter ``--seed`` (the configuration's).
    begin_s, end_s : float, optional
        duarouter ``--begin``/``--end`` (bounds the expansion of flows).
    where : str
        Prefix of scenario-level messages.
    scan : DemandScan, optional
        :func:`scan_demand` of these files, when the caller has it already.

    Returns
    -------
    ResolvedDemand

    Raises
    ------
    InputError
        Unreadable files, duplicate ids, duarouter missing or failing as a whole.
    """
    scan = scan if scan is not None else scan_demand(route_files, additional_files)
    user_keep = keep or (lambda el: True)
    repeats = _repeats(scan)
    folder = cache_dir("demand")
    fatal: dict = {}          # vehicle id -> the error that made duarouter stop as a whole
    bad_types: dict = {}      # vType id -> the error (duarouter refuses the whole demand for it)

    def type_ok(el):
        return not any(m in bad_types for m in scan.members(el.get("type", "DEFAULT_VEHTYPE")))

    def keep(el):
        return el.get("id") not in fatal and type_ok(el) and user_keep(el)

    for _attempt in range(50):
        try:
            demand = _route(scan, keep, folder, net_file, additional_files, seed, begin_s, end_s, where,
                            repeats, set(bad_types))
            break
        except _VehicleFatal as exc:
            new_v = {k: v for k, v in exc.errors.items() if k not in fatal}
            new_t = {k: v for k, v in exc.types.items() if k not in bad_types}
            if not new_v and not new_t:
                raise InputError(_located(exc.errors_text, scan) or exc.message) from None
            fatal.update(new_v)
            bad_types.update(new_t)
    else:  # pragma: no cover - 50 rounds of distinct fatal vehicles
        raise InputError(f"{where}: SUMO's duarouter keeps failing on single vehicles; giving up")
    for el, _f in scan.vehicles:
        if not type_ok(el) and user_keep(el) and el.get("id") not in fatal:
            vt = next(m for m in scan.members(el.get("type", "DEFAULT_VEHTYPE")) if m in bad_types)
            fatal[el.get("id")] = f"vType {vt!r}: {bad_types[vt]}"
    for vid, msg in fatal.items():
        el, f = next(((e, f) for e, f in scan.vehicles if e.get("id") == vid), (None, None))
        if el is not None and user_keep(el):
            demand.vehicles.append(ResolvedVehicle(vid, el, el.get("type", "DEFAULT_VEHTYPE"),
                                                   el.get("type", "DEFAULT_VEHTYPE"), f, (),
                                                   f"{f}: {el.tag} {vid!r}: {msg}", 0))
    return demand


class _VehicleFatal(Exception):
    def __init__(self, message, errors, types, errors_text=()):
        super().__init__(message)
        self.message, self.errors, self.types = message, errors, types
        self.errors_text = tuple(errors_text)


#: "Attribute 'lane' is missing in definition of chargingStation 'x'"
_MISSING_ATTR = re.compile(r"Attribute '([^']+)' is missing in definition of (\w+)(?: '([^']*)')?")
#: "maxSpeed must be greater than 0", "speedFactor must be positive"
_ATTR_MUST = re.compile(r"^(\w+) must be (.*)$")
_TAG_ID = re.compile(r"\b(\w+) '([^']+)'")


def _not_positive(text) -> bool:
    """A number <= 0 (NaN too); text that is no number (a distribution) is not."""
    try:
        return not float(text) > 0.0
    except (TypeError, ValueError):
        return False


def _elements(scan: DemandScan):
    for f, root in scan.roots:
        for el in root.iter():
            yield el, f


def _located(errors_text, scan: DemandScan) -> str | None:
    """The first duarouter error that names no vehicle, prefixed with the user's file and element.

    duarouter names the element it refuses only sometimes (``maxSpeed must be
    greater than 0``); the element is looked up in the route and additional
    files: by tag and id, else by the attribute the message is about (missing,
    or holding a value the message rejects). None when no element fits.
    """
    for text in errors_text:
        text = text.rstrip(".")
        hit, what = None, text
        m = _MISSING_ATTR.search(text)
        m_must = _ATTR_MUST.match(text)
        if m:
            attr, tag, eid = m.groups()
            same_tag = [(el, f) for el, f in _elements(scan) if el.tag == tag]
            hit = (next(((el, f) for el, f in same_tag if eid and el.get("id") == eid), None)
                   or next(((el, f) for el, f in same_tag if el.get(attr) is None), None))
            what = f"attribute {attr!r} is missing"
        elif m_must:
            attr, rule = m_must.groups()
            carriers = [(el, f) for el, f in _elements(scan) if el.get(attr) is not None]
            if "positive" in rule or "greater than 0" in rule:
                carriers = [(el, f) for el, f in carriers if _not_positive(el.get(attr))] or carriers
            hit = carriers[0] if carriers else None
            if hit is not None:
                what = f"{attr}={hit[0].get(attr)!r}: {text}"
        else:
            for tag, eid in _TAG_ID.findall(text):
                hit = next(((el, f) for el, f in _elements(scan)
                            if el.tag == tag and el.get("id") == eid), None)
                if hit is not None:
                    break
        if hit is not None:
            el, f = hit
            name = f"{el.tag} {el.get('id')!r}" if el.get("id") is not None else el.tag
            return f"{f}: {name}: {what} (SUMO's duarouter refuses the scenario)"
    return None


def _route(scan, keep, folder, net_file, additional_files, seed, begin_s, end_s, where, repeats,
           bad_types=frozenset()):
    with tempfile.TemporaryDirectory(prefix="in-", dir=folder) as tmp:
        rou, adds = _write_inputs(scan, keep, Path(tmp), additional_files, bad_types)
        junction_taz = any(el.get("fromJunction") or el.get("toJunction") for el, _ in scan.vehicles)
        opts = list(_OPTIONS)
        if seed is not None:
            opts += ["--seed", str(int(seed))]
        if begin_s is not None:
            opts += ["--begin", repr(float(begin_s))]
        if end_s is not None and end_s >= 0:
            opts += ["--end", repr(float(end_s))]
        if junction_taz:
            opts.append("--junction-taz")
        key = hashlib.sha256(json.dumps({
            "net": file_digest(net_file), "demand": file_digest(rou),
            "places": [file_digest(a) for a in adds], "duarouter": _duarouter_version(), "options": opts,
        }).encode()).hexdigest()[:32]
        out, log = folder / f"{key}.rou.xml", folder / f"{key}.log"
        cached = out.is_file() and log.is_file()
        if not cached:
            _run_duarouter(net_file, rou, adds, opts, out, log, where)
    return _read_output(out, log, scan, keep, repeats, cached, where)


def _run_duarouter(net_file, rou, adds, opts, out, log, where):
    from sumolib import checkBinary

    tmp_out = out.with_suffix(f".tmp{os.getpid()}")
    cmd = [checkBinary("duarouter"), "-n", str(net_file), "-r", str(rou), "-o", str(tmp_out), *opts]
    if adds:
        cmd += ["-a", ",".join(str(a) for a in adds)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
    except (OSError, subprocess.SubprocessError) as exc:
        raise InputError(f"{where}: duarouter: cannot run SUMO's router ({exc})") from None
    text = (proc.stdout or "") + (proc.stderr or "")
    if proc.returncode != 0 or not tmp_out.is_file():
        msgs = _messages(text)
        errs = [t for level, t in msgs if level == "Error"]
        tmp_out.unlink(missing_ok=True)
        named, types = {}, {}
        for _level, t in msgs:
            m = _SUBJECT.search(t)
            if m:
                named.setdefault(m.group(1), t.rstrip("."))
            m = _VTYPE.search(t)
            if m:
                types.setdefault(m.group(1), t.rstrip("."))
        why = " ".join(errs[:3]) or text.strip()[-300:] or f"exit status {proc.returncode}"
        raise _VehicleFatal(f"{where}: SUMO's duarouter cannot resolve the demand: {why}", named, types,
                            errs)
    log.write_text(text, encoding="utf-8")
    os.replace(tmp_out, out)


def _messages(log_text: str) -> list[tuple[str, str]]:
    out = []
    for line in log_text.splitlines():
        m = _MESSAGE.match(line.strip())
        if m:
            out.append((m.group(1), m.group(2).strip()))
    return out


def _read_output(out, log, scan, keep, repeats, cached, where) -> ResolvedDemand:
    from sumo_bridge.network import read_xml

    root = read_xml(out, "duarouter output")
    flows = {el.get("id") for el, _ in scan.vehicles if el.tag == "flow"}
    notes: dict = {}
    errors: dict = {}
    general = []
    for level, text in _messages(log.read_text(encoding="utf-8")):
        m = _SUBJECT.search(text)
        if m is None:
            general.append(f"{level}: {text}")
            continue
        vid = m.group(1)
        if any(text.startswith(b) for b in _CHECKED_HERE):
            continue                  # validated by the project itself (stops_to_nodes), more exactly
        if text.startswith("Repaired route"):
            notes.setdefault(vid, []).append("route repaired by SUMO's router (duarouter --repair; SUMO "
                                             "repairs it on insertion only with a rerouting device)")
        else:
            errors.setdefault(vid, []).append(text.rstrip("."))
    vtypes = {vt.get("id"): vt for vt in root.iter("vType")}
    orig_type = {el.get("id"): el.get("type", "DEFAULT_VEHTYPE") for el, _ in scan.vehicles}
    vehicles, seen = [], set()
    for veh in root.iter("vehicle"):
        vid = veh.get("id")
        parent = vid if vid in scan.sources else _flow_of(vid, flows)
        src = scan.sources.get(parent, Path(out))
        seen.add(vid)
        seen.add(parent)
        err = errors.get(vid) or errors.get(parent)
        tag = "flow" if parent != vid else "vehicle"
        msg = None
        if err:
            msg = f"{src}: {tag} {parent!r}: " + "; ".join(dict.fromkeys(err))
        vehicles.append(ResolvedVehicle(vid, veh, veh.get("type", "DEFAULT_VEHTYPE"),
                                        orig_type.get(parent, veh.get("type", "")), Path(src),
                                        tuple(dict.fromkeys(notes.get(vid, []) + notes.get(parent, []))), msg,
                                        repeats.get(parent, 0)))
    for el, f in scan.vehicles:      # routed input that duarouter dropped
        vid = el.get("id")
        if vid in seen or not keep(el):
            continue
        reason = "; ".join(dict.fromkeys(errors.get(vid, []))) or "SUMO's router found no route for it"
        vehicles.append(ResolvedVehicle(vid, el, el.get("type", "DEFAULT_VEHTYPE"),
                                        el.get("type", "DEFAULT_VEHTYPE"), f, (),
                                        f"{f}: {el.tag} {vid!r}: {reason}", 0))
    return ResolvedDemand(vehicles, vtypes, scan, cached, general)
