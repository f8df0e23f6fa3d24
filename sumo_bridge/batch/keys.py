"""Content keys of the batch inputs: a case id changes when any file or option it depends on changes.

A stored result is reused only while its ``case_id`` is the same, so the id
hashes what the result depends on, by content, never by path:

* a cycle file: its bytes;
* a SUMO scenario: the bytes of the ``.sumocfg``, its network, route and
  additional files, and of every vehicle TOML file that a
  ``truck_energy.vehicle`` param in them names (each candidate location
  the scenario reader looks in);
* a vehicle: every parameter of the model (:func:`vehicle_digest`), so a
  TOML edit that changes a value changes the id, a comment does not;
* the options: configuration, traffic mode, start SoC, grid step, seed;
* the cost parameters (:func:`costs_digest`): a changed price computes the
  cases again (their TCO columns are part of the stored result).

Paths stay in the rows as display labels only.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

__all__ = ["digest", "case_digest", "case_tail", "vehicle_digest", "costs_digest", "ContentKeys"]

_BLOCK = 1 << 20


#: the canonical JSON (``json.dumps(obj, sort_keys=True, default=str)``; one encoder, not one per call)
_dumps = json.JSONEncoder(sort_keys=True, default=str).encode


def digest(obj) -> str:
    """SHA-1 (hex) of the canonical JSON of ``obj``."""
    return hashlib.sha1(_dumps(obj).encode()).hexdigest()


def case_tail(rest: dict) -> str | None:
    """The canonical JSON of a case key after its configuration (:func:`case_digest`); None when
    ``rest`` has a key that sorts before ``"config"``."""
    if "config" in rest or any(k < "config" for k in rest):
        return None
    return (", " + _dumps(rest)[1:]) if rest else "}"


def case_digest(config: dict, rest: dict, tail: str | None = None) -> str:
    """``digest({"config": config, **rest})``, with the JSON of ``rest`` encoded once by the caller.

    A grid's cases differ in their configuration only (``rest``: source, truck,
    vehicle, traffic, ... shared by all configurations of a truck), so the
    canonical JSON is the configuration's spliced into ``tail`` =
    :func:`case_tail` of the rest: the same bytes as :func:`digest` of the whole
    (keys sorted, ``"config"`` first of them), the same case ids.
    """
    tail = case_tail(rest) if tail is None else tail
    if tail is None:
        return digest({"config": config, **rest})
    return hashlib.sha1(('{"config": ' + _dumps(config) + tail).encode()).hexdigest()


def vehicle_digest(vehicle) -> str | None:
    """Digest of every parameter of a vehicle model (None for no vehicle)."""
    from vehicle_model.vehicle_io import vehicle_to_dict

    return None if vehicle is None else digest(vehicle_to_dict(vehicle))


def costs_digest(costs) -> str | None:
    """Digest of every cost parameter (:class:`vehicle_model.cost.CostParameters`; None for none)."""
    import dataclasses

    return None if costs is None else digest(dataclasses.asdict(costs))


class ContentKeys:
    """Digests of input files by content, each file read once per instance (one plan)."""

    def __init__(self):
        self._files: dict = {}

    def file(self, path) -> str:
        """SHA-1 of the file's bytes; ``missing`` / ``unreadable (...)`` when it cannot be read."""
        p = Path(path)
        key = str(p.resolve()) if p.exists() else str(p.absolute())
        if key not in self._files:
            self._files[key] = self._hash(p)
        return self._files[key]

    @staticmethod
    def _hash(p: Path) -> str:
        h = hashlib.sha1()
        try:
            with open(p, "rb") as fh:
                while block := fh.read(_BLOCK):
                    h.update(block)
        except FileNotFoundError:
            return "missing"
        except OSError as exc:
            return f"unreadable ({exc.strerror or exc})"
        return h.hexdigest()

    def cycle(self, path) -> str:
        """Content key of a cycle file."""
        return self.file(path)

    def scenario(self, cfg) -> str:
        """Content key of a ``.sumocfg`` and every file it reads (see module docstring)."""
        from sumo_bridge.scenario import parse_sumocfg

        cfg = Path(cfg)
        parts = {"sumocfg": self.file(cfg)}
        try:
            files = parse_sumocfg(cfg)
        except Exception:  # noqa: BLE001 - a broken configuration: its own bytes are the key
            return digest(parts)
        parts["net"] = self.file(files["net_file"]) if files["net_file"] is not None else None
        xml_files = list(files["route_files"]) + list(files["additional_files"])
        parts["routes"] = [self.file(f) for f in files["route_files"]]
        parts["additionals"] = [self.file(f) for f in files["additional_files"]]
        parts["vehicles"] = {spec: self.file(p) for spec, p in sorted(_vehicle_files(xml_files, cfg.parent))}
        return digest(parts)


def _vehicle_files(xml_files, cfg_dir: Path):
    """(label, path) of every vehicle TOML file a ``truck_energy.vehicle`` param may name."""
    from sumo_bridge.network import read_xml
    from sumo_bridge.scenario import PARAM_VEHICLE

    out = set()
    for f in xml_files:
        f = Path(f)
        try:
            root = read_xml(f, "SUMO route/additional file")
        except Exception:  # noqa: BLE001 - an unreadable file is keyed by its bytes already
            continue
        for el in root.iter("param"):
            value = el.get("value") or ""
            if el.get("key") != PARAM_VEHICLE or not value.endswith(".toml"):
                continue
            p = Path(value)
            candidates = [p] if p.is_absolute() else [f.parent / p, cfg_dir / p]
            for i, c in enumerate(candidates):          # next to the XML file, next to the .sumocfg
                out.add((f"{f.name}:{value}:{i}", c))
    return out
