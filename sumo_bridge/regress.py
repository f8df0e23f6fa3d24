"""``truck-energy regress``: the shipped scenarios against their ``expected.json``.

Every scenario folder in ``networks/`` has an ``expected.json`` with, per
configuration file, traffic mode and truck, the mission summary and node
figures (flattened: ``fuel_l``, ``energy_breakdown_j.aero``,
``nodes[1:bev_80t.stop1].charging_time_s``, ...), each with its tolerance::

    {"fuel_l": {"expected": 41.2, "rtol": 1e-06, "atol": 1e-06}, ...}

A figure passes when ``|actual - expected| <= atol + rtol * |expected|``;
integers, booleans, strings and ``null`` must be equal. Tolerances: static
runs (traffic ``none``) ``rtol = 1e-6``, ``atol = 1e-6`` (SI units: J, s,
kg, m, ...); traffic runs (``replay``, ``coupled``, SUMO seed 42)
``rtol = 1e-4``, ``atol = 1e-3``. A truck that cannot be evaluated stores
its error message, which must stay the same.

Static mode covers every ``*.sumocfg`` of a folder except the
``*-traffic.sumocfg`` ones (the same trucks with background traffic); the
traffic modes run those ``*-traffic.sumocfg`` of the folders in
:data:`TRAFFIC_SCENARIOS` (small enough to be quick).

``regress --update`` rewrites the files after a deliberate model change
(review the diff before committing).
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

__all__ = ["NETWORKS_DIR", "TRAFFIC_SCENARIOS", "TOLERANCES", "scenario_dirs", "compute_figures",
           "compare", "check_scenario", "update_scenario", "format_table", "add_parser", "run"]

#: the shipped scenarios
NETWORKS_DIR = Path(__file__).resolve().parents[1] / "networks"
#: folders whose ``*-traffic.sumocfg`` are also checked in these traffic modes
TRAFFIC_SCENARIOS = {"intercity-136km": ("replay", "coupled"), "urban-delivery": ("replay", "coupled")}
#: per mode: relative and absolute tolerance of float figures
TOLERANCES = {"none": {"rtol": 1e-6, "atol": 1e-6},
              "replay": {"rtol": 1e-4, "atol": 1e-3},
              "coupled": {"rtol": 1e-4, "atol": 1e-3}}
_SEED = 42
_STEP_M = 10.0


def scenario_dirs(root=NETWORKS_DIR) -> list[Path]:
    """Scenario folders (those with a ``.sumocfg``), sorted by name."""
    root = Path(root)
    return sorted(p for p in root.iterdir() if p.is_dir() and any(p.glob("*.sumocfg")))


def _resolve(name: str, root=NETWORKS_DIR) -> Path:
    from vehicle_model.errors import InputError

    p = Path(name)
    if not p.is_dir():
        p = Path(root) / name
    if not p.is_dir() or not any(p.glob("*.sumocfg")):
        known = ", ".join(d.name for d in scenario_dirs(root))
        raise InputError(f"regress: unknown scenario {name!r} (a folder with a .sumocfg; shipped: {known})")
    return p


def _flatten(summary: dict) -> dict:
    out = {}
    for k, v in summary.items():
        if k == "nodes":
            for i, nd in enumerate(v or []):
                for nk, nv in nd.items():
                    if nk != "id":
                        out[f"nodes[{i}:{nd.get('id', '')}].{nk}"] = nv
        elif isinstance(v, dict):
            for sk, sv in v.items():
                out[f"{k}.{sk}"] = sv
        else:
            out[k] = v
    return out


def _entry(value, mode: str) -> dict:
    if isinstance(value, float) and math.isfinite(value):
        return {"expected": value, **TOLERANCES[mode]}
    if isinstance(value, float):  # nan / inf: stored as a string, compared exactly
        return {"expected": repr(value)}
    return {"expected": value}


def _static(cfg: Path) -> dict:
    from sumo_bridge.scenario import evaluate_scenario, load_scenario
    from vehicle_model.errors import InputError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scn = load_scenario(configuration_file=cfg, step_m=_STEP_M)
    except InputError as exc:
        return {"*": {"error": str(exc)}}
    out = {}
    for ev in evaluate_scenario(scn, trace=False):
        if ev.error is not None:
            out[ev.id] = {"error": ev.error}
        else:
            out[ev.id] = {"error": None, "figures": {k: _entry(v, "none")
                                                      for k, v in _flatten(ev.result.summary).items()}}
    return out


def _traffic(cfg: Path, mode: str) -> dict:
    from sumo_bridge.traffic import evaluate_run, run_traffic
    from vehicle_model.errors import InputError

    try:
        runs = run_traffic(cfg, mode=mode, seed=_SEED, step_m=_STEP_M)
    except InputError as exc:
        return {"*": {"error": str(exc)}}
    out = {}
    for vid, run in runs.items():
        if not run.ok:
            out[vid] = {"error": f"{run.status}: {run.error}"}
            continue
        try:
            ev = evaluate_run(run)
        except InputError as exc:
            out[vid] = {"error": str(exc)}
            continue
        figs = _flatten(ev["traffic"])
        figs["sumo_trip_time_s"] = ev["sumo_trip_time_s"]
        figs["traffic_waits"] = len(run.waits)
        figs["traffic_wait_time_s"] = run.wait_time_s
        out[vid] = {"error": None, "figures": {k: _entry(v, mode) for k, v in figs.items()}}
    return out


def compute_figures(scenario_dir, traffic: bool = True) -> dict:
    """The current figures of a scenario folder, in the layout of ``expected.json``.

    Parameters
    ----------
    scenario_dir : path
    traffic : bool
        Include the traffic modes of :data:`TRAFFIC_SCENARIOS`.

    Returns
    -------
    dict
        ``{"scenario", "seed", "step_m", "configurations": {cfg: {mode: {truck:
        {"error", "figures": {name: {"expected", "rtol", "atol"}}}}}}}``.
    """
    d = Path(scenario_dir)
    confs: dict = {}
    for cfg in sorted(d.glob("*.sumocfg")):
        if cfg.name.endswith("-traffic.sumocfg"):
            modes = TRAFFIC_SCENARIOS.get(d.name, ()) if traffic else ()
            if modes:
                confs[cfg.name] = {m: _traffic(cfg, m) for m in modes}
        else:
            confs[cfg.name] = {"none": _static(cfg)}
    return {"scenario": d.name, "seed": _SEED, "step_m": _STEP_M,
            "note": "generated by `truck-energy regress --update`; tolerances per figure: "
                    "|actual - expected| <= atol + rtol |expected|; ints, bools, strings, null exact",
            "configurations": confs}


def _drift_row(where, name, exp: dict, actual) -> dict:
    e = exp.get("expected")
    rtol, atol = exp.get("rtol"), exp.get("atol")
    row = {"where": where, "figure": name, "expected": e, "actual": actual, "drift": None,
           "tolerance": None if rtol is None else f"rtol {rtol:g}, atol {atol:g}", "status": "ok"}
    if rtol is not None and isinstance(actual, (int, float)) and not isinstance(actual, bool) \
            and isinstance(e, (int, float)):
        diff = abs(float(actual) - float(e))
        row["drift"] = diff / abs(e) if e else diff
        if not diff <= atol + rtol * abs(e):
            row["status"] = "DRIFT"
    else:
        if isinstance(actual, float) and not math.isfinite(actual):
            actual = repr(actual)
        if actual != e:
            row["status"] = "DRIFT"
            if isinstance(actual, (int, float)) and isinstance(e, (int, float)) and not isinstance(e, bool):
                row["drift"] = abs(float(actual) - float(e))
    return row


def compare(expected: dict, actual: dict) -> list[dict]:
    """Rows ``where, figure, expected, actual, drift, tolerance, status`` (``ok``, ``DRIFT``,
    ``missing``: expected but not computed, ``new``: computed but not expected, not a failure).

    ``drift`` is relative (``|a - e| / |e|``) for float figures, absolute otherwise.
    """
    rows = []
    ec, ac = expected.get("configurations", {}), actual.get("configurations", {})
    for cfg, modes in ec.items():
        for mode, trucks in modes.items():
            got_trucks = ac.get(cfg, {}).get(mode)
            if got_trucks is None:
                rows.append({"where": f"{cfg} [{mode}]", "figure": "*", "expected": "(run)", "actual": None,
                             "drift": None, "tolerance": None, "status": "skipped"})
                continue
            for truck, exp in trucks.items():
                where = f"{cfg} [{mode}] {truck}"
                got = got_trucks.get(truck)
                if got is None:
                    rows.append({"where": where, "figure": "*", "expected": "(truck)", "actual": None,
                                 "drift": None, "tolerance": None, "status": "missing"})
                    continue
                if exp.get("error") != got.get("error"):
                    rows.append({"where": where, "figure": "error", "expected": exp.get("error"),
                                 "actual": got.get("error"), "drift": None, "tolerance": "equal",
                                 "status": "DRIFT"})
                    continue
                if exp.get("error") is not None:
                    rows.append({"where": where, "figure": "error", "expected": exp["error"],
                                 "actual": got["error"], "drift": None, "tolerance": "equal", "status": "ok"})
                ef, gf = exp.get("figures") or {}, got.get("figures") or {}
                for name, e in ef.items():
                    if name not in gf:
                        rows.append({"where": where, "figure": name, "expected": e.get("expected"),
                                     "actual": None, "drift": None, "tolerance": None, "status": "missing"})
                        continue
                    rows.append(_drift_row(where, name, e, gf[name]["expected"]))
                for name in gf.keys() - ef.keys():
                    rows.append({"where": where, "figure": name, "expected": None,
                                 "actual": gf[name]["expected"], "drift": None, "tolerance": None,
                                 "status": "new"})
            for truck in got_trucks.keys() - trucks.keys():
                rows.append({"where": f"{cfg} [{mode}] {truck}", "figure": "*", "expected": None,
                             "actual": "(truck)", "drift": None, "tolerance": None, "status": "new"})
    return rows


def expected_path(scenario_dir) -> Path:
    return Path(scenario_dir) / "expected.json"


def check_scenario(scenario_dir, traffic: bool = True) -> list[dict]:
    """Compare a scenario folder with its ``expected.json`` (see :func:`compare`).

    With ``traffic=False`` the traffic modes are reported as ``skipped``. A
    missing ``expected.json`` is one ``missing`` row.
    """
    path = expected_path(scenario_dir)
    if not path.is_file():
        return [{"where": Path(scenario_dir).name, "figure": "expected.json", "expected": "(file)",
                 "actual": None, "drift": None, "tolerance": None, "status": "missing"}]
    expected = json.loads(path.read_text(encoding="utf-8"))
    actual = compute_figures(scenario_dir, traffic=traffic)
    return compare(expected, actual)


def update_scenario(scenario_dir, traffic: bool = True) -> Path:
    """Rewrite ``expected.json`` with the current figures (keeps stored traffic modes if ``traffic=False``)."""
    path = expected_path(scenario_dir)
    data = compute_figures(scenario_dir, traffic=traffic)
    if not traffic and path.is_file():
        old = json.loads(path.read_text(encoding="utf-8"))
        for cfg, modes in old.get("configurations", {}).items():
            for mode, trucks in modes.items():
                if mode != "none":
                    data["configurations"].setdefault(cfg, {})[mode] = trucks
    path.write_text(json.dumps(data, indent=1, sort_keys=False) + "\n", encoding="utf-8")
    return path


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    s = str(v)
    return s if len(s) <= 40 else s[:37] + "..."


def format_table(rows, show_all: bool = False) -> str:
    """The drift table: every row that is not ``ok`` with zero drift (or all)."""
    head = ("figure", "expected", "actual", "drift", "tolerance", "status")
    shown = [r for r in rows if show_all or r["status"] != "ok" or (r["drift"] or 0) > 0]
    lines = []
    where = None
    for r in shown:
        if r["where"] != where:
            where = r["where"]
            lines.append(f"{where}")
            lines.append("  " + f"{head[0]:<44}{head[1]:>16}{head[2]:>16}{head[3]:>11}  {head[4]:<22}{head[5]}")
        drift = "-" if r["drift"] is None else f"{r['drift']:.2e}"
        lines.append(f"  {r['figure']:<44}{_fmt(r['expected']):>16}{_fmt(r['actual']):>16}{drift:>11}  "
                     f"{r['tolerance'] or '-':<22}{r['status']}")
    return "\n".join(lines)


FAILING = ("DRIFT", "missing")


def add_parser(subparsers) -> None:
    """Register the ``regress`` sub-command."""
    p = subparsers.add_parser(
        "regress", help="check the shipped scenarios against their expected.json",
        description="Evaluate every shipped scenario (networks/*/) and compare the summary and node "
                    "figures with expected.json (per-figure tolerances in the file). Exit 1 on any "
                    "regression. --update rewrites the expectations after a deliberate model change.")
    p.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                   help="scenario folder names in networks/ or paths (default: all)")
    p.add_argument("--update", action="store_true", help="rewrite expected.json with the current figures")
    p.add_argument("--no-traffic", action="store_true", help="static mode only (skip the SUMO runs)")
    p.add_argument("--all", action="store_true", help="print every figure, not only drifts")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run ``regress``; returns 0 (no regression) or 1."""
    dirs = [_resolve(s) for s in args.scenarios] if args.scenarios else scenario_dirs()
    traffic = not args.no_traffic
    if args.update:
        for d in dirs:
            print(f"updated {update_scenario(d, traffic=traffic)}")
        return 0
    failed = 0
    for d in dirs:
        rows = check_scenario(d, traffic=traffic)
        bad = [r for r in rows if r["status"] in FAILING]
        n_ok = sum(r["status"] == "ok" for r in rows)
        failed += len(bad)
        status = "FAIL" if bad else "ok"
        print(f"{d.name}: {status} ({n_ok} figures ok, {len(bad)} regressions, "
              f"{sum(r['status'] == 'new' for r in rows)} new, {sum(r['status'] == 'skipped' for r in rows)}"
              " skipped)")
        table = format_table(rows, show_all=args.all)
        if table:
            print(table)
    return 1 if failed else 0
