"""Inverter (DC-AC) and DC-DC converter with constant efficiency [thesis 2.5]."""

from __future__ import annotations

from rigenergy.numerics.jit import jitable
from rigenergy.numerics.select import select


@jitable
def dc_power_W(p_ac_W, efficiency):
    """DC-side power for AC-side power: drawn p/eta when motoring, p*eta when regenerating."""
    return select(p_ac_W >= 0.0, p_ac_W / efficiency, p_ac_W * efficiency)


def auxiliary_battery_power_W(aux_power_W, dcdc_efficiency):
    """Auxiliary consumers fed through the DC-DC converter."""
    return aux_power_W / dcdc_efficiency
