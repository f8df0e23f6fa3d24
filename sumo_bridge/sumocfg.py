"""The ``.sumocfg`` of a SUMO scenario: its input files and the run options the project keeps.

:func:`parse_sumocfg` reads ``<net-file>``, ``<route-files>``,
``<additional-files>`` (paths relative to the configuration) and the options
the traffic modes keep (:class:`SumoOptions`: seed, begin, end, step length,
default depart speed, which outputs are written); :func:`scenario_files`
merges them with the files given on the command line.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from sumo_bridge.network import read_xml
from vehicle_model.errors import InputError

__all__ = ["SumoOptions", "command_line_window", "is_configuration", "parse_sumocfg", "scenario_files",
           "sumo_time_s"]

_SPLIT = re.compile(r"[,\s]+")


@dataclass(frozen=True)
class SumoOptions:
    """The run options of a ``.sumocfg`` that the traffic modes keep (None: SUMO's default).

    Parameters
    ----------
    seed : int or None
    begin_s, end_s : float or None
        ``<begin>``/``<end>`` [s] (end < 0: none).
    step_length_s : float or None
    default_depart_speed : str
        ``<default.departspeed>`` (SUMO's default ``avg``).
    outputs : tuple of str
        The output options the configuration sets (``tripinfo-output``, ...).
    """

    seed: int | None = None
    begin_s: float | None = None
    end_s: float | None = None
    step_length_s: float | None = None
    default_depart_speed: str = "avg"
    outputs: tuple = ()



# --------------------------------------------------------------------------- files
def _file_list(value: str | None) -> list[str]:
    return [v for v in _SPLIT.split(value or "") if v]


_OUTPUT_TAGS = ("tripinfo-output", "fcd-output", "summary-output", "vehroute-output", "emission-output",
                "battery-output", "statistic-output", "netstate-dump", "queue-output", "edgedata-output",
                "lanechange-output", "stop-output", "collision-output", "full-output")


def _option_float(root, tag, p):
    for el in root.iter(tag):
        try:
            return float(el.get("value"))
        except (TypeError, ValueError):
            raise InputError(f"{p}: <{tag}> value {el.get('value')!r} is not a number") from None
    return None


def sumo_time_s(text) -> float:
    """A SUMO time value in seconds: ``1800``, ``1800.5`` or ``[[D:]H:]M:S`` (``0:30:00``).

    Raises ValueError when it is neither."""
    parts = str(text).strip().split(":")
    if not 1 <= len(parts) <= 4 or any(not p.strip() for p in parts):
        raise ValueError(text)
    seconds = 0.0
    for p, unit in zip(reversed(parts), (1.0, 60.0, 3600.0, 86400.0), strict=False):
        seconds += float(p) * unit
    if not math.isfinite(seconds):
        raise ValueError(text)
    return seconds


_WINDOW_OPTIONS = {"--begin": "begin_s", "-b": "begin_s", "--end": "end_s", "-e": "end_s"}


def command_line_window(args, where: str = "--sumo-args") -> dict:
    """``{"begin_s": ..., "end_s": ...}`` of SUMO options on a command line (``--end 1800``,
    ``-e 1800``, ``--end=0:30:00``; the last one wins), only the ones given.

    libsumo ignores ``--end`` (the caller steps the simulation), so the traffic run has to stop
    there itself, and the static window of the evaluated trucks is the same.

    Raises
    ------
    InputError
        A value that is not a SUMO time, or an option without a value.
    """
    args = [str(a) for a in args]
    out: dict = {}
    i = 0
    while i < len(args):
        opt, eq, value = args[i].partition("=")
        key = _WINDOW_OPTIONS.get(opt)
        if key is not None:
            if not eq:
                if i + 1 >= len(args):
                    raise InputError(f"{where}: {opt} needs a value (a time in seconds)")
                i += 1
                value = args[i]
            try:
                out[key] = sumo_time_s(value)
            except ValueError:
                raise InputError(f"{where}: {opt} {value!r} is not a time (seconds, or H:M:S)") from None
        i += 1
    return out


#: root elements of the other SUMO files (a network, routes, additionals, ...) given as a
#: configuration; any other root is read as SUMO reads it: SUMO's option loader takes the
#: options whatever the root is called (``<configuration>``, the older ``<sumoConfiguration>``
#: of many public scenarios, e.g. DLR-TS/sumo-scenarios' bologna/*/run.sumocfg)
_OTHER_ROOTS = frozenset({"net", "routes", "additional", "additionals", "edges", "nodes", "connections",
                          "tlLogics", "types", "trips", "meandata", "tripinfos", "fcd-export",
                          "emission-export", "vehroutes", "polygons", "data"})


def is_configuration(root) -> bool:
    """Whether a parsed XML root is a SUMO configuration given where a route, additional or
    network file was expected: a ``<configuration>`` or ``<sumoConfiguration>`` root, or any root
    with an ``<input>`` naming files (SUMO's option loader reads it whatever the root's name)."""
    inputs = root.find("input")
    return root.tag in ("configuration", "sumoConfiguration") or (
        inputs is not None and any(c.tag in ("net-file", "route-files", "additional-files") for c in inputs))


def parse_sumocfg(path) -> dict:
    """The input files and the run options of a ``.sumocfg``, paths relative to its folder.

    Returns
    -------
    dict
        ``net_file`` (Path or None), ``route_files`` and ``additional_files``
        (lists of Path), and ``options`` (:class:`SumoOptions`).

    Raises
    ------
    InputError
        Unreadable file, invalid XML, the root element of another SUMO file (``<routes>``,
        ``<net>``, ...), bad values.
    """
    p = Path(path)
    root = read_xml(p, "SUMO configuration")
    if root.tag in _OTHER_ROOTS:
        raise InputError(f"{p}: not a SUMO configuration (root element <{root.tag}>, "
                         "expected <configuration>)")
    base = p.parent
    out: dict = {"net_file": None, "route_files": [], "additional_files": []}
    for tag, key in (("net-file", "net_file"), ("route-files", "route_files"),
                     ("additional-files", "additional_files")):
        for el in root.iter(tag):
            if el.get("value") is None:
                raise InputError(f"{p}: <{tag}> has no value attribute")
            files = [base / f for f in _file_list(el.get("value"))]
            if key == "net_file":
                if len(files) != 1:
                    raise InputError(f"{p}: <net-file> must name one file, got {el.get('value')!r}")
                out[key] = files[0]
            else:
                out[key].extend(files)
    seed = _option_float(root, "seed", p)
    dds = next((el.get("value") for el in root.iter("default.departspeed")), None) or "avg"
    out["options"] = SumoOptions(
        seed=None if seed is None else int(seed), begin_s=_option_float(root, "begin", p),
        end_s=_option_float(root, "end", p), step_length_s=_option_float(root, "step-length", p),
        default_depart_speed=dds, outputs=tuple(t for t in _OUTPUT_TAGS if any(True for _ in root.iter(t))))
    return out


def _check_file(path: Path, where: str):
    if not path.is_file():
        raise InputError(f"{where}: {path}: no such file")


def scenario_files(configuration_file, net_file, route_files, additional_files):
    cfg = Path(configuration_file) if configuration_file else None
    files = {"net_file": None, "route_files": [], "additional_files": [], "options": SumoOptions()}
    if cfg is not None:
        files = parse_sumocfg(cfg)
    override = bool(net_file or route_files or additional_files) and cfg is not None
    if net_file:
        files["net_file"] = Path(net_file)
    if route_files:
        files["route_files"] = [Path(f) for f in route_files]
    if additional_files:
        files["additional_files"] = [Path(f) for f in additional_files]
    where = str(cfg) if cfg is not None else "scenario"
    if files["net_file"] is None:
        raise InputError(f"{where}: no network (<net-file> in the configuration, or -n NET)")
    if not files["route_files"] and not files["additional_files"]:
        raise InputError(f"{where}: no route files (<route-files> in the configuration, or -r FILES)")
    for key, tag in (("net_file", "net-file"), ("route_files", "route-files"),
                     ("additional_files", "additional-files")):
        fl = files[key] if isinstance(files[key], list) else [files[key]]
        for f in fl:
            _check_file(f, f"{cfg}: <{tag}>" if cfg is not None else f"scenario {tag}")
    return cfg, files, where, override
