"""SUMO networks and routes: read a ``.net.xml``, validate a route, walk it into a 3-D polyline.

The polyline is the raw material of an operating cycle
(:func:`sumo_bridge.cycle.cycle_from_route`): coordinates ``x, y, z`` [m],
the distance along the route [m] and, per point, the edge, lane and lane
speed limit of the stretch that starts at that point.

The network is read once into a :class:`sumo_bridge.netcache.CompactNet`
(lane shapes, lengths, speeds, permissions, connections and via lanes as
arrays) and cached on disk by the file's content, so that a second run on
the same network does not parse its XML (:func:`load_network`). A
``sumolib.net.Net`` may be passed wherever a network is taken; it is
converted once.

Walking a route
---------------
For consecutive edges ``e_i, e_i+1`` the walk takes the lane used on
``e_i``, its connection to ``e_i+1``, the connection's via (internal
junction) lane and follows the via lanes until the via id is empty, then
continues on the connection's target lane. Every lane contributes its
3-D shape (sumolib's ``getShape3D()``); the distance along a lane is its 3-D shape length scaled
to the lane's ``length`` attribute, so that distances are SUMO lane
positions and the route length is the sum of the lane lengths, internal
lanes included.

Lane choice: on the first edge the preferred lane (``lane_index``, or the
rightmost lane allowing the vehicle class) is used; on later edges the walk
stays on the lane the previous connection leads to. Where that lane has no
connection to the next edge, the nearest lane of the same edge (by index)
that does is used instead: a lane change at the start of the edge. The
lateral jump of a lane change (and the gap of a network built without
internal links) is not counted as distance (SUMO keeps the lane position on
a lane change) and is blended linearly into the new lane's shape over
:data:`LANE_CHANGE_BLEND_M` per lane width of offset, so that it does not
show up as a sharp curve.
Among the connections of a lane to the next edge the one whose target lane
is closest to the preferred lane index is taken.
"""

from __future__ import annotations

import os
import warnings
import weakref
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sumo_bridge.netcache import CompactNet, from_sumolib, read_compact
from sumo_bridge.route_files import (  # noqa: F401 - re-exported: they were defined here
    RouteStop,
    VehicleRoute,
    read_stopping_places,
    read_stops,
    read_vehicle_routes,
    read_xml,
    stop_elements,
)
from vehicle_model.errors import InputError

__all__ = [
    "LANE_CHANGE_BLEND_M",
    "LaneSpan",
    "RoutePolyline",
    "RouteStop",
    "SumoNetworkWarning",
    "VehicleRoute",
    "clear_network_cache",
    "load_network",
    "read_stopping_places",
    "read_stops",
    "read_vehicle_routes",
    "stop_elements",
    "read_xml",
    "resolve_route",
    "route_polyline",
]

#: distance over which a lane change's offset is blended into the new lane, per lane width
#: (3.2 m) of offset, at least once [m]
LANE_CHANGE_BLEND_M = 100.0
#: two lane ends closer than this are the same point [m]
_JOIN_TOL_M = 0.2

_NET_CACHE: dict = {}
_FROM_SUMOLIB: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class SumoNetworkWarning(UserWarning):
    """A SUMO network or route is usable but doubtful (e.g. it has no elevation)."""


# --------------------------------------------------------------------------- network
def load_network(path, *, cache: bool = True) -> CompactNet:
    """Read a SUMO network with its internal (junction) lanes, cached on disk and per process.

    Parameters
    ----------
    path : str or os.PathLike
        ``.net.xml`` or ``.net.xml.gz`` file.
    cache : bool
        Use the on-disk cache (:mod:`sumo_bridge.netcache`): the compact form
        is stored under ``<cache root>/network/`` keyed by the file's content,
        so a later process on the same file does not parse the XML again.

    Returns
    -------
    sumo_bridge.netcache.CompactNet
        What routes, cycles and maps need of the network, extracted from
        ``sumolib.net.readNet(path, withInternal=True)``. The same object is
        returned for the same file as long as its size and modification time
        are unchanged; do not modify it.

    Raises
    ------
    InputError
        The file is missing, is not a readable SUMO network, or has no edges.
    """
    p = Path(path)
    try:
        st = p.stat()
    except OSError as exc:
        raise InputError(f"{p}: cannot read SUMO network ({exc.strerror or 'missing'})") from None
    if not p.is_file():
        raise InputError(f"{p}: cannot read SUMO network (not a file)")
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    net = _NET_CACHE.get(key)
    if net is None:
        net, _cached = read_compact(p, _read_sumolib, use_cache=cache)
        if not any(f == "" for f in net.edge_function):
            raise InputError(f"{p}: no edges found (is it a SUMO .net.xml network?)")
        _NET_CACHE[key] = net
    return net


