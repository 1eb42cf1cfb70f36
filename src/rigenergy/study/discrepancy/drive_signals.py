"""The drive-side signal models of the discrepancy workflow (:mod:`rigenergy.study.discrepancy.signals`
prepares the logs and assembles the predictions): the closed-clutch motor torque from the batched
quasi-static model over the measured speed and the logged grade (with the grade sensor's scale and
bias, the frictions, the idle losses and the BMS's current limits), the engaged-lockup motor speed
and the open-clutch pump speed (:class:`~rigenergy.study.estimation.transmission.TransmissionProblem`).
Every function takes a prepared log (``signals.LogInputs``), the effect magnitudes (id -> scalar or
(B,) array) and the batch size ``nb``."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from rigenergy.components import battery as bat
from rigenergy.components.driveline import topology
from rigenergy.parameters.effects import IDLE_LOSS_REFERENCE_RADPS
from rigenergy.parameters.vehicle import batched, get_value, with_values
from rigenergy.simulation.qss import simulate_qss
from rigenergy.study.discrepancy.settings import IDLE_EXPONENT_KEY
from rigenergy.study.estimation.transmission import TransmissionProblem
from rigenergy.units import KMH

# ``log`` below is a prepared log, signals.LogInputs (not imported: signals imports this module)

#: The lowest interval speed (m/s, 1 km/h) at which the torque signal compares a closed-clutch
#: interval: the log's clutch state says where the lockup is closed, not the model's engage speed
#: (a machine may keep it closed down to 2-2.5 km/h; the variant rig opens it below 2 km/h, the own
#: rig below 2.5). The QSS behind the torque signal is therefore run with its lockup closed from
#: this speed on (:func:`qss_vehicle`).
TORQUE_MIN_SPEED_MPS = 1.0 / 3.6

TORQUE_PARAMS = {"coulomb_friction": "driveline.transmission.coulomb_friction_Nm",
                 "viscous_friction": "driveline.transmission.viscous_friction_Nms",
                 "gearbox_idle_loss": "driveline.gearbox.idle_loss_W_per_radps"}


def grade_rows(values: dict, nb: int) -> tuple[np.ndarray, np.ndarray]:
    """(scale, bias) of the grade sensor per row: logged = true (1 + scale) + bias (bias in %-points)."""
    g_err = np.broadcast_to(np.asarray(values.get("grade_error", 0.0), float).ravel(), (nb,))
    g_bias = np.broadcast_to(np.asarray(values.get("grade_bias", 0.0), float).ravel(), (nb,))
    return g_err, g_bias


def true_grade(log, scale: float, bias_pct: float) -> np.ndarray:
    """The true grade (rise/run) behind the logged one for a grade sensor's scale and bias."""
    return (log.grade - bias_pct / 100.0) / (1.0 + scale)


def _idle_loss_power_torque(log, values: dict, nb: int) -> np.ndarray | float:
    """Motor torque (B, T - 1) of ``gearbox_idle_loss_power`` beyond the model: with the clutch
    closed the gearbox input turns with the motor, so the loss P0 = m w_ref (w / w_ref)^k at the input
    adds P0 / w = m (w / w_ref)^(k - 1) to the motor torque (exactly what the backward model adds
    for a loss at the first stage's input; the torque residual uses closed-clutch samples only)."""
    m = np.asarray(values.get("gearbox_idle_loss_power", 0.0), float).ravel()
    if not np.any(m):
        return 0.0
    k = np.broadcast_to(np.asarray(values.get(IDLE_EXPONENT_KEY, 2.0), float).ravel(), (nb,))
    w_in = 0.5 * (log.speed[1:] + log.speed[:-1]) / float(log.vehicle.wheel_radius_m) * topology(log.vehicle).ratio
    x = np.maximum(w_in, 0.0)[None, :] / IDLE_LOSS_REFERENCE_RADPS
    return np.broadcast_to(m, (nb,))[:, None] * np.where(x > 0.0, x ** (k[:, None] - 1.0), 0.0)


def torque_signal(log, values: dict, nb: int) -> np.ndarray:
    """Quasi-static motor torque (B, T - 1) over the smoothed measured speed and the logged grade."""
    base = {k: x for k, x in values.items() if k not in ("gearbox_idle_loss_power", IDLE_EXPONENT_KEY)}
    return _qss_torque(log, base, nb) + _idle_loss_power_torque(log, values, nb)


def qss_vehicle(vehicle):
    """``vehicle`` as the torque signal's QSS sees it: its lockup clutch closed at and above
    :data:`TORQUE_MIN_SPEED_MPS` (the signal's mask takes the clutch state from the log; the model's
    engage speed is a control threshold, not where the clutch of a logged machine is closed)."""
    tc = vehicle.driveline.torque_converter
    if tc is None or tc.engage_speed_kmh * KMH <= TORQUE_MIN_SPEED_MPS:
        return vehicle
    low = TORQUE_MIN_SPEED_MPS / KMH
    return with_values(vehicle, {"driveline.torque_converter.engage_speed_kmh": low,
                                 "driveline.torque_converter.disengage_speed_kmh": min(tc.disengage_speed_kmh, low)})


