"""A compact, picklable form of a SUMO network, cached on disk by the file's content.

``sumolib.net.readNet`` builds a graph of Python objects (edges, lanes,
connections, nodes with foes and traffic lights) that cannot be pickled and
takes seconds on a city network (Bad Hersfeld, 39 k lanes: 4-7 s). What the
route walker (:mod:`sumo_bridge.network`), the cycle builder and the HTML map
need is much less: per lane its 3-D shape, length, speed, allowed vClasses
and index; per edge its lanes, function and nodes; the connections with their
via (internal junction) lanes. :class:`CompactNet` holds exactly that as
numpy arrays and lists, and :func:`read_compact` keeps it under
``<cache root>/network/`` (:func:`sumo_bridge.demand.cache_dir`, which honours
``TRUCK_ENERGY_CACHE``), keyed by the SHA-256 of the network file's bytes, the
cache format version and the sumolib version. A second run on the same
network reads the pickle and never calls ``readNet``.

The compact form is extracted from sumolib's own reading
(:func:`from_sumolib`, ``readNet(path, withInternal=True)``), so its lanes,
lane ids (``<edge>_<index>``, sumolib's), shapes (``getShape3D``),
permissions and connections (each lane's ``getOutgoing()`` in sumolib's
order) are sumolib's: routes and cycles are the same with or without the
cache. An entry that cannot be read (truncated, another format) is rebuilt
and replaced; entries are written to a temporary file and renamed, so a
reader never sees a partial one.
"""

from __future__ import annotations

import functools
import heapq
import os
import pickle
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["FORMAT_VERSION", "CompactNet", "cache_key", "from_sumolib", "read_compact"]

#: version of the on-disk layout; part of the cache key (bump on any change of CompactNet's fields)
FORMAT_VERSION = 1

_ARRAYS = ("edge_lane_start", "lane_edge", "lane_length_m", "lane_speed_mps", "lane_allow",
           "shape_start", "shape_xyz_m", "conn_from_lane", "conn_to_lane", "conn_via_lane",
           "conn_allow", "lane_conn_start")
_LISTS = ("edge_ids", "edge_function", "edge_from", "edge_to", "allow_sets")


