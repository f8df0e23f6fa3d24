"""The libsumo run of the traffic modes: the user's SUMO run, with the evaluated trucks recorded.

:func:`run_traffic` starts SUMO on the user's configuration as it is: its
seed, step length, collision action, begin/end and outputs are kept unless
given here (``seed``, ``step_length_s``, ``begin_s``, ``end_s``,
``extra_args`` = SUMO options appended last, so they win); ``info`` tells
which options were overridden. SUMO's console output (``verbose``, warnings,
the step log) goes to a log file (its fd 1 and 2 are redirected while libsumo
runs), never into the caller's stdout, so ``--json`` stays JSON.

The simulation runs as long as SUMO would (until ``end`` or until no vehicle
is left) when the configuration or ``extra_args`` write outputs; without
outputs it stops when every tracked truck is done (nothing observable is
lost). A truck that SUMO teleports, removes or does not finish by ``end`` is
reported in its :class:`~sumo_bridge.traffic.TruckRun` and the run goes on.

The model's driver drives the evaluated trucks (``driver="model"``,
:mod:`sumo_bridge.traffic_loop`): their vehicles get the driver's accel,
decel (regeneration-aware, :func:`vehicle_model.timestep.braking_decel_mps2`),
sigma 0 and the static cycle's speed factor, overriding the scenario's vType
(listed in ``info["overridden"]``); ``driver="sumo"`` keeps the vType.
Coupled mode commands the driver's speed, bounded by the powertrain
(:func:`vehicle_model.timestep.coupled_command`), every step. A truck that
cannot move (a stall on a climb its powertrain cannot take) is released to
SUMO's own driver after :data:`STALL_RELEASE_S` and reported ``stalled``, so
that coupling does not block a lane until SUMO teleports the vehicles behind
it (a teleport replay would not have).
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from pathlib import Path

from sumo_bridge.demand_filter import filter_demand
from sumo_bridge.network import load_network, route_polyline
from sumo_bridge.sumocfg import command_line_window
from vehicle_model.errors import InputError

__all__ = ["MODES", "DRIVERS", "STALL_RELEASE_S", "run_traffic", "sumo_arguments"]

MODES = ("replay", "coupled")
#: who drives the evaluated trucks: the model's driver, or SUMO's with the scenario's vType
DRIVERS = ("model", "sumo")
#: coupled mode: a truck whose powertrain keeps it below 0.1 m/s for this long is released [s]
STALL_RELEASE_S = 10.0


def _libsumo():
    try:
        import libsumo
    except ImportError as exc:  # pragma: no cover - dependency
        raise InputError(f"traffic: libsumo is not installed ({exc})") from None
    return libsumo


def _close_quietly(ls):
    try:
        if ls.simulation.isLoaded():
            ls.close()
    except Exception:  # noqa: BLE001 - a broken simulation must not mask the real error
        pass


def _option(ls, name):
    """A SUMO option's value as SUMO reports it (a string), None where it cannot."""
    try:
        return str(ls.simulation.getOption(name)).strip().lower()
    except Exception:  # noqa: BLE001 - an older libsumo without getOption
        return None


def _sumo_message(log_path, fallback):
    try:
        lines = Path(log_path).read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        lines = []
    errs = [ln.strip() for ln in lines if ln.strip().startswith("Error")]
    msg = " ".join(errs) if errs else str(fallback)
    return " ".join(msg.split())