def _read_sumolib(p: Path):
    """``sumolib.net.readNet(p, withInternal=True)``; any failure is a one-line InputError."""
    import sumolib

    try:
        return sumolib.net.readNet(str(p), withInternal=True)
    except Exception as exc:  # lxml/sax/gzip errors: anything means "not a network"
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{p}: not a readable SUMO network ({msg})") from None


def clear_network_cache() -> None:
    """Forget the networks read by :func:`load_network` in this process (not the disk cache)."""
    _NET_CACHE.clear()
    _FROM_SUMOLIB.clear()
    _WALKS.clear()
    _LANE_POINTS.clear()


def _as_net(net_or_path) -> CompactNet:
    """A CompactNet from a path, a CompactNet, or a ``sumolib.net.Net`` (converted once)."""
    if isinstance(net_or_path, CompactNet):
        return net_or_path
    if isinstance(net_or_path, (str, os.PathLike)):
        return load_network(net_or_path)
    hit = _FROM_SUMOLIB.get(net_or_path)
    if hit is None:
        hit = _FROM_SUMOLIB[net_or_path] = from_sumolib(net_or_path)
    return hit


def _edge(net, edge_id, what="route") -> int:
    e = net.edge_index.get(edge_id)
    if e is None:
        raise InputError(f"{what}: unknown edge {edge_id!r} (not in the network)")
    return e


def resolve_route(net, edges=None, from_edge=None, to_edge=None, vclass="truck", fastest: bool = True):
    """A validated list of (normal) edge ids for a route.

    Parameters
    ----------
    net : CompactNet, sumolib.net.Net or path
        The network (a path is read with :func:`load_network`).
    edges : sequence of str or str, optional
        The route's edge ids (a string is split at whitespace, as in SUMO's
        ``<route edges="...">``). Internal edges (ids starting with ``:``)
        are dropped: the walk adds them.
    from_edge, to_edge : str, optional
        Instead of ``edges``: the fastest path (travel time at the lanes' speed
        limits, internal lanes included, as SUMO's router routes a trip) from
        ``from_edge`` to ``to_edge`` that ``vclass`` may use (sumolib's
        ``net.getFastestPath(a, b, vClass=vclass)``, computed by
        :meth:`CompactNet.shortest_path`); with ``fastest=False`` the shortest
        (by length, ``getShortestPath``).
    vclass : str
        SUMO vehicle class the route must permit.

    Returns
    -------
    list of str

    Raises
    ------
    InputError
        Unknown edge, an edge ``vclass`` may not use, consecutive edges that
        are not connected (or whose connections exclude ``vclass``), or no
        path between ``from_edge`` and ``to_edge``.
    """
    net = _as_net(net)
    if edges is not None and (from_edge is not None or to_edge is not None):
        raise InputError("route: give either the edges or from/to edges, not both")
    if edges is None:
        if from_edge is None or to_edge is None:
            raise InputError("route: give the edges, or both a from and a to edge")
        a = _edge(net, from_edge, "route from")
        b = _edge(net, to_edge, "route to")
        for e in (a, b):
            if not net.is_normal(e):
                raise InputError(f"route: edge {net.edge_ids[e]!r} is an internal (junction) edge; "
                                 "give normal edges")
            if not net.edge_allows(e, vclass):
                raise InputError(f"route: edge {net.edge_ids[e]!r} does not allow vClass {vclass}")
        path = net.shortest_path(a, b, vclass, fastest=fastest)
        if path is None:
            raise InputError(f"route: no path for vClass {vclass} from edge {from_edge!r} "
                             f"to edge {to_edge!r}")
        ids = [net.edge_ids[e] for e in path if net.is_normal(e)]
    else:
        ids = edges.split() if isinstance(edges, str) else [str(e) for e in edges]
        ids = [e for e in ids if not e.startswith(":")]
    if not ids:
        raise InputError("route: no edges")
    objs = [_edge(net, e) for e in ids]
    for e in objs:
        if not net.edge_allows(e, vclass):
            raise InputError(f"route: edge {net.edge_ids[e]!r} does not allow vClass {vclass}")
    for a, b in zip(objs[:-1], objs[1:], strict=True):
        if b not in net.edge_out(a):
            raise InputError(f"route: edges {net.edge_ids[a]!r} and {net.edge_ids[b]!r} are not "
                             "connected")
        if b not in net.allowed_out(a, vclass):
            raise InputError(f"route: the connection from edge {net.edge_ids[a]!r} to edge "
                             f"{net.edge_ids[b]!r} does not allow vClass {vclass}")
    return ids


