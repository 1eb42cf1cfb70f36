"""Gear stages: gearbox, differential, planetary (2.25, 2.26, 2.28, 2.30, 2.31).

Ideal kinematics (2.28): w_in = ratio * w_out, T_out = ratio * T_in. Losses: a constant
efficiency on the transmitted power plus a speed-dependent idle (spin) loss P0(w_in) = a*w + b*w^2
at the input shaft. Power flows are signed: positive towards the wheels (traction), negative in
regeneration. Backward (wheel side known, input wanted):

    traction      P_in = P_out / eta + P0            (2.30)
    regeneration  P_in = eta * P_out + P0            (2.31)

The thesis puts P0 inside the efficiency in (2.30); here P0 is added at the input in both modes
so that P_in is continuous at P_out = 0 (a choice where the thesis is loose; the difference is
P0*(1/eta - 1), under 1 % of the idle loss). :func:`output_power_W` is the exact inverse.
"""

from __future__ import annotations

import numpy as np
from rigenergy.numerics.jit import jitable

from rigenergy.numerics.select import select


def planetary_ratio(ring_teeth, sun_teeth):
    """Sun input, carrier output, ring held: w_sun / w_carrier = 1 + Z_ring / Z_sun."""
    return 1.0 + ring_teeth / sun_teeth


@jitable
def idle_loss_W(w_in_radps, a_W_per_radps, b_W_per_radps2):
    """P0(w) = a |w| + b w^2."""
    w = np.abs(w_in_radps)
    return a_W_per_radps * w + b_W_per_radps2 * w * w


@jitable
def input_power_W(p_out_W, w_in_radps, efficiency, a_W_per_radps=0.0, b_W_per_radps2=0.0):
    """Backward: input power needed for output power ``p_out_W`` (signed)."""
    p0 = idle_loss_W(w_in_radps, a_W_per_radps, b_W_per_radps2)
    return select(p_out_W >= 0.0, p_out_W / efficiency, p_out_W * efficiency) + p0


@jitable
def output_power_W(p_in_W, w_in_radps, efficiency, a_W_per_radps=0.0, b_W_per_radps2=0.0):
    """Forward: output power for input power ``p_in_W`` (inverse of :func:`input_power_W`)."""
    p = p_in_W - idle_loss_W(w_in_radps, a_W_per_radps, b_W_per_radps2)
    return select(p >= 0.0, p * efficiency, p / efficiency)


@jitable
def input_speed_radps(w_out_radps, ratio):
    return ratio * w_out_radps
