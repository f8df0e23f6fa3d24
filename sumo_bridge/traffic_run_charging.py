"""Coupled mode at a charger stop: the charging time of Eq. (26) and the SUMO stop held that long."""

from __future__ import annotations

__all__ = ["charge_at_stop", "chargers"]


def chargers(run, p):
    """Coupled mode: the charging nodes of a truck's route with what Eq. (26) needs."""
    from vehicle_model import kernel as K
    from vehicle_model.mission import leg_delta_soc

    nodes = [n for n in run.base_cycle.nodes if n.charger_power_w > 0]
    if run.vehicle is None or not nodes or p[K.P_HAS_EL] < 0.5:
        return []
    dsoc = leg_delta_soc(run.vehicle, run.base_cycle, run.soc_initial)
    return [{"node": n, "dsoc_next": dsoc.get(n.id, 0.0), "done": False,
             "p_ch": min(n.charger_power_w, p[K.P_BAT_PCH])} for n in nodes]


def charge_at_stop(ls, run, st, distance_m, dt):
    """Coupled mode, truck standing at a stop: charge at a charger node (Eqs. 19-20, 26).

    On arrival the charging time follows Eq. (26) from the running SoC and
    the next leg's relaxed Delta SoC; the SUMO stop is held at least that
    long (``setStopParameter(..., "duration")``); the running SoC then rises
    by ``P_ch dt / (n_pack C_pack)`` until the charging time is over.
    """
    from vehicle_model import kernel as K
    from vehicle_model.mission import charging_time_s

    p = st.p
    tol = max(30.0, 3.0 * st.step)
    for ch in st.chargers:
        node = ch["node"]
        if ch["done"] or abs(distance_m - node.distance_m) > tol:
            continue
        ch["done"] = True
        t_ch = charging_time_s(st.soc, ch["dsoc_next"], p[K.P_SOC_MIN], p[K.P_SOC_MAX], p[K.P_CAP],
                               ch["p_ch"], node.loading_time_s, node.service_time_s)
        need = max(node.loading_time_s, node.service_time_s, t_ch)
        stops = ls.vehicle.getStops(run.id, 1)
        if stops and need > stops[0].duration:
            ls.vehicle.setStopParameter(run.id, 0, "duration", repr(float(need)))
        run.stop_durations_s[node.id] = need
        st.charge_left_s, st.charge_w = t_ch, ch["p_ch"]
        break
    if st.charge_left_s > 0.0:
        h = min(dt, st.charge_left_s)
        st.soc = min(st.soc + st.charge_w * h / p[K.P_CAP], p[K.P_SOC_MAX])      # Eq. (20)
        st.charge_left_s -= h