# --------------------------------------------------------------------------- polyline
@dataclass(frozen=True)
class LaneSpan:
    """One lane of a walked route.

    Parameters
    ----------
    lane_id, edge_id : str
        SUMO ids (internal ones start with ``:``).
    start_m : float
        Distance along the route where the lane starts [m].
    length_m : float
        SUMO lane length [m].
    speed_limit_mps : float
        The lane's speed [m/s].
    """

    lane_id: str
    edge_id: str
    start_m: float
    length_m: float
    speed_limit_mps: float

    @property
    def end_m(self) -> float:
        return self.start_m + self.length_m

    @property
    def internal(self) -> bool:
        return self.edge_id.startswith(":")


@dataclass(frozen=True, eq=False)
class RoutePolyline:
    """A route walked into one 3-D polyline (see the module docstring).

    Arrays have one entry per point. ``edge_id``, ``lane_id`` and
    ``speed_limit_mps`` belong to the stretch from the point to the next one
    (the last point repeats the last lane's values).

    Parameters
    ----------
    x_m, y_m, z_m : numpy.ndarray
        Coordinates [m] (network coordinates; lane changes blended).
    distance_m : numpy.ndarray
        Distance along the route [m], strictly increasing from 0
        (SUMO lane positions, 3-D).
    edge_id, lane_id : numpy.ndarray of str
        Edge and lane of the stretch starting at each point.
    speed_limit_mps : numpy.ndarray
        Lane speed [m/s] of that stretch.
    spans : tuple of LaneSpan
        The lanes in route order.
    edges : tuple of str
        The route's normal edges.
    flat : bool
        True when the route has no elevation (all z = 0).
    """

    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    distance_m: np.ndarray
    edge_id: np.ndarray
    lane_id: np.ndarray
    speed_limit_mps: np.ndarray
    spans: tuple[LaneSpan, ...]
    edges: tuple[str, ...]
    flat: bool = False

    @property
    def length_m(self) -> float:
        """Route length [m] (the sum of the lane lengths)."""
        return float(self.distance_m[-1])

    def edge_start_m(self, edge_id: str, after_m: float = 0.0) -> float:
        """Distance where the first occurrence of ``edge_id`` not ending before ``after_m`` starts [m].

        An occurrence that contains ``after_m`` counts (two stops on one edge).

        Raises
        ------
        KeyError
            The edge is not on the route after ``after_m``.
        """
        for span in self.spans:
            if span.edge_id == edge_id and span.end_m >= after_m - 1e-6:
                return span.start_m
        raise KeyError(edge_id)


def _lanes_allowing(net, edge, vclass):
    return [ln for ln in net.edge_lanes(edge) if net.lane_allows(ln, vclass)]


def _preferred_index(net, edge, lane_index, vclass):
    lanes = _lanes_allowing(net, edge, vclass)
    if lane_index is None:
        return net.lane_index(lanes[0])  # SUMO index 0 is the rightmost lane
    k = min(int(lane_index), net.lane_count(edge) - 1)
    return min((net.lane_index(ln) for ln in lanes), key=lambda i: (abs(i - k), i))


def _connections_to(net, lane, next_edge, vclass):
    return [c for c in net.lane_out(lane)
            if net.conn_to_edge(c) == next_edge and net.conn_allows(c, vclass)
            and net.lane_allows(net.conn_to_lane_of(c), vclass)]