def sumo_arguments(scn, *, seed=None, step_length_s=None, begin_s=None, end_s=None, log=None,
                   extra_args=(), route_files=None, additional_files=None) -> tuple[list, list]:
    """The SUMO command line of a traffic run and the options it overrides.

    Returns
    -------
    (args, overridden) : (list of str, list of str)
        ``overridden``: ``"--seed 7 (configuration: 121294)"``-like texts for
        every run option given here that differs from the configuration's.
    """
    from sumolib import checkBinary

    cfg = scn.configuration_file
    args = [checkBinary("sumo")]
    rous = list(scn.route_files) if route_files is None else list(route_files)
    adds = list(scn.additional_files) if additional_files is None else list(additional_files)
    changed = route_files is not None or additional_files is not None
    if cfg is not None:
        args += ["-c", str(cfg)]
    if cfg is None or scn.override_files or changed:     # given after -c, they override the config's
        args += ["-n", str(scn.net_file)]
        if rous:
            args += ["-r", ",".join(str(p) for p in rous)]
        if adds:
            args += ["-a", ",".join(str(p) for p in adds)]
    o = scn.options
    overridden = []
    for opt, value, mine in (("--seed", seed, o.seed), ("--step-length", step_length_s, o.step_length_s),
                             ("--begin", begin_s, o.begin_s), ("--end", end_s, o.end_s)):
        if value is None:
            continue
        args += [opt, str(int(value)) if opt == "--seed" else repr(float(value))]
        if cfg is not None and (mine is None or float(mine) != float(value)):
            overridden.append(f"{opt} {value} (configuration: {'default' if mine is None else mine})")
    if log is not None:
        args += ["--log", str(log), "--no-step-log", "true", "--duration-log.disable", "true"]
    extra = [str(a) for a in extra_args]
    if extra:
        overridden.append("SUMO options " + " ".join(extra))
    return args + extra, overridden


class _Quiet:
    """Redirect the process's fd 1 and 2 into a file while libsumo runs (SUMO writes to them directly)."""

    def __init__(self, path):
        self.path = path

    def __enter__(self):
        for s in (sys.stdout, sys.stderr):
            try:
                s.flush()
            except (OSError, ValueError):
                pass
        self.fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        self.saved = []
        for target in (1, 2):
            try:
                self.saved.append((target, os.dup(target)))
                os.dup2(self.fd, target)
            except OSError:
                pass
        return self

    def __exit__(self, *exc):
        for target, fd in self.saved:
            os.dup2(fd, target)
            os.close(fd)
        os.close(self.fd)
        return False


def _cases(scn, truck_ids, exclude):
    wanted = None if truck_ids is None else set(truck_ids)
    return [c for c in scn.trucks if c.id not in set(exclude) and (wanted is None or c.id in wanted)]


def _rebuilder(net, case):
    """A function ``(edges) -> (base cycle, route map)`` for a truck SUMO gives another route.

    The new route keeps the case's depart position, its arrival position on
    the last lane, its stops and start speed.
    """
    def rebuild(edges):
        import warnings
        from dataclasses import replace

        from sumo_bridge.cycle import cycle_from_polyline
        from sumo_bridge.network import SumoNetworkWarning
        from sumo_bridge.traffic import _RouteMap

        with warnings.catch_warnings():   # a flat network was reported when the scenario was read
            warnings.filterwarnings("ignore", message=".*has no elevation", category=SumoNetworkWarning)
            old = route_polyline(net, list(case.edges), vclass=case.vclass)
            arrival_on_last = case.end_m - [s for s in old.spans if not s.internal][-1].start_m
            pl = route_polyline(net, list(edges), vclass=case.vclass)
        end = [s for s in pl.spans if not s.internal][-1].start_m + arrival_on_last
        cyc = cycle_from_polyline(pl, step_m=case.cycle.step_m, stops=case.stops,
                                  max_speed_mps=case.max_speed_mps, speed_factor=case.speed_factor,
                                  name=case.id, source=case.cycle.source, start_m=case.start_m,
                                  end_m=min(end, pl.length_m), depart_speed=case.speed_initial_mps)
        snapped = tuple(replace(n, distance_m=float(cyc.distance_m[k]))
                        for n, k in zip(cyc.nodes, cyc.node_index(), strict=True))
        cyc = replace(cyc, nodes=snapped)
        return cyc, _RouteMap(pl, case.start_m, cyc.length_m)
    return rebuild


