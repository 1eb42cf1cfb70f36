"""Typed, frozen parameter sets loaded from ``config/vehicles/*.yaml``.

Every numeric field carries its unit in its name. Numeric fields may hold a float or a numpy
array: :func:`batched` replaces chosen fields by arrays of shape ``(B, 1)`` so that every
component function broadcasts over a leading batch axis (a GA population, a sensitivity sample)
against the time axis of a cycle.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from rigenergy.io.config import load_validated
from rigenergy.errors import ConfigError

CONFIGURATIONS = ("central", "axle", "hub", "hub_planetary")


@dataclass(frozen=True)
class Gear:
    """A fixed-ratio gear stage (2.28) with efficiency and input-side idle loss (2.30, 2.31)."""

    ratio: Any
    efficiency: Any
    idle_loss_W_per_radps: Any = 0.0
    idle_loss_W_per_radps2: Any = 0.0


@dataclass(frozen=True)
class Planetary:
    """Planetary reduction, sun in, carrier out, ring fixed: ratio = 1 + Z_ring / Z_sun."""

    ring_teeth: int
    sun_teeth: int
    efficiency: Any

    @property
    def ratio(self) -> float:
        return 1.0 + self.ring_teeth / self.sun_teeth

    def as_gear(self) -> Gear:
        return Gear(ratio=self.ratio, efficiency=self.efficiency)


@dataclass(frozen=True)
class Transmission:
    """Motor-side transmission inertia and friction: the parameters the estimation identifies."""

    inertia_kgm2: Any
    coulomb_friction_Nm: Any
    viscous_friction_Nms: Any


@dataclass(frozen=True)
class TorqueConverter:
    """Characteristic curves over the speed ratio phi = w_turbine / w_pump (2.32, 2.33)."""

    pump_diameter_m: Any
    fluid_density_kgm3: Any
    speed_ratio: np.ndarray
    torque_ratio: np.ndarray
    capacity_factor: np.ndarray
    engage_speed_kmh: float
    disengage_speed_kmh: float


@dataclass(frozen=True)
class Driveline:
    configuration: str
    gearbox: Gear | None = None
    differential: Gear | None = None
    planetary: Planetary | None = None
    transmission: Transmission = field(default_factory=lambda: Transmission(0.0, 0.0, 0.0))
    torque_converter: TorqueConverter | None = None
    torque_split: tuple[float, ...] | None = None
    component_masses_kg: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class LossModel:
    """P_loss = kc*T^2 + ki*|w| + kw*|w|^3 + C0 (motor active)."""

    copper_W_per_Nm2: Any
    iron_W_per_radps: Any
    windage_W_per_radps3: Any
    constant_W: Any


@dataclass(frozen=True)
class Motor:
    max_torque_Nm: Any
    max_power_W: Any
    max_speed_rpm: Any
    continuous_torque_Nm: Any = None
    continuous_power_W: Any = None
    rotor_inertia_kgm2: Any = 0.0
    mass_kg: Any = 0.0
    loss_model: LossModel | None = None
    efficiency_map_file: Path | None = None


@dataclass(frozen=True)
class Cell:
    capacity_Ah: Any
    min_voltage_V: float
    max_voltage_V: float
    max_discharge_current_A: float
    max_charge_current_A: float
    mass_kg: float | None = None


#: Time constant of the RC pair of the RC pair (effect ``rc_polarisation``).
RC_TAU_S = 60.0
#: SOC below which the low-SOC resistance rise (effect ``resistance_low_soc``) starts the resistance.
LOW_SOC_KNEE_PCT = 30.0
#: Temperature below which the cold resistance rise (effect ``resistance_temperature``) starts.
TEMPERATURE_REFERENCE_C = 25.0
#: Rate of the one-state OCV hysteresis (effect ``ocv_hysteresis``) (per Ah of charge through the pack).
HYSTERESIS_RATE_PER_AH = 1.0


@dataclass(frozen=True)
class Battery:
    chemistry: str
    cells_in_series: Any
    cells_in_parallel: Any
    initial_soc_pct: Any
    temperature_C: Any
    cell: Cell
    ocv_soc_pct: np.ndarray
    ocv_cell_V: np.ndarray
    r_soc_pct: np.ndarray
    r_temperature_C: np.ndarray
    r_cell_mOhm: np.ndarray  # shape (n_temperature, n_soc)
    resistance_scale: Any = 1.0  # multiplies R_int; 1.0 = as tabulated (used for ageing studies)
    # optional dynamics beyond the OCV-R model (zero = absent); see the schema's descriptions
    rc_r1_fraction: Any = 0.0
    rc_tau_s: Any = RC_TAU_S
    hysteresis_cell_V: Any = 0.0
    hysteresis_rate_per_Ah: Any = HYSTERESIS_RATE_PER_AH
    low_soc_gain: Any = 0.0
    low_soc_knee_pct: Any = LOW_SOC_KNEE_PCT
    temperature_coeff_per_K: Any = 0.0
    temperature_reference_C: Any = TEMPERATURE_REFERENCE_C
    thermal_capacity_J_per_K: Any = 0.0  # 0 = isothermal at temperature_C
    thermal_resistance_K_per_W: Any = 1.0
    ambient_C: Any = 20.0
    # the BMS's current limits (optional ``battery.bms_limits``; None = the cell limits only):
    # factors on the cell's max charge / discharge current over temperature and over SOC
    bms_temperature_C: Any = None
    bms_charge_factor: Any = None
    bms_discharge_factor: Any = None
    bms_soc_pct: Any = None
    bms_charge_soc_factor: Any = None
    bms_discharge_soc_factor: Any = None

    @property
    def capacity_Ah(self):
        return self.cell.capacity_Ah * self.cells_in_parallel


@dataclass(frozen=True)
class Controller:
    """Driver PI and vehicle controller of the dynamic model (defaults: the vehicle schema)."""
    driver_kp_N_per_mps: float
    driver_ki_N_per_m: float
    driver_feedforward: bool
    regen_soc_max_pct: float
    brake_max_decel_mps2: float
    kickdown_accel_mps2: float
    kickdown_max_speed_kmh: float


@dataclass(frozen=True)
class Vehicle:
    name: str
    mass_kg: Any
    frontal_area_m2: Any
    drag_coefficient: Any
    rolling_resistance: Any
    air_density_kgm3: Any
    wheel_radius_m: Any
    wheel_mass_kg: Any
    wheel_inertia_constant: Any
    aux_power_W: Any
    driveline: Driveline
    motor: Motor
    inverter_efficiency: Any
    battery: Battery
    # defaults of the keys below live in the vehicle schema (src/rigenergy/io/schemas/vehicle.schema.yaml)
    dcdc_efficiency: Any
    gravity_mps2: float
    n_wheels: int
    max_speed_kmh: float
    controller: Controller
    dynamic_dt_s: float
    description: str = ""
    source: str = ""

    @property
    def wheel_inertia_kgm2(self):
        """Per wheel, J = C m r^2 (2.27)."""
        return self.wheel_inertia_constant * self.wheel_mass_kg * self.wheel_radius_m**2


def _arr(values, path, key) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ConfigError(path, "expected finite numbers", key=key)
    return a


def _increasing(a: np.ndarray, path, key):
    if np.any(np.diff(a) <= 0):
        raise ConfigError(path, f"expected strictly increasing values, got {a.tolist()}", key=key)


def _gear(d) -> Gear | None:
    return None if d is None else Gear(**d)


def vehicle_from_dict(d: dict, path: str | Path = "<dict>") -> Vehicle:
    """Build a :class:`Vehicle` from an already schema-validated mapping, with table checks."""
    path = Path(path)
    dl = d["driveline"]
    conf = dl["configuration"]
    needs = {
        "central": ["gearbox", "differential", "torque_converter", "transmission"],
        "axle": ["differential"],
        "hub": [],
        "hub_planetary": ["planetary"],
    }[conf]
    for key in needs:
        if key not in dl:
            raise ConfigError(path, f"required for configuration '{conf}'", key=f"driveline.{key}")
    tc = None
    if "torque_converter" in dl:
        t = dl["torque_converter"]
        phi = _arr(t["speed_ratio"], path, "driveline.torque_converter.speed_ratio")
        _increasing(phi, path, "driveline.torque_converter.speed_ratio")
        if phi[0] != 0.0 or phi[-1] != 1.0:
            raise ConfigError(path, "expected the table to run from 0.0 to 1.0", key="driveline.torque_converter.speed_ratio")
        for k in ("torque_ratio", "capacity_factor"):
            if len(t[k]) != len(phi):
                raise ConfigError(path, f"expected {len(phi)} values (one per speed_ratio), got {len(t[k])}",
                                  key=f"driveline.torque_converter.{k}")
        cap = _arr(t["capacity_factor"], path, "driveline.torque_converter.capacity_factor")
        if cap[-1] != 0.0 or np.any(np.diff(cap) > 0) or np.any(cap[:-1] <= 0):
            raise ConfigError(path, "expected positive values falling to 0.0 at speed ratio 1.0",
                              key="driveline.torque_converter.capacity_factor")
        lk = t["lockup"]
        if lk["disengage_speed_kmh"] > lk["engage_speed_kmh"]:
            raise ConfigError(path, "expected disengage_speed_kmh <= engage_speed_kmh",
                              key="driveline.torque_converter.lockup.disengage_speed_kmh")
        tc = TorqueConverter(
            pump_diameter_m=t["pump_diameter_m"], fluid_density_kgm3=t["fluid_density_kgm3"],
            speed_ratio=phi, torque_ratio=_arr(t["torque_ratio"], path, "driveline.torque_converter.torque_ratio"),
            capacity_factor=cap, engage_speed_kmh=lk["engage_speed_kmh"],
            disengage_speed_kmh=lk["disengage_speed_kmh"],
        )
    pl = dl.get("planetary")
    driveline = Driveline(
        configuration=conf,
        gearbox=_gear(dl.get("gearbox")),
        differential=_gear(dl.get("differential")),
        planetary=None if pl is None else Planetary(**pl),
        transmission=Transmission(**dl["transmission"]) if "transmission" in dl else Transmission(0.0, 0.0, 0.0),
        torque_converter=tc,
        torque_split=tuple(dl["torque_split"]) if "torque_split" in dl else None,
        component_masses_kg=dict(dl.get("component_masses_kg", {})),
    )
    m = dict(d["motor"])
    m.pop("type", None)
    lm = m.pop("loss_model", None)
    emf = m.pop("efficiency_map_file", None)
    motor = Motor(**m, loss_model=None if lm is None else LossModel(**lm),
                  efficiency_map_file=None if emf is None else (path.parent / emf))
    b = d["battery"]
    soc = _arr(b["ocv"]["soc_pct"], path, "battery.ocv.soc_pct")
    _increasing(soc, path, "battery.ocv.soc_pct")
    ocv = _arr(b["ocv"]["cell_voltage_V"], path, "battery.ocv.cell_voltage_V")
    if len(ocv) != len(soc):
        raise ConfigError(path, f"expected {len(soc)} values (one per soc_pct), got {len(ocv)}", key="battery.ocv.cell_voltage_V")
    rs = _arr(b["resistance"]["soc_pct"], path, "battery.resistance.soc_pct")
    rt = _arr(b["resistance"]["temperature_C"], path, "battery.resistance.temperature_C")
    _increasing(rs, path, "battery.resistance.soc_pct")
    _increasing(rt, path, "battery.resistance.temperature_C")
    rm = b["resistance"]["cell_resistance_mOhm"]
    if len(rm) != len(rt) or any(len(row) != len(rs) for row in rm):
        raise ConfigError(path, f"expected {len(rt)} rows (temperatures) of {len(rs)} values (SOC points)",
                          key="battery.resistance.cell_resistance_mOhm")
    rm = _arr(rm, path, "battery.resistance.cell_resistance_mOhm")
    if np.any(rm <= 0):
        raise ConfigError(path, "expected positive resistances", key="battery.resistance.cell_resistance_mOhm")
    cell = Cell(**b["cell"])
    extra = {}
    if "rc_pair" in b:
        extra.update(rc_r1_fraction=b["rc_pair"]["r1_fraction"], rc_tau_s=b["rc_pair"]["tau_s"])
    if "hysteresis" in b:
        extra.update(hysteresis_cell_V=b["hysteresis"]["half_width_cell_V"],
                     hysteresis_rate_per_Ah=b["hysteresis"]["rate_per_Ah"])
    if "low_soc_resistance" in b:
        extra.update(low_soc_gain=b["low_soc_resistance"]["gain"], low_soc_knee_pct=b["low_soc_resistance"]["knee_soc_pct"])
    if "temperature_resistance" in b:
        extra.update(temperature_coeff_per_K=b["temperature_resistance"]["coeff_per_K"],
                     temperature_reference_C=b["temperature_resistance"]["reference_C"])
    if "thermal" in b:
        extra.update(thermal_capacity_J_per_K=b["thermal"]["heat_capacity_J_per_K"],
                     thermal_resistance_K_per_W=b["thermal"]["thermal_resistance_K_per_W"],
                     ambient_C=b["thermal"]["ambient_C"])
    if "bms_limits" in b:
        extra.update(_bms_limits(b["bms_limits"], path))
    if cell.min_voltage_V >= cell.max_voltage_V:
        raise ConfigError(path, "expected min_voltage_V < max_voltage_V", key="battery.cell.min_voltage_V")
    battery = Battery(
        chemistry=b["chemistry"], cells_in_series=b["cells_in_series"], cells_in_parallel=b["cells_in_parallel"],
        initial_soc_pct=b["initial_soc_pct"], temperature_C=b["temperature_C"], cell=cell,
        ocv_soc_pct=soc, ocv_cell_V=ocv, r_soc_pct=rs, r_temperature_C=rt, r_cell_mOhm=rm, **extra,
    )
    return Vehicle(
        name=d["name"], description=d.get("description", ""), mass_kg=d["mass_kg"],
        frontal_area_m2=d["frontal_area_m2"], drag_coefficient=d["drag_coefficient"],
        rolling_resistance=d["rolling_resistance"], air_density_kgm3=d["air_density_kgm3"],
        gravity_mps2=d["gravity_mps2"], wheel_radius_m=d["wheel_radius_m"],
        wheel_mass_kg=d["wheel_mass_kg"], wheel_inertia_constant=d["wheel_inertia_constant"],
        n_wheels=d["n_wheels"], aux_power_W=d["aux_power_W"], max_speed_kmh=d["max_speed_kmh"],
        driveline=driveline, motor=motor, inverter_efficiency=d["inverter"]["efficiency"],
        dcdc_efficiency=d["dcdc"]["efficiency"], battery=battery,
        controller=Controller(**d["controller"]), dynamic_dt_s=d["simulation"]["dynamic_dt_s"],
        source=str(path),
    )


def _bms_limits(d: dict, path) -> dict:
    """The ``battery.bms_limits`` block as Battery fields (tables checked: increasing abscissae,
    one factor per point, factors in [0, 1])."""
    out = {}
    for axis, names in (("temperature_C", ("charge_factor", "discharge_factor")),
                        ("soc_pct", ("charge_soc_factor", "discharge_soc_factor"))):
        if axis not in d:
            continue
        x = _arr(d[axis], path, f"battery.bms_limits.{axis}")
        _increasing(x, path, f"battery.bms_limits.{axis}")
        out["bms_temperature_C" if axis == "temperature_C" else "bms_soc_pct"] = x
        for name in names:
            key = f"battery.bms_limits.{name}"
            f = _arr(d.get(name, [1.0] * len(x)), path, key)
            if len(f) != len(x):
                raise ConfigError(path, f"expected {len(x)} values (one per {axis}), got {len(f)}", key=key)
            if np.any(f < 0.0) or np.any(f > 1.0):
                raise ConfigError(path, "expected factors between 0 and 1", key=key)
            out[f"bms_{name}"] = f
    return out


def load_vehicle(path: str | Path) -> Vehicle:
    """Load and validate a vehicle file. Errors name the file, the key and what was expected."""
    data = load_validated(path, "vehicle")
    return vehicle_from_dict(data, path)


# ----------------------------------------------------------------------------- overrides

def _replace_path(obj, parts: list[str], value, full: str):
    name = parts[0]
    if not dataclasses.is_dataclass(obj) or name not in {f.name for f in dataclasses.fields(obj)}:
        raise KeyError(f"unknown parameter '{full}'")
    if len(parts) == 1:
        return dataclasses.replace(obj, **{name: value})
    child = getattr(obj, name)
    if child is None:
        raise KeyError(f"parameter '{full}' is not defined for this vehicle")
    return dataclasses.replace(obj, **{name: _replace_path(child, parts[1:], value, full)})


def get_value(obj, dotted: str):
    """Read a parameter by dotted name, e.g. ``"driveline.gearbox.ratio"``."""
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def with_values(vehicle: Vehicle, values: Mapping[str, Any]) -> Vehicle:
    """A copy of ``vehicle`` with dotted-name parameters replaced (inputs are never mutated)."""
    for dotted, value in values.items():
        vehicle = _replace_path(vehicle, dotted.split("."), value, dotted)
    return vehicle


def batched(vehicle: Vehicle, values: Mapping[str, Any]) -> tuple[Vehicle, int]:
    """Replace parameters by 1-D arrays of one common length B, reshaped to ``(B, 1)``.

    Returns the batched vehicle and B. Time series computed from it have shape ``(B, T)``.
    """
    sizes = {k: np.size(v) for k, v in values.items()}
    if len(set(sizes.values())) > 1:
        raise ValueError(f"batched parameters must have one common length, got {sizes}")
    n = next(iter(sizes.values())) if sizes else 1
    arrs = {k: np.asarray(v, dtype=float).reshape(n, 1) for k, v in values.items()}
    return with_values(vehicle, arrs), n


def _walk_batch(obj, fn):
    """Rebuild ``obj`` applying ``fn`` to every batched (B, 1) array field."""
    if not dataclasses.is_dataclass(obj):
        return obj
    changes = {}
    for f in dataclasses.fields(obj):
        val = getattr(obj, f.name)
        if isinstance(val, np.ndarray) and val.ndim == 2 and val.shape[1] == 1:
            changes[f.name] = fn(val)
        elif dataclasses.is_dataclass(val):
            new = _walk_batch(val, fn)
            if new is not val:
                changes[f.name] = new
    return dataclasses.replace(obj, **changes) if changes else obj


def batch_size(vehicle: Vehicle) -> int | None:
    """B of a vehicle made by :func:`batched`, or None when unbatched."""
    stack = [vehicle]
    while stack:
        obj = stack.pop()
        for val in obj.__dict__.values():
            if isinstance(val, np.ndarray):
                if val.ndim == 2 and val.shape[1] == 1:
                    return val.shape[0]
            elif dataclasses.is_dataclass(val):
                stack.append(val)
    return None


def batch_slice(vehicle: Vehicle, rows: slice) -> Vehicle:
    """The parameter sets ``rows`` of a batched vehicle (still batched, shape (b, 1))."""
    return _walk_batch(vehicle, lambda a: a[rows])
