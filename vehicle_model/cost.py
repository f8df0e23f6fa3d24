"""Total cost of ownership (TCO) of a truck configuration on a mission.

The cost function the report [1] is written for (abstract, Sec. 1). Pure
(numpy only) and vectorised over configurations: :func:`tco_many` maps input
columns (dict of arrays or DataFrame, one row per configuration) to output
columns; :func:`tco` is its one-configuration case for a summary of
:func:`~vehicle_model.simulate.simulate` or
:func:`~vehicle_model.mission.simulate_mission`. EUR per year, constant real
prices; ``T = service_years``, ``i = interest_rate``, ``CRF = i / (1 - (1 +
i)^-T)`` (``1/T`` at ``i = 0``):

* capex ``CRF x purchase``: glider + trailer + (EUR/kW x P_ice,max +
  aftertreatment + fuel tank, with an engine) + (EUR/kW x n_em P_em,max +
  EUR/kWh x n_pack C_pack + on-board charger, with an electric drive);
* battery replacements: ``n`` from Eq. (33) over the service life
  (:func:`vehicle_model.battery.battery_replacements`, the rule of
  ``battery_life``); set k is bought at ``t_k = k / (SoH loss per year)`` at
  the price of then, ``p (1 - d)^t_k``, discounted by ``(1 + i)^-t_k``, x CRF;
* residual value (negative): non-battery parts keep ``(1 - depreciation)^T``;
  the battery in the truck is worth its remaining ``S_h = n + 1 - (SoH loss
  per year) T`` x a new set at the price of then (``battery_residual_by_soh``);
  discounted by ``(1 + i)^-T``, x CRF;
* energy: ``fuel_l x`` diesel price; grid electricity = energy into the packs
  (Eq. 20) / ``charging_efficiency``: mission chargers at the public price
  (nodes in ``depot_node_ids`` at the depot price), the night recharge to
  ``SoC_max``, ``min(trips_per_day (SoC_initial - SoC_final), SoC window) x
  capacity`` per day as in ``battery_life``, at the depot price, and what a day
  takes beyond it (several trips, no night charging) at the public price;
* driver ``EUR/h x trip_time_s`` (Eq. 27, dwell and charging at nodes included);
* maintenance and tolls: EUR/km by powertrain kind x annual distance
  ``distance_m x trips_per_day x days_per_year``.

``tco_eur_per_km = tco_eur_per_year / distance_km_per_year``. Defaults with
their sources: ``vehicle_model/data/costs/default.toml``; the model and the
table of defaults: docs/cost.md.

References
----------
[1] The model report, ../docs/model.md.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from vehicle_model.battery import ServiceLife, battery_replacements
from vehicle_model.cost_inputs import cost_input_columns, cost_inputs, vehicle_cost_arrays, vehicle_cost_columns
from vehicle_model.errors import InputError

__all__ = ["CostParameters", "load_costs", "cost_sources", "capital_recovery_factor",
           "vehicle_cost_columns", "vehicle_cost_arrays", "cost_inputs", "cost_input_columns", "tco",
           "tco_many", "KINDS", "INPUT_COLUMNS",
           "ELECTRIC_INPUT_COLUMNS", "OUTPUT_COLUMNS"]

#: powertrain kinds (as ``vehicle_model.params.kind_of``)
KINDS = ("conventional", "battery_electric", "hybrid")
#: columns :func:`tco_many` needs for every configuration
INPUT_COLUMNS = ("kind", "distance_m", "trip_time_s", "fuel_l", "engine_power_kw",
                 "motor_power_kw", "battery_kwh")
#: further columns it needs where the truck has an electric drive (ignored elsewhere);
#: ``depot_charged_energy_kwh`` may be omitted (0)
ELECTRIC_INPUT_COLUMNS = ("charged_energy_kwh", "depot_charged_energy_kwh", "soc_initial",
                          "soc_final", "soh_loss", "battery_soc_window", "battery_cycle_life")
#: columns :func:`tco_many` returns
OUTPUT_COLUMNS = (
    "tco_eur_per_km", "tco_eur_per_year", "capex_eur_per_year", "battery_replacement_eur_per_year",
    "residual_eur_per_year", "energy_eur_per_year", "diesel_eur_per_year",
    "electricity_depot_eur_per_year", "electricity_public_eur_per_year", "driver_eur_per_year",
    "maintenance_eur_per_year", "toll_eur_per_year", "purchase_eur", "battery_purchase_eur",
    "battery_replacements", "soh_loss_per_year", "distance_km_per_year", "diesel_l_per_year",
    "grid_energy_depot_kwh_per_year", "grid_energy_public_kwh_per_year",
    "capital_recovery_factor_per_year",
)

# validation rule of every field: nonneg | positive | rate [0, 1) | efficiency (0, 1]
# | days (0, 366] | bool | ids
_RATES = ("interest_rate", "depreciation_rate_per_year", "battery_price_decline_per_year")
_POSITIVE = ("trips_per_day", "service_years")
_BOOLS = ("night_charging", "battery_residual_by_soh")


def _bad(name: str, what: str):
    """Raise ``InputError("CostParameters.<name>: <what>")``, with ``.field`` and ``.what``
    for a file reader to re-label (``<file>: costs.<name>: <what>``)."""
    exc = InputError(f"CostParameters.{name}: {what}")
    exc.field, exc.what = name, what
    raise exc


@dataclass(frozen=True)
class CostParameters:
    """Cost parameters of the TCO model (EUR, 2023 prices, excluding VAT).

    No field has a default here: the defaults, each with its source, live in
    ``vehicle_model/data/costs/default.toml`` (:func:`load_costs`). Validated
    on construction; an invalid value raises :class:`InputError` naming it.

    Parameters
    ----------
    trips_per_day, days_per_year, service_years : float
        Operation pattern [1/day], [day/year], [year] (as
        :class:`vehicle_model.battery.ServiceLife`).
    night_charging : bool
        Recharge to ``SoC_max`` at the depot every night (Sec. 2.2.4).
    depot_node_ids : tuple of str
        Mission nodes whose charger is the depot's (depot price).
    interest_rate : float
        Real interest and discount rate [1/year], within [0, 1).
    depreciation_rate_per_year : float
        Geometric loss of value of the non-battery parts [1/year], within [0, 1).
    battery_residual_by_soh : bool
        Value the battery at the end of service by its remaining ``S_h`` (Eq. 33).
    glider_eur, trailer_eur, aftertreatment_eur, fuel_tank_eur, onboard_charger_eur : float
        Component prices [EUR] (engine parts only with an engine, the charger
        only with an electric drive).
    engine_eur_per_kw : float
        Engine with its transmission per rated power ``P_ice,max`` [EUR/kW].
    electric_machine_eur_per_kw : float
        Motor, inverter and gearing per rated power ``P_em,max`` [EUR/kW].
    battery_price_eur_per_kwh : float
        Pack price per nominal capacity ``C_pack`` [EUR/kWh].
    battery_price_decline_per_year : float
        Yearly decline of the pack price for replacements [1/year], within [0, 1).
    diesel_price_eur_per_l : float
        [EUR/L].
    electricity_depot_price_eur_per_kwh, electricity_public_price_eur_per_kwh : float
        Grid electricity at the depot and at public chargers [EUR/kWh].
    charging_efficiency : float
        Energy into the packs / energy from the grid [-], within (0, 1].
    driver_cost_eur_per_h : float
        Employer cost of the driver per hour of trip time [EUR/h].
    maintenance_<kind>_eur_per_km, toll_<kind>_eur_per_km : float
        Per powertrain kind [EUR/km].
    """

    trips_per_day: float
    days_per_year: float
    service_years: float
    night_charging: bool
    depot_node_ids: tuple
    interest_rate: float
    depreciation_rate_per_year: float
    battery_residual_by_soh: bool
    glider_eur: float
    trailer_eur: float
    engine_eur_per_kw: float
    aftertreatment_eur: float
    fuel_tank_eur: float
    electric_machine_eur_per_kw: float
    battery_price_eur_per_kwh: float
    battery_price_decline_per_year: float
    onboard_charger_eur: float
    diesel_price_eur_per_l: float
    electricity_depot_price_eur_per_kwh: float
    electricity_public_price_eur_per_kwh: float
    charging_efficiency: float
    driver_cost_eur_per_h: float
    maintenance_conventional_eur_per_km: float
    maintenance_battery_electric_eur_per_km: float
    maintenance_hybrid_eur_per_km: float
    toll_conventional_eur_per_km: float
    toll_battery_electric_eur_per_km: float
    toll_hybrid_eur_per_km: float

    def __post_init__(self):
        for f in dataclasses.fields(self):
            name, value = f.name, getattr(self, f.name)
            if name in _BOOLS:
                if not isinstance(value, (bool, np.bool_)):
                    _bad(name, f"expected true or false, got {value!r}")
                object.__setattr__(self, name, bool(value))
                continue
            if name == "depot_node_ids":
                ids = (value,) if isinstance(value, str) else value
                if not isinstance(ids, (list, tuple)) or not all(isinstance(x, str) for x in ids):
                    _bad(name, f"expected a list of node ids, got {value!r}")
                object.__setattr__(self, name, tuple(ids))
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                _bad(name, f"expected a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                _bad(name, f"must be finite, got {value}")
            if value < 0:
                _bad(name, f"must be >= 0, got {value}")
            if name in _RATES and not value < 1:
                _bad(name, f"must be within [0, 1), got {value}")
            if name in _POSITIVE and not value > 0:
                _bad(name, f"must be > 0, got {value}")
            if name == "days_per_year" and not 0 < value <= 366:
                _bad(name, f"must be within (0, 366], got {value}")
            if name == "charging_efficiency" and not 0 < value <= 1:
                _bad(name, f"must be within (0, 1], got {value}")
            object.__setattr__(self, name, value)

    def service_life(self) -> ServiceLife:
        """The operation pattern as :class:`vehicle_model.battery.ServiceLife`."""
        return ServiceLife(trips_per_day=self.trips_per_day, days_per_year=self.days_per_year,
                           years=self.service_years, night_charging=self.night_charging)

    def with_service_life(self, life: ServiceLife) -> CostParameters:
        """These costs with the operation pattern of ``life`` (e.g. from CLI options)."""
        return dataclasses.replace(self, trips_per_day=life.trips_per_day,
                                   days_per_year=life.days_per_year, service_years=life.years,
                                   night_charging=life.night_charging)


_FIELDS = tuple(f.name for f in dataclasses.fields(CostParameters))


def _default_path():
    return resources.files("vehicle_model") / "data" / "costs" / "default.toml"


@functools.lru_cache(maxsize=1)
def _default_data() -> dict:
    with _default_path().open("rb") as fh:
        return tomllib.load(fh)["costs"]


def _user_table(source, where: str | None = None):
    """(table, where) of a user's [costs]: a mapping is the table itself (named ``where`` in
    messages), a path its [costs]."""
    if isinstance(source, Mapping):
        table = dict(source)
    else:
        path = Path(source)
        try:
            data = tomllib.loads(path.read_bytes().decode("utf-8"))
        except OSError as exc:
            raise InputError(f"{path}: cannot read cost file ({exc.strerror})") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"{path}: not valid TOML ({exc})") from None
        table, where = data.get("costs", {}), str(path)
    at = f"{where}: " if where else ""
    if not isinstance(table, dict):
        raise InputError(f"{at}costs: must be a table")
    unknown = sorted(set(table) - set(_FIELDS) - {"source"})
    if unknown:
        raise InputError(f"{at}costs: unknown key(s) {', '.join(unknown)} "
                         f"(known: {', '.join(_FIELDS)})")
    if not isinstance(table.get("source", {}), dict):
        raise InputError(f"{at}costs.source: must be a table")
    return table, where


def load_costs(source=None, *, overrides=None, where: str | None = None) -> CostParameters:
    """Cost parameters: the shipped defaults, overridden by a user's ``[costs]`` table.

    Parameters
    ----------
    source : None, path or mapping
        ``None``: the defaults. A path: a TOML file whose ``[costs]`` table
        overrides them (a file without one gives the defaults; other tables,
        e.g. of a batch spec, are ignored). A mapping: the ``[costs]`` table
        itself. Unknown keys and invalid values raise :class:`InputError`
        naming the file and the field.
    overrides : mapping, optional
        A further ``[costs]`` table applied over ``source`` (e.g. a batch
        spec's own ``[costs]`` over the file its ``costs.file`` names).
    where : str, optional
        The name of the mapping(s) in messages (e.g. the spec file).
    """
    base = {k: v for k, v in _default_data().items() if k != "source"}
    origin = dict.fromkeys(base, str(_default_path()))
    for layer in (source, overrides):
        if layer is None:
            continue
        table, at = _user_table(layer, where)
        for k, v in table.items():
            if k != "source":
                base[k], origin[k] = v, at
    try:
        return CostParameters(**base)
    except InputError as exc:
        at = origin.get(exc.field)
        raise InputError(f"{at + ': ' if at else ''}costs.{exc.field}: {exc.what}") from None


def cost_sources(source=None) -> dict[str, str]:
    """Where each cost value comes from: the defaults' notes, a user's ``[costs.source]``
    notes, and ``"user value (<file>)"`` for overridden values without a note."""
    notes = dict(_default_data().get("source", {}))
    if source is not None:
        table, where = _user_table(source)
        given = table.get("source", {})
        for k in table:
            if k != "source":
                notes[k] = str(given.get(k, f"user value ({where or 'costs table'})"))
    return notes


def capital_recovery_factor(interest_rate, years):
    """Capital recovery factor ``i / (1 - (1 + i)^-n)`` [1/year]; ``1/n`` at ``i = 0``.

    Annuity per unit of present value over ``n`` years; written with
    ``expm1``/``log1p`` so that it is exact for small ``i``. Vectorised.
    """
    i = np.asarray(interest_rate, dtype=float)
    n = np.asarray(years, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        crf = np.where(i > 0, i / -np.expm1(-n * np.log1p(i)), 1.0 / n)
    return float(crf) if crf.ndim == 0 else crf


def _column(columns, name, n, default=None):
    if name not in columns:
        if default is not None:
            return np.full(n, default)
        raise InputError(f"tco_many: missing input column {name!r}")
    try:
        a = np.atleast_1d(np.asarray(columns[name], dtype=float))
    except (TypeError, ValueError):
        raise InputError(f"tco_many: column {name!r} must be numbers") from None
    if a.ndim != 1 or a.size not in (1, n):
        raise InputError(f"tco_many: column {name!r} has {a.size} values, expected {n}")
    return np.broadcast_to(a, (n,)).astype(float)


def _replacements(costs, soh_loss, night_frac, battery_kwh, cycle_life, ok):
    """Eq. (33) over the service life, per row: (replacements, SoH loss per year).

    The rule is :func:`vehicle_model.battery.battery_replacements` (on arrays);
    rows without a battery give (0, 0), rows with non-finite inputs NaN.
    """
    cap_j = battery_kwh * 3.6e6
    has = ok & (battery_kwh > 0)
    # rows without a battery get harmless inputs (capacity 1 J) and the result 0
    count, per_year = battery_replacements(np.where(has, soh_loss, 0.0), costs.service_life(),
                                           np.where(has, night_frac * cap_j, 0.0), np.where(has, cap_j, 1.0),
                                           np.where(has, cycle_life, 1.0))
    count = np.where(has, count, 0.0)
    per_year = np.where(has, per_year, 0.0)
    return np.where(ok, count, np.nan), np.where(ok, per_year, np.nan)


def tco_many(columns, costs: CostParameters | None = None) -> dict[str, np.ndarray]:
    """TCO of N configurations on their missions, vectorised (see module docstring).

    Parameters
    ----------
    columns : mapping of column name -> array (a dict or a pandas DataFrame)
        :data:`INPUT_COLUMNS` for every row and :data:`ELECTRIC_INPUT_COLUMNS`
        where the truck has an electric drive (their values are ignored for
        conventional rows, so NaN there is fine); :func:`cost_inputs` builds a
        row. Units as named: ``distance_m`` [m], ``trip_time_s`` [s],
        ``fuel_l`` [L], powers [kW], ``battery_kwh`` and charged energies (into
        the packs) [kWh], SoC and ``soh_loss`` per trip [-]. A row whose
        ``kind`` is empty/None gives NaN.
    costs : CostParameters, optional
        Default :func:`load_costs()`.

    Returns
    -------
    dict of numpy arrays
        :data:`OUTPUT_COLUMNS`, each of length N.
    """
    c = load_costs() if costs is None else costs
    if "kind" not in columns:
        raise InputError("tco_many: missing input column 'kind'")
    kind = np.atleast_1d(np.asarray(columns["kind"], dtype=object)).astype(str)
    n = kind.size
    missing = np.isin(kind, ("None", "nan", ""))
    unknown = sorted(set(kind[~missing]) - set(KINDS))
    if unknown:
        raise InputError(f"tco_many: unknown powertrain kind(s) {', '.join(unknown)} "
                         f"(known: {', '.join(KINDS)})")
    col = {k: _column(columns, k, n) for k in INPUT_COLUMNS if k != "kind"}
    has_engine = (kind == "conventional") | (kind == "hybrid")
    has_drive = (kind == "battery_electric") | (kind == "hybrid")
    if has_drive.any():
        for k in ELECTRIC_INPUT_COLUMNS:
            col[k] = np.where(has_drive, _column(columns, k, n, 0.0 if k.startswith("depot") else None),
                              0.0)
    else:
        col.update({k: np.zeros(n) for k in ELECTRIC_INPUT_COLUMNS})
    nan = np.where(missing, np.nan, 0.0)          # NaN for rows without a kind
    T, i = c.service_years, c.interest_rate
    crf = capital_recovery_factor(i, T)
    discount_T = (1.0 + i) ** -T
    trips_year = c.trips_per_day * c.days_per_year
    km_year = col["distance_m"] / 1000.0 * trips_year + nan

    # purchase and capex
    battery_kwh = np.where(has_drive, col["battery_kwh"], 0.0)
    p_battery = battery_kwh * c.battery_price_eur_per_kwh
    p_other = (c.glider_eur + c.trailer_eur
               + np.where(has_engine, col["engine_power_kw"] * c.engine_eur_per_kw
                          + c.aftertreatment_eur + c.fuel_tank_eur, 0.0)
               + np.where(has_drive, col["motor_power_kw"] * c.electric_machine_eur_per_kw
                          + c.onboard_charger_eur, 0.0))
    purchase = p_battery + p_other + nan
    capex = crf * purchase

    # battery wear (Eq. 33) and what the night charge puts back (as battery_life)
    deficit = np.maximum(col["soc_initial"] - col["soc_final"], 0.0)          # per trip [-]
    day_need = c.trips_per_day * deficit                                       # per day [-]
    night_frac = np.minimum(day_need, col["battery_soc_window"]) if c.night_charging \
        else np.zeros(n)
    finite = np.isfinite(col["soh_loss"] + night_frac + col["battery_cycle_life"]) & ~missing
    count, per_year = _replacements(c, col["soh_loss"], night_frac, battery_kwh,
                                    col["battery_cycle_life"], finite)
    # k-th set bought at t_k = k / per_year: price x (1 - d)^t_k, discounted by (1 + i)^-t_k
    q = (1.0 - c.battery_price_decline_per_year) / (1.0 + i)
    safe = np.where(per_year > 0, per_year, 1.0)
    r = q ** (1.0 / safe)
    with np.errstate(invalid="ignore", divide="ignore"):
        series = np.where(np.abs(1.0 - r) > 1e-12, r * (1.0 - r ** count) / (1.0 - r), count)
    replacement = crf * p_battery * series

    # residual value at the end of service, discounted and annualised (negative)
    remaining_soh = np.clip(count + 1.0 - per_year * T, 0.0, 1.0)
    keep = (1.0 - c.depreciation_rate_per_year) ** T
    if c.battery_residual_by_soh:
        battery_left = p_battery * (1.0 - c.battery_price_decline_per_year) ** T * remaining_soh
    else:
        battery_left = p_battery * keep
    residual = -crf * discount_T * (p_other * keep + battery_left) + nan

    # energy: diesel; electricity by where it is charged (grid = into packs / efficiency)
    cap_kwh = battery_kwh
    depot_node = np.minimum(col["depot_charged_energy_kwh"], col["charged_energy_kwh"])
    depot_pack_kwh_day = night_frac * cap_kwh + c.trips_per_day * depot_node
    public_pack_kwh_day = ((day_need - night_frac) * cap_kwh
                           + c.trips_per_day * (col["charged_energy_kwh"] - depot_node))
    grid_depot = depot_pack_kwh_day * c.days_per_year / c.charging_efficiency + nan
    grid_public = public_pack_kwh_day * c.days_per_year / c.charging_efficiency + nan
    diesel_l = np.where(has_engine, col["fuel_l"], 0.0) * trips_year + nan
    diesel = diesel_l * c.diesel_price_eur_per_l
    el_depot = grid_depot * c.electricity_depot_price_eur_per_kwh
    el_public = grid_public * c.electricity_public_price_eur_per_kwh
    energy = diesel + el_depot + el_public

    # driver (Eq. 27 trip time), maintenance and tolls per kind
    driver = c.driver_cost_eur_per_h * col["trip_time_s"] / 3600.0 * trips_year + nan
    by_kind = {k: (getattr(c, f"maintenance_{k}_eur_per_km"), getattr(c, f"toll_{k}_eur_per_km"))
               for k in KINDS}
    maint_km = np.select([kind == k for k in KINDS], [m for m, _ in by_kind.values()], np.nan)
    toll_km = np.select([kind == k for k in KINDS], [t for _, t in by_kind.values()], np.nan)
    maintenance = maint_km * km_year
    toll = toll_km * km_year

    total = capex + replacement + residual + energy + driver + maintenance + toll
    with np.errstate(invalid="ignore", divide="ignore"):
        per_km = np.where(km_year > 0, total / km_year, np.nan)
    out = {
        "tco_eur_per_km": per_km, "tco_eur_per_year": total, "capex_eur_per_year": capex,
        "battery_replacement_eur_per_year": replacement + nan, "residual_eur_per_year": residual,
        "energy_eur_per_year": energy, "diesel_eur_per_year": diesel,
        "electricity_depot_eur_per_year": el_depot, "electricity_public_eur_per_year": el_public,
        "driver_eur_per_year": driver, "maintenance_eur_per_year": maintenance,
        "toll_eur_per_year": toll, "purchase_eur": purchase, "battery_purchase_eur": p_battery + nan,
        "battery_replacements": count, "soh_loss_per_year": per_year,
        "distance_km_per_year": km_year, "diesel_l_per_year": diesel_l,
        "grid_energy_depot_kwh_per_year": grid_depot,
        "grid_energy_public_kwh_per_year": grid_public,
        "capital_recovery_factor_per_year": np.full(n, crf) + nan,
    }
    return {k: np.asarray(out[k], dtype=float) for k in OUTPUT_COLUMNS}


def tco(summary: dict, vehicle, costs: CostParameters | None = None) -> dict:
    """TCO of one vehicle on its mission: :func:`tco_many` of :func:`cost_inputs`.

    Returns
    -------
    dict
        :data:`OUTPUT_COLUMNS` as floats (``battery_replacements`` an int).
    """
    costs = load_costs() if costs is None else costs
    row = cost_inputs(summary, vehicle, costs)
    out = tco_many({k: [v] for k, v in row.items()}, costs)
    return {k: int(v[0]) if k == "battery_replacements" else float(v[0]) for k, v in out.items()}