def run_traffic(config=None, truck_ids=None, *, mode: str = "replay", seed: int | None = None,
                vehicles: dict | None = None, soc_initial: dict | None = None, cycles: dict | None = None,
                net_file=None, route_files=(), additional_files=(), begin_s: float | None = None,
                end_s: float | None = None, step_length_s: float | None = None, step_m: float = 10.0,
                extra_args=(), hold_charging: bool = True, step_callback=None, exclude=(),
                scenario=None, sumo_log=None, info: dict | None = None, until_trucks_done=None,
                driver: str = "model") -> dict:
    """Run a SUMO scenario headless with libsumo and record the evaluated trucks (module docstring).

    Parameters
    ----------
    config : path, optional
        ``.sumocfg``; or ``net_file``/``route_files``/``additional_files``.
    truck_ids : sequence of str, optional
        Vehicles to evaluate; default the scenario's trucks
        (:func:`sumo_bridge.scenario.load_scenario`).
    mode : {"replay", "coupled"}
    seed, step_length_s, begin_s, end_s : optional
        SUMO ``--seed``, ``--step-length`` [s], ``--begin``/``--end`` [s];
        None keeps the configuration's.
    vehicles, soc_initial, cycles : dict, optional
        Vehicle id -> model / start SoC / static cycle (default the case's).
    step_m : float
        Grid step of the cycles [m] (when the scenario is loaded here).
    extra_args : sequence of str
        More SUMO options (after all others: they win). An ``--end``/``-e`` among them also
        ends the run there (libsumo itself ignores ``--end``: the loop steps it).
    hold_charging : bool
        Coupled mode: hold a charger stop for the charging time of Eq. (26).
    step_callback : callable, optional
        ``step_callback(libsumo, time_s)`` after every step.
    exclude : sequence of str
        Vehicles left out of the SUMO run (:func:`filter_demand`); trucks whose
        case has an error are left out as well, and so are the vehicles of a
        vType no file defines (``Scenario.undefined_vtypes``: SUMO refuses them).
    scenario : sumo_bridge.scenario.Scenario, optional
        The loaded scenario (else it is loaded from the files).
    sumo_log : path, optional
        Keep SUMO's log (its console output and messages) in this file.
    info : dict, optional
        Filled with ``args`` (the SUMO command line), ``overridden`` and ``log``.
    until_trucks_done : bool, optional
        Stop when every tracked truck is done (default: only when the run writes no outputs).
    driver : {"model", "sumo"}
        ``model``: the model's driver drives the evaluated trucks (their vType's
        accel, decel, sigma and speed factor are overridden, and listed in
        ``info["overridden"]``); ``sumo``: the scenario's vType and SUMO's driver.

    Returns
    -------
    dict of str -> TruckRun
        In departure order; trucks that are not ``ok`` have ``status``/``error``.

    Raises
    ------
    InputError
        Bad arguments, no truck to run, a SUMO that fails to start or rejects
        the scenario (SUMO's own message).
    """
    from sumo_bridge.traffic import TruckRun, _RouteMap, traffic_cycle

    if mode not in MODES:
        raise InputError(f"traffic: mode must be one of {', '.join(MODES)}, got {mode!r}")
    if driver not in DRIVERS:
        raise InputError(f"traffic: driver must be one of {', '.join(DRIVERS)}, got {driver!r}")
    if step_length_s is not None and not (step_length_s > 0 and math.isfinite(step_length_s)):
        raise InputError(f"traffic: step_length_s must be > 0, got {step_length_s}")
    scn = scenario
    if scn is None:
        from sumo_bridge.scenario import load_scenario

        ids = None if truck_ids is None else [t for t in truck_ids if t not in set(exclude)]
        scn = load_scenario(config, net_file, route_files, additional_files, step_m=step_m, truck_ids=ids)
    # vehicles of a vType no file defines are no trucks, and SUMO refuses to load them: left out
    exclude = tuple(exclude) + tuple(vid for _f, ids in getattr(scn, "undefined_vtypes", {}).values()
                                     for vid in ids)
    cases = _cases(scn, truck_ids, exclude)
    broken = [c for c in cases if c.error is not None]
    good = [c for c in cases if c.error is None]
    if not good:
        raise InputError(broken[0].error if broken else "traffic: no truck to run")
    net = load_network(scn.net_file)
    runs, maps = {}, {}
    for c in broken:
        runs[c.id] = TruckRun(c.id, mode, status="error", error=c.error, vehicle=c.vehicle)
    for c in good:
        veh = (vehicles or {}).get(c.id, c.vehicle)
        if mode == "coupled" and veh is None:
            raise InputError(f"traffic: coupled mode needs a vehicle model for truck {c.id!r}")
        base = (cycles or {}).get(c.id, c.cycle)
        runs[c.id] = TruckRun(c.id, mode, base_cycle=base, vehicle=veh, driver=driver,
                              soc_initial=(soc_initial or {}).get(c.id, c.soc_initial),
                              decel_mps2=_braking_decel(veh, base), speed_factor=float(c.speed_factor or 1.0),
                              vtype=c.vtype or None, until_s=dict(c.until_s or {}), depart_nominal_s=c.depart_s)
        maps[c.id] = _RouteMap(route_polyline(net, list(c.edges), vclass=c.vclass), c.start_m,
                               base.length_m)
        maps[c.id].rebuild = _rebuilder(net, c)
    # libsumo ignores SUMO's --end (we step it): an --end among extra_args ends our loop
    window = command_line_window(extra_args, "traffic: extra_args")
    ls = _libsumo()
    _close_quietly(ls)
    fd, log = tempfile.mkstemp(prefix="sumo-traffic-", suffix=".log")
    os.close(fd)
    demand_dir = None
    drop = [c.id for c in broken] + list(exclude)
    repaired = _repaired_routes(good)
    rous = adds = None
    try:
        if drop or repaired:
            demand_dir = tempfile.TemporaryDirectory(prefix="sumo-demand-")
            rous, adds = filter_demand(scn.route_files, scn.additional_files, drop, demand_dir.name,
                                       routes=repaired)
        args, overridden = sumo_arguments(scn, seed=seed, step_length_s=step_length_s, begin_s=begin_s,
                                          end_s=end_s, log=log, extra_args=extra_args, route_files=rous,
                                          additional_files=adds)
        if repaired:
            overridden.append(f"route of {len(repaired)} truck(s) ({', '.join(sorted(repaired))}): the one "
                              "SUMO's router repaired (duarouter --repair), as in the static evaluation")
        if driver == "model":
            overridden.append(_driver_note(runs.values()))
        if info is not None:
            info.update(args=args, overridden=overridden, log=str(sumo_log) if sumo_log else None)
        outputs = bool(scn.options.outputs) or any("-output" in str(a) for a in extra_args)
        stop_early = (not outputs) if until_trucks_done is None else bool(until_trucks_done)
        with _Quiet(log):
            try:
                ls.start(args)
            except Exception as exc:  # noqa: BLE001 - libsumo raises TraCIException / FatalTraCIError
                raise InputError(f"SUMO failed to start: {_sumo_message(log, exc)}") from None
            try:
                from sumo_bridge.traffic_loop import run_loop

                dt = ls.simulation.getDeltaT()
                ballistic = _option(ls, "step-method.ballistic") == "true"
                for run in runs.values():
                    run.ballistic = ballistic
                end = window.get("end_s", end_s if end_s is not None else scn.options.end_s)
                t0 = time.perf_counter()
                others = run_loop(ls, {k: r for k, r in runs.items() if r.status != "error"}, maps, mode, dt,
                                  end if end is not None and end >= 0 else None, hold_charging, step_callback,
                                  stop_early, known={c.id for c in scn.trucks})
                if info is not None:
                    info["untracked_trucks"] = others
                _warn_untracked(runs, others)
                for run in runs.values():
                    run.loop_wall_s = time.perf_counter() - t0
            except InputError:
                raise
            except Exception as exc:  # noqa: BLE001
                if type(exc).__module__.startswith("libsumo"):
                    raise InputError(f"SUMO error: {_sumo_message(log, exc)}") from None
                raise
            finally:
                _close_quietly(ls)
    finally:
        if sumo_log:
            import shutil

            try:
                shutil.copyfile(log, sumo_log)
            except OSError as exc:
                raise InputError(f"{sumo_log}: cannot write the SUMO log ({exc.strerror})") from None
        try:
            os.unlink(log)
        except OSError:
            pass
        if demand_dir is not None:
            demand_dir.cleanup()
    from sumo_bridge.traffic import forced_friction_parts_j

    for run in runs.values():
        if run.ok:
            try:
                run.cycle = traffic_cycle(run.base_cycle, run)
            except InputError as exc:
                run.status, run.error = "error", str(exc)
                continue
            parts = forced_friction_parts_j(run)
            run.friction_forced_j, run.friction_time_j, run.friction_forced_extra_j = parts
    return runs


