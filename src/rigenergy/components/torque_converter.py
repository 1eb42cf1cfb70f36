"""Torque converter with lockup clutch (2.32)-(2.36).

Speed ratio phi = w_turbine / w_pump. In converter mode (phi <= 1):

    T_pump    = xi(phi) * rho * d^5 * w_pump^2        (2.32, capacity factor xi)
    T_turbine = psi(phi) * T_pump                     (2.32, torque ratio psi)
    efficiency = psi(phi) * phi                       (2.33)

The thesis writes the squared speed as w_2; we read it as the pump (impeller) speed, the usual
form. Overrun (turbine faster than pump, phi > 1, coasting with the clutch open) is outside the
thesis; we treat it as a fluid coupling driven from the turbine: T_turbine = T_pump =
-xi(1/phi) rho d^5 w_turbine^2 (continuous at phi = 1, where both torques vanish).

The lockup clutch (2.34) makes T_pump = T_turbine and w_pump = w_turbine. Engagement is taken as
instantaneous with conservation of angular momentum; the kinetic energy lost is the clutch loss,
the discrete form of (2.35).

Functions take plain numbers or arrays so that they run vectorised in numpy and, unchanged,
inside the compiled dynamic kernel.
"""

from __future__ import annotations

import numpy as np
from rigenergy.numerics.jit import jitable

from rigenergy.numerics.interp import interp
from rigenergy.numerics.select import select

_EPS = 1e-9


@jitable
def pump_torque_Nm(w_pump, w_turbine, phi_tab, xi_tab, rho_d5):
    """The pump (impeller) torque alone, as in :func:`torques_Nm` (one table lookup less)."""
    forward = w_turbine <= w_pump
    ratio = select(forward, w_turbine / np.maximum(w_pump, _EPS), w_pump / np.maximum(w_turbine, _EPS))
    xi = np.interp(ratio, phi_tab, xi_tab)
    return select(forward, xi * rho_d5 * w_pump * w_pump, -xi * rho_d5 * w_turbine * w_turbine)


UNIFORM_POINTS = 2001  # resampling of the capacity table for the fast lookup (step 0.0005)


def uniform_capacity_table(phi_tab, xi_tab, n: int = UNIFORM_POINTS) -> np.ndarray:
    """xi on a uniform speed-ratio grid over [0, 1]; exact where the knots lie on the grid."""
    return np.interp(np.linspace(0.0, 1.0, n), phi_tab, xi_tab)


@jitable
def pump_torque_uniform_Nm(w_pump, w_turbine, xi_uniform, rho_d5):
    """:func:`pump_torque_Nm` with the capacity table resampled by :func:`uniform_capacity_table`:
    index arithmetic instead of a search (scalar use in compiled kernels; about 2x faster). The
    speed ratio is clipped to the table's [0, 1] (negative, noisy or missing speeds never index
    outside it)."""
    if w_turbine <= w_pump:
        ratio = w_turbine / max(w_pump, _EPS)
        scale = w_pump * w_pump
        sign = 1.0
    else:
        ratio = w_pump / max(w_turbine, _EPS)
        scale = w_turbine * w_turbine
        sign = -1.0
    # bounds: measured speeds are noisy and can be slightly negative or missing, which puts the
    # ratio far outside [0, 1] (a pump at -1 rpm against a turbine at rest: about -1e8) or makes it
    # NaN; a compiled kernel does no bounds checking, so the index is clamped to the table
    if not ratio > 0.0:  # also NaN
        ratio = 0.0
    elif ratio > 1.0:
        ratio = 1.0
    f = ratio * (xi_uniform.shape[0] - 1)
    i = max(min(int(f), xi_uniform.shape[0] - 2), 0)
    xi = xi_uniform[i] + (f - i) * (xi_uniform[i + 1] - xi_uniform[i])
    return sign * xi * rho_d5 * scale


@jitable
def torques_Nm(w_pump, w_turbine, phi_tab, psi_tab, xi_tab, rho_d5):
    """(T_pump, T_turbine) for non-negative speeds; ``rho_d5`` = fluid density * diameter^5."""
    forward = w_turbine <= w_pump
    ratio = select(forward, w_turbine / np.maximum(w_pump, _EPS), w_pump / np.maximum(w_turbine, _EPS))
    xi = interp(ratio, phi_tab, xi_tab)
    psi = interp(ratio, phi_tab, psi_tab)
    t_pump = select(forward, xi * rho_d5 * w_pump * w_pump, -xi * rho_d5 * w_turbine * w_turbine)
    t_turb = select(forward, psi * t_pump, t_pump)
    return t_pump, t_turb