class CompactNet:
    """The parts of a SUMO network that routes, cycles and maps use (see the module docstring).

    Lanes are numbered globally, the lanes of edge ``e`` being
    ``edge_lane_start[e] .. edge_lane_start[e + 1] - 1`` in index order;
    connections are numbered in the order of their from-lane's
    ``getOutgoing()``, those of lane ``l`` being
    ``lane_conn_start[l] .. lane_conn_start[l + 1] - 1``.

    Attributes
    ----------
    source : str
        The network file (for messages).
    edge_ids, edge_function : list of str
        Edge id and SUMO function (``""`` normal, ``internal``, ``crossing``,
        ``walkingarea``), in the file's order.
    edge_from, edge_to : list of str
        From and to node (the junction for internal edges).
    edge_lane_start : numpy.ndarray of int64
        Offsets of each edge's lanes (length ``n_edges + 1``).
    lane_edge : numpy.ndarray of int64
        Edge of each lane.
    lane_length_m, lane_speed_mps : numpy.ndarray
        Lane ``length`` [m] and ``speed`` [m/s].
    lane_allow, conn_allow : numpy.ndarray of int32
        Index into ``allow_sets`` (the vClasses a lane or connection allows).
    allow_sets : list of frozenset of str
    shape_start : numpy.ndarray of int64
        Offsets of each lane's shape points in ``shape_xyz_m``.
    shape_xyz_m : numpy.ndarray, shape (n, 3)
        Lane shape points ``x, y, z`` [m] (``lane.getShape3D()``).
    conn_from_lane, conn_to_lane, conn_via_lane : numpy.ndarray of int64
        Lanes of each connection (via: the first internal lane, -1 none).
    lane_conn_start : numpy.ndarray of int64
        Offsets of each lane's outgoing connections.
    """

    def __init__(self, source: str, **parts):
        self.source = str(source)
        for name in _ARRAYS + _LISTS:
            setattr(self, name, parts[name])
        self.edge_index = {e: i for i, e in enumerate(self.edge_ids)}
        # plain lists for the walker's scalar look-ups (numpy item access is slower)
        self._lane_edge = self.lane_edge.tolist()
        self._edge_lane_start = self.edge_lane_start.tolist()
        self._lane_conn_start = self.lane_conn_start.tolist()
        self._conn_to_lane = self.conn_to_lane.tolist()
        self._conn_via_lane = self.conn_via_lane.tolist()
        self._lane_allow = self.lane_allow.tolist()
        self._conn_allow = self.conn_allow.tolist()
        self._lane_length = self.lane_length_m.tolist()
        self._lane_speed = self.lane_speed_mps.tolist()
        self._edge_out: dict = {}

    # ------------------------------------------------------------------ sizes and ids
    @property
    def n_edges(self) -> int:
        return len(self.edge_ids)

    @property
    def n_lanes(self) -> int:
        return len(self._lane_edge)

    def has_edge(self, edge_id: str) -> bool:
        return edge_id in self.edge_index

    def lane_id(self, lane: int) -> str:
        """sumolib's lane id ``<edge>_<index>``."""
        e = self._lane_edge[lane]
        return f"{self.edge_ids[e]}_{lane - self._edge_lane_start[e]}"

    def lane_by_id(self, lane_id: str) -> int:
        """The lane number of a lane id (KeyError if there is none)."""
        edge_id, _, k = lane_id.rpartition("_")
        e = self.edge_index[edge_id]
        i = int(k)
        n = self._edge_lane_start[e + 1] - self._edge_lane_start[e]
        if not 0 <= i < n:
            raise KeyError(lane_id)
        return self._edge_lane_start[e] + i

    # ------------------------------------------------------------------ edges and lanes
    def edge_lanes(self, edge: int) -> range:
        return range(self._edge_lane_start[edge], self._edge_lane_start[edge + 1])

    def lane_count(self, edge: int) -> int:
        return self._edge_lane_start[edge + 1] - self._edge_lane_start[edge]

    def lane_index(self, lane: int) -> int:
        """SUMO's lane index on its edge (0 = rightmost)."""
        return lane - self._edge_lane_start[self._lane_edge[lane]]

    def lane_edge_of(self, lane: int) -> int:
        return self._lane_edge[lane]

    def lane_length(self, lane: int) -> float:
        return self._lane_length[lane]

    def edge_length(self, edge: int) -> float:
        """sumolib's ``Edge.getLength()``: the length of the edge's first lane [m]."""
        return self._lane_length[self._edge_lane_start[edge]]

    def is_normal(self, edge: int) -> bool:
        return self.edge_function[edge] == ""

    def lane_shape(self, lane: int) -> np.ndarray:
        """The lane's 3-D shape points, shape (n, 3) [m] (a view; do not modify)."""
        return self.shape_xyz_m[self.shape_start[lane]:self.shape_start[lane + 1]]

    def lane_allows(self, lane: int, vclass) -> bool:
        return vclass is None or vclass == "ignoring" or vclass in self.allow_sets[self._lane_allow[lane]]

    def edge_allows(self, edge: int, vclass) -> bool:
        """True if a lane of the edge allows ``vclass`` (sumolib's ``Edge.allows``)."""
        return any(self.lane_allows(ln, vclass) for ln in self.edge_lanes(edge))

    # ------------------------------------------------------------------ connections
    def lane_out(self, lane: int) -> range:
        """The lane's outgoing connections (sumolib's ``lane.getOutgoing()`` order)."""
        return range(self._lane_conn_start[lane], self._lane_conn_start[lane + 1])

    def conn_to_lane_of(self, conn: int) -> int:
        return self._conn_to_lane[conn]

    def conn_to_edge(self, conn: int) -> int:
        return self._lane_edge[self._conn_to_lane[conn]]

    def conn_via(self, conn: int) -> int:
        """The connection's first via (internal) lane, -1 if none."""
        return self._conn_via_lane[conn]

    def conn_allows(self, conn: int, vclass) -> bool:
        return vclass is None or vclass == "ignoring" or vclass in self.allow_sets[self._conn_allow[conn]]

    def via_chain(self, conn: int) -> list[int]:
        """The internal lanes of a connection: its via lane, then each via lane's first
        outgoing connection's via lane, until there is none (sumolib's walk)."""
        out = []
        via = self._conn_via_lane[conn]
        while via >= 0:
            out.append(via)
            first = self._lane_conn_start[via]
            via = self._conn_via_lane[first] if first < self._lane_conn_start[via + 1] else -1
        return out

    def edge_out(self, edge: int) -> dict:
        """Target edge -> the connections to it from the edge's lanes (sumolib's
        ``Edge.getOutgoing()``, any vClass)."""
        hit = self._edge_out.get(edge)
        if hit is None:
            hit = {}
            for ln in self.edge_lanes(edge):
                for c in self.lane_out(ln):
                    hit.setdefault(self.conn_to_edge(c), []).append(c)
            self._edge_out[edge] = hit
        return hit

    def allowed_out(self, edge: int, vclass) -> dict:
        """``edge_out`` restricted to connections whose from lane, to lane and self allow
        ``vclass`` (sumolib's ``Edge.getAllowedOutgoing``)."""
        out = {}
        for e2, conns in self.edge_out(edge).items():
            ok = [c for c in conns if self.lane_allows(self.conn_from_lane[c], vclass)
                  and self.lane_allows(self._conn_to_lane[c], vclass) and self.conn_allows(c, vclass)]
            if ok:
                out[e2] = ok
        return out

    def edge_speed(self, edge: int) -> float:
        """The speed limit of the edge's lane that :meth:`edge_length` measures [m/s]."""
        return self._lane_speed[self._edge_lane_start[edge]]

    def shortest_path(self, from_edge: int, to_edge: int, vclass, fastest: bool = False):
        """sumolib's ``Net.getShortestPath(a, b, vClass=vclass)`` on this network (with
        ``fastest``: ``Net.getFastestPath``).

        Dijkstra over edges; the cost of entering an edge is its length plus the
        shortest via-lane chain of the allowed connections to it (``fastest``: each
        length over its speed limit, the travel time); ties are broken as sumolib's
        heap breaks them (by edge id). Returns the list of edge numbers from
        ``from_edge`` to ``to_edge``, or None when there is no path.
        """
        ids = self.edge_ids
        dist = {from_edge: (0.0, None)}
        seen = set()
        q = [(0.0, ids[from_edge], "", from_edge)]
        internal_cost: dict = {}
        while q:
            cost, _id, _prev, e1 = heapq.heappop(q)
            if e1 in seen:
                continue
            seen.add(e1)
            if e1 == to_edge:
                path = [e1]
                pred = dist[e1][1]
                while pred is not None:
                    path.append(pred)
                    pred = dist[pred][1]
                return path[::-1]
            for e2, conns in self.allowed_out(e1, vclass).items():
                if e2 in seen:
                    continue
                new = cost + self.edge_length(e2) / (self.edge_speed(e2) if fastest else 1.0)
                key = (e1, e2)
                if key not in internal_cost:
                    internal_cost[key] = self._internal_cost(conns, fastest)
                extra = internal_cost[key]
                if extra is not None:
                    new += extra
                if e2 not in dist or new < dist[e2][0]:
                    dist[e2] = (new, e1)
                    heapq.heappush(q, (new, ids[e2], ids[e1], e2))
        return None

    def _internal_cost(self, conns, fastest: bool = False):
        """sumolib's ``Net.getInternalPath``: the least via-chain length [m] of the
        connections (``fastest``: travel time [s]), None if none has a via lane."""
        best = None
        for c in conns:
            chain = self.via_chain(c)
            if chain:
                cost = 0
                for ln in chain:
                    cost += self._lane_length[ln] / (self._lane_speed[ln] if fastest else 1.0)
                if best is None or cost < best:
                    best = cost
        return best

    # ------------------------------------------------------------------ persistence
    def parts(self) -> dict:
        return {name: getattr(self, name) for name in _ARRAYS + _LISTS}


