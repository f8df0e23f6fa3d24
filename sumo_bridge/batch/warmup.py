"""Compile the batch kernels once, in the batch process, before any worker starts.

The kernels are numba functions cached on disk (``cache=True``). On a cold
cache every worker process would compile them itself (one to two minutes each,
all at once); compiled here first, the workers load the cache. The kernels
run on a tiny cycle for each powertrain kind the plan needs, through the same
public functions the workers call (so the same signatures are compiled).

While numba compiles (and only then: a warm cache loads silently), a line
``compiling the batch kernel (first run only) ...`` goes to ``say``.
"""

from __future__ import annotations

import time

__all__ = ["warm_up"]

_MESSAGE = "compiling the batch kernel (first run only) ..."


def _needs(plan) -> dict:
    """{vehicle type: (a base vehicle, kernel sizes, mission, coupled)} over the plan's units.

    Sizes: 1 when some unit evaluates one or two vehicles of that type (the
    scalar kernel), 3 when some unit evaluates more (the SIMD kernel); a
    mission may re-run a subset of its vehicles, so it needs both.
    """
    out: dict = {}
    for u in plan.units:
        if u.kind == "error":
            continue
        mission = u.kind != "static" or bool(u.mission)
        groups: dict = {}             # a traffic unit evaluates each truck's items on its own cycle
        for it in u.items:
            v = it["vehicle"]
            if v is not None:
                key = (type(v), it["truck"] if u.kind != "static" else None)
                groups.setdefault(key, [v, 0])[1] += 1
        for (typ, _), (v, n) in groups.items():
            need = out.setdefault(typ, [v, set(), False, False])
            need[1].update({1, 3} if mission else {1 if n < 3 else 3})
            need[2] = need[2] or mission
            need[3] = need[3] or u.kind == "coupled"
    return {t: tuple(n) for t, n in out.items()}


def _tiny_cycles():
    from vehicle_model.cycle import Node, OperatingCycle

    plain = OperatingCycle.from_arrays([0.0, 400.0], [12.0, 12.0], [0.0, 0.01], step_m=10.0, name="warm-up")
    node = Node(200.0, service_time_s=10.0, charger_power_w=50e3, id="warm-up")
    return plain, OperatingCycle.from_arrays([0.0, 400.0], [12.0, 12.0], [0.0, 0.01], step_m=10.0,
                                             nodes=(node,), name="warm-up")


def _run_kernels(vehicle, sizes, mission: bool, coupled: bool, plain, with_node) -> None:
    from vehicle_model.mission import simulate_mission_many
    from vehicle_model.simulate import simulate_many_records

    for n in sorted(sizes):                   # one or two vehicles: the scalar kernel; more: the SIMD one
        simulate_many_records([vehicle] * n, plain)
        if mission:
            simulate_mission_many([vehicle] * n, with_node)
    if coupled:
        from vehicle_model import kernel as K
        from vehicle_model.simulate import pack_parameters
        from vehicle_model.timestep import accel_max_mps2, soc_step

        p = pack_parameters(vehicle, None, 0.0)
        mass, soc = float(p[K.P_MASS0]), float(p[K.P_SOC0])
        accel_max_mps2(p, 10.0, 0.0, mass, soc, 1.0)
        soc_step(p, 10.0, 10.5, 1.0, 0.0, mass, soc)


def warm_up(plan, say=None) -> float | None:
    """Compile (or load) the kernels the plan's units need; returns the compile time [s] or None.

    Never raises for a kernel problem: the workers then compile (or fail) on
    their own and report it per unit.
    """
    needs = _needs(plan)
    if not needs:
        return None
    from numba.core import event

    state = {"t0": None}

    class _Notice(event.Listener):
        def on_start(self, ev):
            if state["t0"] is None:
                state["t0"] = time.perf_counter()
                if say is not None:
                    say(_MESSAGE)

        def on_end(self, ev):
            pass

    try:
        with event.install_listener("numba:compile", _Notice()):
            plain, with_node = _tiny_cycles()
            for need in needs.values():
                _run_kernels(*need, plain, with_node)
    except Exception:  # noqa: BLE001 - the workers compile on their own
        pass
    if state["t0"] is None:
        return None
    elapsed = time.perf_counter() - state["t0"]
    if say is not None:
        say(f"compiled in {elapsed:.0f} s")
    return elapsed