def _pick_lane(net, edge, start_index, next_edge, vclass):
    """Lane of ``edge`` nearest to ``start_index`` that allows vclass and reaches next_edge."""
    lanes = _lanes_allowing(net, edge, vclass)
    if next_edge is not None:
        lanes = [ln for ln in lanes if _connections_to(net, ln, next_edge, vclass)]
    if not lanes:
        raise InputError(f"route: no lane of edge {net.edge_ids[edge]!r} connects to edge "
                         f"{net.edge_ids[next_edge]!r} for this vClass")
    return min(lanes, key=lambda ln: (abs(net.lane_index(ln) - start_index), net.lane_index(ln)))


#: the lane shapes of :func:`_lane_points` by network (the routes of a scenario share most
#: lanes: 300 routes on a 10 x 10 grid visit 6,252 lanes, far fewer distinct ones)
_LANE_POINTS: dict = {}


def _lane_points(net, lane):
    """3-D shape of a lane and the lane position of each point [m] (read-only arrays, memoised
    per network object)."""
    hit = _LANE_POINTS.get(id(net))
    if hit is None or hit[0] is not net:
        if len(_LANE_POINTS) >= 4:
            _LANE_POINTS.pop(next(iter(_LANE_POINTS)))
        hit = _LANE_POINTS[id(net)] = (net, {})
    lanes = hit[1]
    out = lanes.get(lane)
    if out is None:
        out = lanes[lane] = _lane_points_uncached(net, lane)
        for a in out:
            a.flags.writeable = False
    return out


def _lane_points_uncached(net, lane):
    pts = net.lane_shape(lane)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    pts, seg = pts[keep], seg[keep[1:]]
    length = net.lane_length(lane)
    total = float(seg.sum())
    if pts.shape[0] < 2 or total <= 1e-9:
        # degenerate shape: a straight stretch of the lane's length
        p0 = pts[0]
        pts = np.vstack([p0, p0 + np.array([1e-9, 0.0, 0.0])])
        return pts, np.array([0.0, length])
    return pts, np.concatenate([[0.0], np.cumsum(seg)]) * (length / total)


def route_polyline(net, edges, lane_index=None, vclass="truck"):
    """Walk a route into one 3-D polyline, internal junction lanes included.

    Parameters
    ----------
    net : sumolib.net.Net or path
        Network read with internal lanes (:func:`load_network`).
    edges : sequence of str or str
        Route edges (validated with :func:`resolve_route`).
    lane_index : int, optional
        Preferred lane index on every edge (0 = rightmost; clamped to the
        edge's lanes allowing ``vclass``). It must exist on at least one edge
        of the route (else InputError naming the widest edge and its lane
        count). Default: the rightmost lane that allows ``vclass``. See the
        module docstring for lane changes.
    vclass : str
        SUMO vehicle class.

    Returns
    -------
    RoutePolyline

    Warns
    -----
    SumoNetworkWarning
        The route has no elevation (every z is 0): the cycle will be flat.
    """
    return _route_polyline(_as_net(net), edges, lane_index, vclass, stacklevel=3)


def _check_lane_index(net, objs, lane_index) -> None:
    """A preferred lane index must exist on at least one edge of the route (0 = rightmost)."""
    if lane_index is None:
        return
    if int(lane_index) != lane_index or lane_index < 0:
        raise InputError(f"route: lane index must be an integer >= 0 (0 is the rightmost lane), "
                         f"got {lane_index}")
    widest = max(objs, key=net.lane_count)
    if lane_index >= net.lane_count(widest):
        n = net.lane_count(widest)
        raise InputError(f"route: lane index {lane_index} is out of range: no edge of the route has "
                         f"that many lanes (edge {net.edge_ids[widest]!r}, the widest, has {n} "
                         f"lane{'s' if n != 1 else ''}: index 0..{n - 1})")


def _walk_lanes(net, objs, lane_index, vclass) -> list[int]:
    """The lanes driven on the route's edges, internal lanes included (module docstring)."""
    lanes = []  # in route order
    pref = _preferred_index(net, objs[0], lane_index, vclass)
    entry = None
    for i, edge in enumerate(objs):
        nxt = objs[i + 1] if i + 1 < len(objs) else None
        start = pref if entry is None else net.lane_index(entry)
        if entry is not None and net.lane_allows(entry, vclass) and (
                nxt is None or _connections_to(net, entry, nxt, vclass)):
            lane = entry
        else:
            lane = _pick_lane(net, edge, start, nxt, vclass)
        lanes.append(lane)
        if nxt is None:
            break
        pref_next = _preferred_index(net, nxt, lane_index, vclass)
        conn = min(_connections_to(net, lane, nxt, vclass),
                   key=lambda c: (abs(net.lane_index(net.conn_to_lane_of(c)) - pref_next),
                                  net.lane_index(net.conn_to_lane_of(c))))
        lanes.extend(net.via_chain(conn))
        entry = net.conn_to_lane_of(conn)
    return lanes