# --------------------------------------------------------------------------- extraction
def from_sumolib(net, source: str = "") -> CompactNet:
    """The compact form of a network read by ``sumolib.net.readNet(..., withInternal=True)``."""
    edges = list(net.getEdges(withInternal=True))
    lane_pos: dict = {}
    lane_id_pos: dict = {}
    lanes = []
    edge_lane_start = [0]
    for e in edges:
        eid = e.getID()
        for k, ln in enumerate(e.getLanes()):
            lane_pos[id(ln)] = len(lanes)
            lane_id_pos[f"{eid}_{k}"] = len(lanes)   # sumolib's Lane.getID()
            lanes.append(ln)
        edge_lane_start.append(len(lanes))
    lane_of_edge = np.repeat(np.arange(len(edges), dtype=np.int64),
                             np.diff(np.asarray(edge_lane_start, dtype=np.int64)))
    sets: dict = {}
    by_object: dict = {}   # sumolib shares one set object among lanes without allow/disallow

    def allow_index(allowed) -> int:
        hit = by_object.get(id(allowed))
        if hit is None:
            hit = by_object[id(allowed)] = sets.setdefault(frozenset(allowed), len(sets))
        return hit

    shape_start = [0]
    points = []
    conn_from, conn_to, conn_via, conn_allow, lane_conn_start = [], [], [], [], [0]
    lane_allow = []
    for i, ln in enumerate(lanes):
        shp = ln.getShape3D()
        points.extend(shp)
        shape_start.append(len(points))
        lane_allow.append(allow_index(ln.getPermissions()))
        for c in ln.getOutgoing():
            conn_from.append(i)
            conn_to.append(lane_pos[id(c.getToLane())])
            via = c.getViaLaneID() or ""
            conn_via.append(lane_id_pos.get(via, -1) if via else -1)
            conn_allow.append(allow_index(c._allowed))  # noqa: SLF001 - sumolib has no getter
        lane_conn_start.append(len(conn_from))

    def i64(v):
        return np.asarray(v, dtype=np.int64)

    xyz = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return CompactNet(
        source,
        edge_ids=[e.getID() for e in edges], edge_function=[e.getFunction() for e in edges],
        edge_from=[_node_id(e.getFromNode()) for e in edges],
        edge_to=[_node_id(e.getToNode()) for e in edges],
        edge_lane_start=i64(edge_lane_start), lane_edge=lane_of_edge,
        lane_length_m=np.asarray([ln.getLength() for ln in lanes], dtype=np.float64),
        lane_speed_mps=np.asarray([ln.getSpeed() for ln in lanes], dtype=np.float64),
        lane_allow=np.asarray(lane_allow, dtype=np.int32), allow_sets=list(sets),
        shape_start=i64(shape_start), shape_xyz_m=xyz,
        conn_from_lane=i64(conn_from), conn_to_lane=i64(conn_to), conn_via_lane=i64(conn_via),
        conn_allow=np.asarray(conn_allow, dtype=np.int32), lane_conn_start=i64(lane_conn_start),
    )


