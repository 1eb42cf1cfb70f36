"""The compiled kernel of the transmission estimation (:mod:`rigenergy.study.estimation.transmission`):
the open-clutch pump speed, (J + J_rotor) dw/dt = T_motor - T_c - nu w - T_pump(w, w_turbine), as
100 ms means for a whole batch of parameter rows (J, T_c, nu).

Two integrators (``heun`` False / True):

- explicit Euler, each sample's mean the left sum of its substeps (the discrepancy stage's pump
  speed, 10 substeps; the estimation before issue 13's fix);
- Heun (explicit trapezoid), each sample's mean the trapezoid rule over its substeps: second order
  in the substep, so that 10 steps of 10 ms are about as close to the converged solution as 40
  (measured in docs/validation.md), where Euler's 20 steps of 5 ms moved nu by +5 % against 80.

The interval's start (``anchor_iter``): 0 puts the measured mean of the interval's first sample at
the start of that sample; a positive count solves (fixed-point iteration) for the start speed whose
*simulated mean* over the first sample is the measured mean. The measured mean is the speed in the
middle of the sample, so the first way lags half a sample: on a launch (dw/dt ~ 140 rad/s^2) the
start is 7 rad/s off, an error that decays over the converter's time constant and biases J and nu.
"""

from __future__ import annotations

import numba

from rigenergy.components import torque_converter as tcm
from rigenergy.numerics import jit

jit.register()  # the kernel below calls component functions compiled (numerics.jit)

# The helpers below are plain njit functions, not inline="always": numba's IR inlining copied
# _start (twice _sample, each n_sub _step, each up to three pump lookups) into the four rows of
# simulate, and the cold compile of the estimation took 34 s of CPU (measured 2026-12-18, empty
# NUMBA_CACHE_DIR, rigenergy estimate-transmission on tv-track-01: 36.0 s against 3.3 s now);
# LLVM still inlines what pays, the warm command is as fast (0.95 s CPU both) and every number
# of estimate.json is the same.


@numba.njit(cache=True)
def _substep(w, h_j, tc, nu, torque, w_t, xi_uniform, rho_d5):
    """One explicit-Euler substep of the pump speed (open converter, friction, inertia);
    ``h_j`` = substep / (J + J_rotor), divided once per parameter row, not per substep."""
    t_pump = tcm.pump_torque_uniform_Nm(w, w_t, xi_uniform, rho_d5)
    t_fric = tc + nu * w if w > 0.0 else 0.0
    w = w + h_j * (torque - t_fric - t_pump)
    if w < 0.0:
        w = 0.0
    return w


@numba.njit(cache=True)
def _step(w, h_j, tc, nu, torque, w_t, xi_uniform, rho_d5, heun):
    """One substep: explicit Euler, or Heun (Euler predictor, trapezoid corrector; the pump does not
    turn back, so both stages are floored at 0)."""
    if not heun:
        return _substep(w, h_j, tc, nu, torque, w_t, xi_uniform, rho_d5)
    d1 = torque - (tc + nu * w if w > 0.0 else 0.0) - tcm.pump_torque_uniform_Nm(w, w_t, xi_uniform, rho_d5)
    wp = w + h_j * d1
    if wp < 0.0:
        wp = 0.0
    d2 = torque - (tc + nu * wp if wp > 0.0 else 0.0) - tcm.pump_torque_uniform_Nm(wp, w_t, xi_uniform, rho_d5)
    w = w + 0.5 * h_j * (d1 + d2)
    return w if w > 0.0 else 0.0


@numba.njit(cache=True)
def _sample(w, h_j, tc, nu, torque, w_t, n_sub, xi_uniform, rho_d5, heun):
    """(speed at the sample's end, the sample's mean): left sum (Euler) or trapezoid (Heun)."""
    acc = 0.5 * w if heun else 0.0
    for _ in range(n_sub):
        if not heun:
            acc += w
        w = _step(w, h_j, tc, nu, torque, w_t, xi_uniform, rho_d5, heun)
        if heun:
            acc += w
    if heun:
        acc -= 0.5 * w
    return w, acc / n_sub


@numba.njit(cache=True)
def _start(m0, h_j, tc, nu, torque, w_t, n_sub, xi_uniform, rho_d5, heun, iterations):
    """The pump speed at the start of an interval's first sample: its measured mean ``m0``
    (``iterations`` 0), or the speed whose simulated mean over that sample is ``m0``: a first step
    w1 = m0 - (mean(m0) - m0), then secant steps (the mean is nearly linear in the start speed; it
    moves by (1 - e^-x)/x of it, x = sample / the converter's time constant), ``iterations``
    simulations of the sample in all."""
    x0 = m0
    _, mean = _sample(x0, h_j, tc, nu, torque, w_t, n_sub, xi_uniform, rho_d5, heun)
    f0 = mean - m0
    x1 = max(m0 - f0, 0.0)
    for _ in range(iterations - 1):
        if x1 == x0:
            break
        _, mean = _sample(x1, h_j, tc, nu, torque, w_t, n_sub, xi_uniform, rho_d5, heun)
        f1 = mean - m0
        if f1 == f0:
            break
        x2 = max(x1 - f1 * (x1 - x0) / (f1 - f0), 0.0)
        x0, f0, x1 = x1, f1, x2
    return x1 if iterations > 0 else m0


