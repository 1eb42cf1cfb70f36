"""The vocabulary of hidden effects: what the virtual test rig can hide in its logs and the
discrepancy workflow can name.

Each effect is a parametric change with a physical meaning and one magnitude, applied either to
the vehicle's parameters (plant effects) or to what the logger records (sensor effects).
The ids are part of the project's interface (used by the rig scenarios, the truth files and the
discrepancy workflow's model patches).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

# the battery's effect constants live with the battery parameters (their defaults)
from rigenergy.parameters.vehicle import (HYSTERESIS_RATE_PER_AH, LOW_SOC_KNEE_PCT, RC_TAU_S, TEMPERATURE_REFERENCE_C,
                                         Vehicle, get_value, with_values)



#: ``gearbox_idle_loss_power``: the loss torque m is given at this gearbox input speed, and the
#: exponent k is profiled over these values (physical range: 1 = dry friction, 2 = churning/windage;
#: 2.5 bounds it above).
IDLE_LOSS_REFERENCE_RADPS = 200.0  # about 9 km/h on the test vehicle (ratio 49, r 0.6 m): inside the logged range
IDLE_LOSS_EXPONENTS = (1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5)


@dataclass(frozen=True)
class Effect:
    id: str
    kind: str          # "plant" (changes the physics) or "sensor" (changes what is logged)
    unit: str
    meaning: str
    apply: Callable[[Vehicle, float], Vehicle] | None = None


def _scale(name: str, sign: float = 1.0):
    return lambda v, m: with_values(v, {name: get_value(v, name) * (1.0 + sign * m)})


def _add(name: str):
    return lambda v, m: with_values(v, {name: get_value(v, name) + m})


def _set(name: str, **also):
    return lambda v, m: with_values(v, {name: m, **also})


EFFECTS: dict[str, Effect] = {e.id: e for e in [
    Effect("capacity_fade", "plant", "fraction", "cell capacity lost to ageing: Q = Q_nominal (1 - m)",
           _scale("battery.cell.capacity_Ah", -1.0)),
    Effect("resistance_growth", "plant", "fraction", "internal resistance above the table: R = R_table (1 + m)",
           _scale("battery.resistance_scale")),
    Effect("rc_polarisation", "plant", "fraction of R0",
           f"an RC pair with R1 = m R0 and a time constant tau ({RC_TAU_S:g} s unless given; the discrepancy "
           "workflow fits it, 5-600 s)",
           _set("battery.rc_r1_fraction", **{"battery.rc_tau_s": RC_TAU_S})),
    Effect("resistance_low_soc", "plant", "gain",
           f"R0 x (1 + m (({LOW_SOC_KNEE_PCT:g} - SOC)/{LOW_SOC_KNEE_PCT:g})^2) below {LOW_SOC_KNEE_PCT:g} % SOC, "
           "beyond the table",
           _set("battery.low_soc_gain", **{"battery.low_soc_knee_pct": LOW_SOC_KNEE_PCT})),
    Effect("resistance_temperature", "plant", "1/K",
           f"R0 x (1 + m ({TEMPERATURE_REFERENCE_C:g} degC - T)) below {TEMPERATURE_REFERENCE_C:g} degC, beyond the table",
           _set("battery.temperature_coeff_per_K", **{"battery.temperature_reference_C": TEMPERATURE_REFERENCE_C})),
    Effect("ocv_hysteresis", "plant", "V per cell",
           f"OCV shifted by +-m, one-state hysteresis over about {1.0 / HYSTERESIS_RATE_PER_AH:g} Ah",
           _set("battery.hysteresis_cell_V", **{"battery.hysteresis_rate_per_Ah": HYSTERESIS_RATE_PER_AH})),
    Effect("coulomb_friction", "plant", "N*m", "extra constant drag torque on the motor shaft",
           _add("driveline.transmission.coulomb_friction_Nm")),
    Effect("viscous_friction", "plant", "N*m*s/rad", "extra speed-proportional drag on the motor shaft",
           _add("driveline.transmission.viscous_friction_Nms")),
    Effect("gearbox_idle_loss", "plant", "W per rad/s", "extra gearbox spin loss P0 = m w at the input",
           _add("driveline.gearbox.idle_loss_W_per_radps")),
    Effect("torque_converter_slip", "plant", "fraction", "converter capacity factor lower by m: more slip",
           lambda v, m: with_values(v, {"driveline.torque_converter.capacity_factor":
                                        v.driveline.torque_converter.capacity_factor * (1.0 - m)})),
    Effect("auxiliary_load", "plant", "W", "an unmodelled constant auxiliary consumer", _add("aux_power_W")),
    Effect("grade_error", "sensor", "fraction", "the logged (surveyed) grade is off by a factor: logged = true (1 + m)"),
    Effect("current_sensor_offset", "sensor", "A", "the logged pack current reads m too high (the BMS counts it too)"),
    # --- battery / sensor side
    Effect("voltage_sensor_gain", "sensor", "fraction",
           "the logged pack voltage is off by a factor: logged = true (1 + m) (the current model's "
           "power / voltage uses the logged voltage too)"),
    # --- drive side ---
    Effect("grade_bias", "sensor", "%-points",
           "the logged (surveyed) grade reads m %-points too high: logged = true + m (beside the scale grade_error)"),
    Effect("gearbox_idle_loss_power", "plant", f"N*m at {IDLE_LOSS_REFERENCE_RADPS:g} rad/s",
           f"extra gearbox spin loss at the input with a fitted speed exponent: P0 = m w_ref (w / w_ref)^k, "
           f"w_ref = {IDLE_LOSS_REFERENCE_RADPS:g} rad/s, k in [{IDLE_LOSS_EXPONENTS[0]:g}, {IDLE_LOSS_EXPONENTS[-1]:g}] "
           "(the own rig applies k = 2: driveline.gearbox.idle_loss_W_per_radps2 += m / w_ref)",
           lambda v, m: with_values(v, {"driveline.gearbox.idle_loss_W_per_radps2":
                                        get_value(v, "driveline.gearbox.idle_loss_W_per_radps2")
                                        + m / IDLE_LOSS_REFERENCE_RADPS})),
    Effect("lockup_slip", "plant", "fraction",
           "the engaged lockup clutch slips: motor speed = turbine speed (1 + m) while engaged, the slip power "
           "m T w_turbine is lost (the variant rig only: the dynamic kernel has no slipping lockup)"),
]}



def apply_plant_effects(vehicle: Vehicle, effects: dict[str, float]) -> Vehicle:
    """The vehicle with every plant effect applied (sensor effects are the logger's business)."""
    for eid, magnitude in effects.items():
        if eid not in EFFECTS:
            raise KeyError(f"unknown hidden effect '{eid}'; known: {', '.join(EFFECTS)}")
        eff = EFFECTS[eid]
        if eff.kind == "plant" and magnitude != 0.0:
            if eff.apply is None:
                raise KeyError(f"hidden effect '{eid}' is not simulated by this rig ({eff.meaning})")
            vehicle = eff.apply(vehicle, float(magnitude))
    return vehicle