def _node_id(node) -> str:
    return node.getID() if node is not None else ""


# --------------------------------------------------------------------------- disk cache
@functools.lru_cache(maxsize=1)
def _sumolib_version() -> str:
    """The installed sumolib's version, from its ``.dist-info`` folder's name (``importlib.metadata``
    scans every installed distribution: 50 ms); a sumolib without one (a SUMO_HOME checkout) is
    named by its ``__init__.py``'s size and modification time."""
    import importlib.util

    spec = importlib.util.find_spec("sumolib")
    if spec is None or spec.origin is None:
        return "none"
    pkg = Path(spec.origin).parent
    found = sorted(pkg.parent.glob("sumolib-*.dist-info"))
    if found:
        return found[-1].name[len("sumolib-"):-len(".dist-info")]
    st = Path(spec.origin).stat()
    return f"src{st.st_size}-{st.st_mtime_ns}"


def cache_key(path) -> str:
    """The cache key of a network file: SHA-256 of its bytes, format and sumolib version."""
    from sumo_bridge.demand import file_digest

    return f"{file_digest(path)[:40]}-v{FORMAT_VERSION}-sumolib{_sumolib_version()}"


def _cache_folder():
    from sumo_bridge.demand import cache_dir
    from vehicle_model.errors import InputError

    try:
        return cache_dir("network")
    except InputError:
        return None  # no writable cache: read the network every time


def _load_entry(entry: Path, key: str, source: str) -> CompactNet | None:
    try:
        with open(entry, "rb") as fh:
            data = pickle.load(fh)
        if data.get("key") != key:
            return None
        return CompactNet(source, **data["parts"])
    except Exception:  # noqa: BLE001 - a damaged or foreign entry is rebuilt
        return None


def _store_entry(folder: Path, entry: Path, key: str, compact: CompactNet) -> None:
    try:
        fd, tmp = tempfile.mkstemp(prefix=entry.name + ".", suffix=".tmp", dir=folder)
        try:
            with os.fdopen(fd, "wb") as fh:
                pickle.dump({"key": key, "parts": compact.parts()}, fh, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, entry)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        pass  # a full or read-only cache only costs the next run a re-read


def read_compact(path, read_sumolib, use_cache: bool = True) -> tuple[CompactNet, bool]:
    """The compact network of a file, from the disk cache or read (and then cached).

    Parameters
    ----------
    path : pathlib.Path
        The network file.
    read_sumolib : callable
        ``read_sumolib(path) -> sumolib.net.Net`` (raises InputError on a bad file).
    use_cache : bool
        Read and write the disk cache.

    Returns
    -------
    (CompactNet, bool)
        The network and whether it came from the cache.
    """
    folder = _cache_folder() if use_cache else None
    if folder is not None:
        key = cache_key(path)
        entry = folder / f"{key}.pkl"
        if entry.is_file():
            hit = _load_entry(entry, key, str(path))
            if hit is not None:
                return hit, True
    compact = from_sumolib(read_sumolib(path), str(path))
    if folder is not None:
        _store_entry(folder, entry, key, compact)
    return compact, False