def _qss_torque(log, values: dict, nb: int) -> np.ndarray:
    """:func:`torque_signal` without ``gearbox_idle_loss_power`` (the batched QSS)."""
    if nb > 1 and all(np.all(np.ravel(x) == np.ravel(x)[0]) for x in values.values()):
        # nothing varies between the rows (another candidate's grid): one row, broadcast
        one = {k: float(np.ravel(x)[0]) for k, x in values.items()}
        return np.broadcast_to(_qss_torque(log, one, 1), (nb, len(log.t) - 1))
    v = qss_vehicle(log.vehicle)
    over = {}
    for eid, name in TORQUE_PARAMS.items():
        if eid in values:
            over[name] = float(get_value(v, name)) + np.broadcast_to(np.asarray(values[eid], float).ravel(), (nb,))
    g_err, g_bias = grade_rows(values, nb)
    veh = v
    if over:
        veh, _ = batched(v, {k: np.asarray(x, float) for k, x in over.items()})
    temp, soc0 = _qss_temperature(log), float(log.soc_bms[0])
    for gid, g in (("grade_error", g_err), ("grade_bias", g_bias)):
        if np.all(g == g[0]):
            continue
        # the grade is a cycle input: simulate a few nodes of the one varying grade parameter,
        # interpolate per sample (the others are fixed in a candidate's fit)
        nodes = np.unique(np.round(np.linspace(g.min(), g.max(), min(7, nb)), 12))
        if len(nodes) < nb:
            fixed = {k: float(np.ravel(x)[0]) for k, x in values.items()}  # only the grade varies
            tq_nodes = np.vstack([_qss_torque(log, {**fixed, gid: float(x)}, 1)[0] for x in nodes])
            idx = np.clip(np.searchsorted(nodes, g) - 1, 0, len(nodes) - 2)
            w = (g - nodes[idx]) / (nodes[idx + 1] - nodes[idx])
            return (1.0 - w)[:, None] * tq_nodes[idx] + w[:, None] * tq_nodes[idx + 1]
        break
    if np.all(g_err == g_err[0]) and np.all(g_bias == g_bias[0]):
        cyc = replace(log.cycle, grade=true_grade(log, float(g_err[0]), float(g_bias[0])))
        r = simulate_qss(veh, cyc, battery_temperature_C=temp, soc0_pct=soc0)
        tq = np.broadcast_to(r.series["motor_torque_Nm"], (nb, len(log.t) - 1))
        return np.asarray(tq)
    rows = []
    for k in range(nb):
        vk = veh if not over else with_values(v, {n_: float(np.asarray(x)[k]) for n_, x in over.items()})
        cyc = replace(log.cycle, grade=true_grade(log, float(g_err[k]), float(g_bias[k])))
        rows.append(simulate_qss(vk, cyc, battery_temperature_C=temp, soc0_pct=soc0).series["motor_torque_Nm"])
    return np.vstack(rows)


def _qss_temperature(log):
    """The battery temperature the torque's QSS runs at: the log's mean, or the measured series (per
    interval) where the BMS's current limits (``battery.bms_limits``) change over the log's
    temperature range -- the temperature reaches the torque only through those limits (measured on
    the variant's -8 degC drive: with the mean, the descents' torque residual ran from +2.4 to
    -3.7 N m as the pack warmed by 0.7 K, a charge limit of 6-8 A)."""
    b = log.vehicle.battery
    if b.bms_temperature_C is not None:
        lo, hi = float(np.min(log.temp)), float(np.max(log.temp))
        f = bat.bms_current_factors(b, None, np.array([lo, hi]))
        if abs(f[0][1] - f[0][0]) > 1e-6 or abs(f[1][1] - f[1][0]) > 1e-6:
            return np.ascontiguousarray(log.temp[:-1])
    return float(np.mean(log.temp))


def lockup_speed_signal(log, values: dict, nb: int) -> np.ndarray:
    """Motor speed (B, T - 1) at the start of the closed-clutch intervals: the turbine (gearbox input)
    speed from the measured vehicle and wheel speeds (not smoothed: their noise stays white and is
    part of the noise level), times 1 + ``lockup_slip`` (an engaged clutch that slips)."""
    slip = np.broadcast_to(np.asarray(values.get("lockup_slip", 0.0), float).ravel(), (nb,))
    w_t = log.speed_raw[:-1] / float(log.vehicle.wheel_radius_m) * topology(log.vehicle).ratio
    return (1.0 + slip)[:, None] * w_t[None, :]


def speed_signal(log, values: dict, nb: int) -> np.ndarray:
    """Motor (pump) speed (B, T) simulated on the open-clutch intervals."""
    tr = log.vehicle.driveline.transmission
    P = np.empty((nb, 3))
    P[:, 0] = float(tr.inertia_kgm2)
    P[:, 1] = float(tr.coulomb_friction_Nm) + np.broadcast_to(np.asarray(values.get("coulomb_friction", 0.0)).ravel(), (nb,))
    P[:, 2] = float(tr.viscous_friction_Nms) + np.broadcast_to(np.asarray(values.get("viscous_friction", 0.0)).ravel(), (nb,))
    slip = np.broadcast_to(np.asarray(values.get("torque_converter_slip", 0.0), float).ravel(), (nb,))
    prob = TransmissionProblem([log.trans], log.vehicle, substeps=10)
    if np.all(slip == slip[0]):
        prob.rho_d5 = prob.rho_d5 * (1.0 - float(slip[0]))
        return prob.simulate(P)[0]
    base = prob.rho_d5
    out = np.empty((nb, len(log.t)))
    for k in range(nb):
        prob.rho_d5 = base * (1.0 - float(slip[k]))
        out[k] = prob.simulate(P[k:k + 1])[0][0]
    return out