@numba.njit(parallel=True, cache=True)
def simulate(P, rotor_j, torque, w_t, w0, starts, lengths, n_sub, dt, xi_uniform, rho_d5, measured, out,
             heun, anchor_iter):
    """Pump speed as 100 ms means for every parameter row of P = (J, T_c, nu).

    ``measured`` empty: ``out`` (B, n_time) receives the simulated means. ``measured`` the motor
    speed (rad/s): ``out`` (B, 1) receives the sum of squared errors over the objective's samples
    (every open sample after an interval's first) -- the GA's and the maps' path: no (B, n_time)
    array is written and masked again.

    Four rows are integrated side by side in one thread (their substeps are independent chains,
    so the processor overlaps them); each row's arithmetic is the same as alone. The last group
    repeats its last row where fewer than four are left (the same numbers written twice).

    (Tried: torque and turbine speed as lines through each sample instead of held -- J moved from
    1.3657 to 1.3692 on tv-track-01, truth 1.35: the hold is not the cause of the bias.)"""
    h = dt / n_sub
    n_b = P.shape[0]
    sse = measured.shape[0] > 0
    for g in numba.prange((n_b + 3) // 4):
        b0 = 4 * g
        b1 = min(b0 + 1, n_b - 1)
        b2 = min(b0 + 2, n_b - 1)
        b3 = min(b0 + 3, n_b - 1)
        ha, hb = h / (P[b0, 0] + rotor_j), h / (P[b1, 0] + rotor_j)
        hc, hd = h / (P[b2, 0] + rotor_j), h / (P[b3, 0] + rotor_j)
        ca, cb, cc, cd = P[b0, 1], P[b1, 1], P[b2, 1], P[b3, 1]
        na, nb, nc, nd = P[b0, 2], P[b1, 2], P[b2, 2], P[b3, 2]
        ea = 0.0
        eb = 0.0
        ec = 0.0
        ed = 0.0
        for s in range(starts.shape[0]):
            k0 = starts[s]
            m0 = max(w0[s], 0.0)  # measured speeds can be slightly negative (noise): the pump does not turn back
            tq0 = torque[k0]
            wt0 = max(w_t[k0], 0.0)
            wa = _start(m0, ha, ca, na, tq0, wt0, n_sub, xi_uniform, rho_d5, heun, anchor_iter)
            wb = _start(m0, hb, cb, nb, tq0, wt0, n_sub, xi_uniform, rho_d5, heun, anchor_iter)
            wc = _start(m0, hc, cc, nc, tq0, wt0, n_sub, xi_uniform, rho_d5, heun, anchor_iter)
            wd = _start(m0, hd, cd, nd, tq0, wt0, n_sub, xi_uniform, rho_d5, heun, anchor_iter)
            for k in range(k0, k0 + lengths[s]):
                tq = torque[k]
                wt = max(w_t[k], 0.0)
                # the four rows' substeps interleaved (as _sample, which the start uses, row by row)
                acc_a = 0.5 * wa if heun else 0.0
                acc_b = 0.5 * wb if heun else 0.0
                acc_c = 0.5 * wc if heun else 0.0
                acc_d = 0.5 * wd if heun else 0.0
                for _ in range(n_sub):
                    if not heun:
                        acc_a += wa
                        acc_b += wb
                        acc_c += wc
                        acc_d += wd
                    wa = _step(wa, ha, ca, na, tq, wt, xi_uniform, rho_d5, heun)
                    wb = _step(wb, hb, cb, nb, tq, wt, xi_uniform, rho_d5, heun)
                    wc = _step(wc, hc, cc, nc, tq, wt, xi_uniform, rho_d5, heun)
                    wd = _step(wd, hd, cd, nd, tq, wt, xi_uniform, rho_d5, heun)
                    if heun:
                        acc_a += wa
                        acc_b += wb
                        acc_c += wc
                        acc_d += wd
                if heun:
                    acc_a -= 0.5 * wa
                    acc_b -= 0.5 * wb
                    acc_c -= 0.5 * wc
                    acc_d -= 0.5 * wd
                ma = acc_a / n_sub
                mb = acc_b / n_sub
                mc = acc_c / n_sub
                md = acc_d / n_sub
                if sse:
                    if k > k0:
                        m = measured[k]
                        ea += (ma - m) ** 2
                        eb += (mb - m) ** 2
                        ec += (mc - m) ** 2
                        ed += (md - m) ** 2
                else:
                    out[b0, k] = ma
                    out[b1, k] = mb
                    out[b2, k] = mc
                    out[b3, k] = md
        if sse:
            out[b0, 0] = ea
            out[b1, 0] = eb
            out[b2, 0] = ec
            out[b3, 0] = ed