#: walked routes of this process by (network, edges, lane, vClass): the scenario's loading, the
#: traffic run's route maps and a rebuilt cycle walk the same routes (at most this many kept)
_WALKS: dict = {}
_WALKS_MAX = 4096


def _route_polyline(net, edges, lane_index, vclass, stacklevel):
    net = _as_net(net)
    key = (id(net), edges if isinstance(edges, str) else tuple(edges), lane_index, vclass)
    hit = _WALKS.get(key)
    if hit is not None and hit[0] is net:
        return hit[1]
    pl = _walk_route(net, edges, lane_index, vclass, stacklevel + 1)
    if len(_WALKS) >= _WALKS_MAX:
        _WALKS.pop(next(iter(_WALKS)))
    _WALKS[key] = (net, pl)
    return pl


def _walk_route(net, edges, lane_index, vclass, stacklevel):
    ids = resolve_route(net, edges, vclass=vclass)
    objs = [net.edge_index[e] for e in ids]
    _check_lane_index(net, objs, lane_index)
    lanes = _walk_lanes(net, objs, lane_index, vclass)

    xs, ds, eids, lids, vs, spans = [], [], [], [], [], []
    pos = 0.0
    last = None
    for lane in lanes:
        length = net.lane_length(lane)
        if length <= 1e-6:
            continue
        pts, cum = _lane_points(net, lane)
        eid, lid = net.edge_ids[net.lane_edge_of(lane)], net.lane_id(lane)
        v = float(net.lane_speed_mps[lane])
        spans.append(LaneSpan(lid, eid, pos, length, v))
        if last is not None:
            offset = last - pts[0]
            if np.linalg.norm(offset) > _JOIN_TOL_M:
                shift = max(np.linalg.norm(offset) / 3.2, 1.0)  # in lane widths
                blend = min(LANE_CHANGE_BLEND_M * shift, cum[-1])
                if blend < cum[-1] and not np.isclose(cum, blend).any():
                    # a vertex where the blend ends, so that it ends there
                    j = int(np.searchsorted(cum, blend))
                    q = np.array([np.interp(blend, cum, pts[:, i]) for i in range(3)])
                    pts = np.insert(pts, j, q, axis=0)
                    cum = np.insert(cum, j, blend)
                w = np.clip(1.0 - cum / blend, 0.0, 1.0)
                pts = pts + w[:, None] * offset[None, :]
            # the first point coincides with the previous lane's end: it now starts this lane
            pts, cum = pts[1:], cum[1:]
            eids[-1], lids[-1], vs[-1] = eid, lid, v
        xs.append(pts)
        ds.append(cum + pos)
        eids.extend([eid] * len(cum))
        lids.extend([lid] * len(cum))
        vs.extend([v] * len(cum))
        pos += length
        last = pts[-1] if len(pts) else last
    p = np.vstack(xs)
    d = np.concatenate(ds)
    eid_a = np.array(eids, dtype=object)
    # last point: the end of the route, attributes of the last lane
    flat = bool(np.all(np.abs(p[:, 2]) < 1e-9))
    if flat:
        warnings.warn(f"route {ids[0]} .. {ids[-1]}: the route has no elevation (every z is 0; "
                      "a 2-D network?); the cycle will be flat (grade 0). Build the network "
                      "from 3-D shapes or a DEM (netconvert --heightmap.geotiff / --osm.elevation)",
                      SumoNetworkWarning, stacklevel=stacklevel)
    return RoutePolyline(
        x_m=p[:, 0].copy(), y_m=p[:, 1].copy(), z_m=p[:, 2].copy(), distance_m=d, edge_id=eid_a,
        lane_id=np.array(lids, dtype=object), speed_limit_mps=np.array(vs, dtype=np.float64),
        spans=tuple(spans), edges=tuple(ids), flat=flat,
    )