def efficiency(phi, phi_tab, psi_tab):
    """eta = psi(phi) * phi (2.33) in converter mode."""
    return np.interp(phi, phi_tab, psi_tab) * phi


def rho_d5(fluid_density_kgm3, pump_diameter_m):
    return fluid_density_kgm3 * pump_diameter_m**5


class InverseTable:
    """Backward (quasi-static) solution: pump operating point for a turbine torque and speed.

    With h(phi) = phi^2 / (psi(phi) xi(phi)), which rises from 0 to infinity on [0, 1), the
    converter equations give h(phi) = rho d^5 w_t^2 / T_t for T_t > 0; phi follows by
    interpolation in a fine table of h, then T_pump = T_t / psi and w_pump = sqrt(T_pump/(xi rho d^5)).
    """

    def __init__(self, phi_tab, psi_tab, xi_tab, n: int = 4001):
        phi = np.linspace(0.0, 1.0, n)[:-1]  # h is infinite at phi = 1
        psi = np.interp(phi, phi_tab, psi_tab)
        xi = np.interp(phi, phi_tab, xi_tab)
        self.phi = phi
        self.h = phi * phi / (psi * xi)
        self.phi_tab, self.psi_tab, self.xi_tab = phi_tab, psi_tab, xi_tab

    def pump_point(self, t_turbine_Nm, w_turbine_radps, rho_d5_):
        """(w_pump, T_pump, phi) for T_t > 0; where T_t <= 0 returns w_pump = w_t, T_pump = 0."""
        return pump_point(np.asarray(t_turbine_Nm, dtype=float), np.asarray(w_turbine_radps, dtype=float), rho_d5_,
                          self.h, self.phi, self.phi_tab, self.psi_tab, self.xi_tab)


@jitable
def pump_point(t_turbine_Nm, w_turbine_radps, rho_d5_, h_tab, phi_grid, phi_tab, psi_tab, xi_tab):
    """:meth:`InverseTable.pump_point` on the table's arrays (``h_tab`` = h(phi_grid)); arrays in numpy,
    scalars in compiled kernels."""
    t_t = t_turbine_Nm
    w_t = w_turbine_radps
    pos = t_t > 0.0
    h_star = select(pos, rho_d5_ * w_t * w_t / select(pos, t_t, 1.0), np.inf)
    phi = interp(h_star, h_tab, phi_grid)  # beyond the table: phi_grid[-1], the largest ratio
    psi = interp(phi, phi_tab, psi_tab)
    xi = interp(phi, phi_tab, xi_tab)
    t_p = select(pos, t_t / psi, 0.0)
    w_p = select(pos, np.sqrt(t_p / (xi * rho_d5_)), w_t)
    # at tiny torques phi is clamped below 1; the coupling point w_p = w_t/phi is the limit
    w_p = select(pos, np.maximum(w_p, w_t), w_p)
    return w_p, t_p, select(pos, phi, 1.0)


_INVERSE_CACHE: dict = {}


def inverse_table(tc) -> InverseTable:
    """Cached :class:`InverseTable` for a :class:`rigenergy.parameters.vehicle.TorqueConverter`."""
    key = (tc.speed_ratio.tobytes(), tc.torque_ratio.tobytes(), tc.capacity_factor.tobytes())
    if key not in _INVERSE_CACHE:
        _INVERSE_CACHE[key] = InverseTable(tc.speed_ratio, tc.torque_ratio, tc.capacity_factor)
    return _INVERSE_CACHE[key]


@jitable
def lockup_engagement(j_pump_kgm2, w_pump, j_turbine_kgm2, w_turbine):
    """Instantaneous lockup: common speed and the energy lost, (2.35) in discrete form."""
    w = (j_pump_kgm2 * w_pump + j_turbine_kgm2 * w_turbine) / (j_pump_kgm2 + j_turbine_kgm2)
    e_before = 0.5 * (j_pump_kgm2 * w_pump**2 + j_turbine_kgm2 * w_turbine**2)
    e_after = 0.5 * (j_pump_kgm2 + j_turbine_kgm2) * w**2
    return w, e_before - e_after