def _warn_untracked(runs, others) -> None:
    """One warning when SUMO's draw of a vTypeDistribution differs from the scenario reading's: the
    trucks that SUMO inserted as another type are not evaluated, and SUMO's own trucks of the
    evaluated types that the reading drew as something else are not either."""
    import warnings

    from sumo_bridge.network import SumoNetworkWarning

    other = sorted(vid for vid, r in runs.items() if r.status == "other_vtype")
    n_new = sum(others.values())
    if not other and not n_new:
        return
    parts = []
    if other:
        more = ", ..." if len(other) > 3 else ""
        parts.append(f"{len(other)} of the scenario's trucks ({', '.join(other[:3])}{more}) were inserted by "
                     "SUMO as another vType and are not evaluated")
    if n_new:
        types = ", ".join(f"{k!r} x {v}" for k, v in sorted(others.items()))
        parts.append(f"SUMO inserted {n_new} other vehicle(s) as truck vTypes ({types}) that the scenario's "
                     "reading drew as other types: not evaluated")
    warnings.warn("SUMO run: " + "; ".join(parts) + ". A vTypeDistribution is drawn by SUMO with its own "
                  "random numbers, the static reading by SUMO's router: give the trucks a vType of their own "
                  "(not a distribution member) to evaluate the same trucks in every mode", SumoNetworkWarning,
                  stacklevel=3)


def _repaired_routes(cases) -> dict:
    """Truck id -> routed edges, for the trucks whose route SUMO's router repaired.

    SUMO refuses such a route on loading (no rerouting device): the traffic
    run gets the repaired one, the route of the static evaluation.
    """
    return {c.id: tuple(c.edges) for c in cases
            if c.edges and any(n.startswith("route repaired") for n in c.notes)}


def _braking_decel(vehicle, cycle) -> float:
    """The model driver's braking rate for SUMO (vType ``decel``) [m/s^2]: regeneration-aware
    at the route's highest reference speed (:func:`vehicle_model.timestep.braking_decel_mps2`)."""
    from vehicle_model.driver import DECEL_COMFORT_MPS2

    if vehicle is None or cycle is None:
        return DECEL_COMFORT_MPS2
    from vehicle_model import kernel as K
    from vehicle_model.simulate import pack_parameters
    from vehicle_model.timestep import braking_decel_mps2

    p = pack_parameters(vehicle)
    return braking_decel_mps2(p, float(max(cycle.speed_ref_mps.max(), 1.0)), float(p[K.P_MASS0]))


def _driver_note(runs) -> str:
    """The one stderr line that says the evaluated trucks' vTypes are overridden by the model's driver."""
    from vehicle_model.driver import ACCEL_COMFORT_MPS2

    decels = sorted({round(r.decel_mps2, 2) for r in runs if r.status != "error"})
    factors = sorted({round(r.speed_factor, 3) for r in runs if r.status != "error"})

    def span(xs):
        return f"{xs[0]:g}" if len(xs) == 1 else f"{xs[0]:g}..{xs[-1]:g}"
    return (f"the evaluated trucks' vType driver parameters, by the model's driver: accel "
            f"{ACCEL_COMFORT_MPS2:g} m/s^2, decel {span(decels) if decels else '-'} m/s^2 "
            f"(regeneration-aware), sigma 0, speedFactor {span(factors) if factors else '-'}, "
            "the reference speed's curve limits (--driver sumo keeps the scenario's vType)")
