"""Transmission parameter estimation [thesis 3.3.2, 3.9.1, Table 4.1].

Unknowns: the motor-side transmission inertia J (kg m^2), the coulomb friction torque T_c (N m)
and the viscous friction coefficient nu (N m s/rad), all referred to the motor shaft (the torque
converter's pump side). J lumps everything that turns at motor speed while the lockup clutch is
open *except the motor rotor* (whose inertia is a motor datum, ``motor.rotor_inertia_kgm2``, added
to J in the model): the converter's pump, the lockup clutch's input half and the shaft.

Formulation (3.2)-(3.3), made identifiable: only the intervals where the lockup clutch is open
are used. There the pump speed is a free state,

    (J + J_rotor) dw/dt = T_motor - T_c - nu w - T_pump(w, w_turbine),

driven by the *measured* motor torque and the *measured* turbine speed (wheel speed x ratio,
3.3); the converter's pump torque comes from its data-sheet curves (2.32). The simulated pump
speed is compared with the measured motor speed. With the clutch closed the motor speed is fixed
by the wheels and carries no information on J, T_c or nu, which is why the thesis' formulation
(the whole drive) is weakly identifiable. In the open intervals the three parameters act
differently: J only during speed transients (launches, kick-downs), T_c as a constant and nu as a
speed-proportional shift of the converter's equilibrium, so a log with launches and kick-downs
over a range of pump speeds separates them (the objective's curvature -- the Gauss-Newton
Hessian -- gives each parameter's standard error and their correlation).

The model (:mod:`rigenergy.study.estimation.kernel`) is integrated with the settings' integrator
(Heun, 10 steps of 10 ms per 100 ms sample) and compared as 100 ms means, like the logger's
samples; each open interval starts where its simulated first-sample mean is the measured one, and
the last ``closing_samples`` (2) of every interval are left out (:func:`transmission_data`): the
fix of issue 13's nu bias, measured in docs/validation.md. The objective is the mean squared speed
error in (rad/s)^2 over the compared samples.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from rigenergy.units import KMH, RPM_TO_RADPS
from rigenergy.components import torque_converter as tcm
from rigenergy.components.driveline import topology
from rigenergy.errors import RigenergyError
from rigenergy.parameters.vehicle import Vehicle
from rigenergy.numerics.grid import local_minima_mask
from rigenergy.study.estimation.kernel import simulate as _simulate
from rigenergy.study.estimation.settings import (INTEGRATORS, PARAMETERS, EstimationSettings, GASettings,  # noqa: F401
                                                 SLSQPSettings)
from rigenergy.study.estimation.uncertainty import (interval_labels, lag1_autocorrelation,  # noqa: F401 (API)
                                                    model_error, speed_noise_radps)
from rigenergy.progress import progress


class EstimationError(RigenergyError):
    """The logs hold nothing to estimate from (no usable open-converter interval); names the logs."""


@dataclass(frozen=True)
class TransmissionData:
    """The open-converter intervals of one log, ready for the batched simulation."""

    log_id: str
    time_s: np.ndarray
    torque_Nm: np.ndarray
    turbine_radps: np.ndarray
    motor_radps: np.ndarray
    starts: np.ndarray
    lengths: np.ndarray
    dt_s: float

    @property
    def mask(self) -> np.ndarray:
        """Samples that enter the objective (every open sample after an interval's first)."""
        m = np.zeros(len(self.time_s), dtype=bool)
        for s, n in zip(self.starts, self.lengths):
            m[s + 1:s + n] = True
        return m

    @property
    def n_samples(self) -> int:
        return int(np.sum(self.lengths - 1))


def runs(mask: np.ndarray, min_length: int, breaks: np.ndarray | None = None, lo: int = 0, hi: int | None = None):
    """(starts, lengths) of the runs of True in ``mask[lo:hi]`` at least ``min_length`` long; a run
    also ends before an index where ``breaks`` is True."""
    hi = len(mask) if hi is None else hi
    starts, lengths = [], []
    i = lo
    while i < hi:
        if mask[i]:
            j = i + 1
            while j < hi and mask[j] and not (breaks is not None and breaks[j]):
                j += 1
            if j - i >= min_length:
                starts.append(i)
                lengths.append(j - i)
            i = j
        else:
            i += 1
    return np.asarray(starts, dtype=np.int64), np.asarray(lengths, dtype=np.int64)


def transmission_data(table, vehicle: Vehicle, log_id: str = "", min_samples: int = 5,
                      closing_samples: int = 0) -> TransmissionData:
    """Open-clutch intervals from a cleaned log table (uniform grid, ``segment`` column optional):
    the runs of open, usable samples, each without its last ``closing_samples`` (the estimation's
    2, :data:`EstimationSettings.closing_samples`), that keep at least ``min_samples``: the
    sample in which the clutch closes is a mix of the open pump speed and the turbine speed at an
    unknown instant (one unknown per sample, so it carries nothing on J, T_c, nu once that instant
    is free), and the ingest's grid can flag the closing one sample late (the clutch flag is held
    from the row at or before each grid time, the speed interpolated: a dropped row or a few ms of
    timestamp jitter at the closing leave an already locked speed under an open flag)."""
    t = table["time_s"].to_numpy(float)
    dt = float(np.median(np.diff(t)))
    lock = table["lockup_clutch"].to_numpy(float)
    ratio = float(topology(vehicle).ratio)
    w_turbine = turbine_radps(table, vehicle) * ratio
    cols = ["motor_torque_Nm", "motor_speed_rpm"]
    ok = np.all(np.isfinite(table[cols].to_numpy(float)), axis=1) & np.isfinite(lock) & np.isfinite(w_turbine)
    open_ = (lock < 0.5) & ok
    seg = table["segment"].to_numpy() if "segment" in table else np.zeros(len(t), dtype=int)
    brk = np.ones(len(t), dtype=bool)  # a new interval starts where the previous sample is not usable
    brk[1:] = ~open_[:-1] | (seg[1:] != seg[:-1]) | (np.diff(t) > 1.5 * dt)
    c = max(int(closing_samples), 0)
    starts, lengths = runs(open_, max(min_samples, 2) + c, brk)
    lengths = lengths - c
    return TransmissionData(log_id, t, table["motor_torque_Nm"].to_numpy(float), w_turbine,
                            table["motor_speed_rpm"].to_numpy(float) * RPM_TO_RADPS,
                            starts, lengths, dt)


def turbine_radps(table, vehicle: Vehicle) -> np.ndarray:
    """Wheel speed (rad/s) from the logged wheel speed, or, where that is missing (the column is
    optional), from the logged vehicle speed and the wheel radius."""
    n = len(table)
    wheel = table["wheel_speed_rpm"].to_numpy(float) * RPM_TO_RADPS if "wheel_speed_rpm" in table else np.full(n, np.nan)
    if "vehicle_speed_kmh" in table:
        from_v = table["vehicle_speed_kmh"].to_numpy(float) * KMH / float(vehicle.wheel_radius_m)
        wheel = np.where(np.isfinite(wheel), wheel, from_v)
    return wheel


#: Simulations of the first sample per interval and row for the matched start (a step, then secant
#: steps; the mean is nearly linear in the start speed, so the third leaves round-off).
MATCHED_START_ITERATIONS = 3


class TransmissionProblem:
    """Objective (3.2) over one or more logs; ``evaluate`` takes a whole population at once."""

    def __init__(self, data: list[TransmissionData], vehicle: Vehicle, substeps: int = 20,
                 integrator: str = "euler", matched_start: bool = False):
        """``integrator`` "euler" (left-sum sample means) or "heun" (trapezoid means), ``substeps``
        per sample; ``matched_start``: each interval starts where its simulated first-sample mean
        is the measured one (:mod:`rigenergy.study.estimation.kernel`). The defaults are the
        discrepancy stage's pump speed; the estimation passes its settings (:meth:`for_settings`)."""
        if integrator not in INTEGRATORS:
            raise EstimationError(f"unknown integrator {integrator!r}; allowed: {', '.join(INTEGRATORS)}")
        tc = vehicle.driveline.torque_converter
        if tc is None:
            raise EstimationError("transmission estimation needs a torque converter (configuration 'central')")
        self.data = data
        self.rotor_j = float(vehicle.motor.rotor_inertia_kgm2)
        self.xi_uniform = tcm.uniform_capacity_table(tc.speed_ratio, tc.capacity_factor)
        self.rho_d5 = float(tcm.rho_d5(tc.fluid_density_kgm3, tc.pump_diameter_m))
        self.substeps = substeps
        self.heun = integrator == "heun"
        self.anchor_iterations = MATCHED_START_ITERATIONS if matched_start else 0
        self.evaluations = 0
        self.n_samples = sum(d.n_samples for d in data)
        if self.n_samples == 0:
            names = ", ".join(d.log_id or "<log>" for d in data)
            raise EstimationError(f"log {names}: no open-converter interval of at least 2 usable samples (lockup "
                                  "clutch open, motor torque, motor and wheel or vehicle speed logged); nothing to "
                                  "estimate the transmission from")

    @classmethod
    def for_settings(cls, data: list[TransmissionData], vehicle: Vehicle,
                     settings: EstimationSettings) -> "TransmissionProblem":
        """The estimation's problem: integrator, substeps and start from ``settings``."""
        return cls(data, vehicle, settings.substeps, settings.integrator, settings.matched_start)

    def _run(self, d: TransmissionData, P, measured) -> np.ndarray:
        out = np.zeros((P.shape[0], 1 if measured.size else len(d.time_s)))
        _simulate(P, self.rotor_j, d.torque_Nm, d.turbine_radps, d.motor_radps[d.starts], d.starts, d.lengths,
                  self.substeps, d.dt_s, self.xi_uniform, self.rho_d5, measured, out, self.heun,
                  self.anchor_iterations)
        return out

    def simulate(self, P) -> list[np.ndarray]:
        """Per log, (B, n_time) simulated 100 ms means of the pump speed (rad/s; 0 outside the intervals)."""
        P = np.atleast_2d(np.asarray(P, dtype=float))
        return [self._run(d, P, np.empty(0)) for d in self.data]

    def residuals(self, P) -> np.ndarray:
        """(B, n_samples) simulated minus measured speed, rad/s, over the objective's samples."""
        parts = []
        for sim, d in zip(self.simulate(P), self.data):
            m = d.mask
            parts.append(sim[:, m] - d.motor_radps[m])
        return np.concatenate(parts, axis=1)

    def evaluate(self, P) -> np.ndarray:
        """The objective (mean squared speed error, (rad/s)^2) of every row of P, summed in the kernel."""
        P = np.atleast_2d(np.asarray(P, dtype=float))
        self.evaluations += P.shape[0]
        sse = sum(self._run(d, P, d.motor_radps)[:, 0] for d in self.data)
        return sse / self.n_samples


# ----------------------------------------------------------------------------- optimisers

def _normalise(x, bounds):
    lo, hi = np.array(bounds).T
    return (np.asarray(x, dtype=float) - lo) / (hi - lo)


def _denormalise(u, bounds):
    lo, hi = np.array(bounds).T
    return lo + np.asarray(u, dtype=float) * (hi - lo)


def fit_ga(problem: TransmissionProblem, bounds, ga: GASettings) -> dict:
    """pymoo's GA; the whole population is one batched simulation per generation."""
    # pymoo and scipy.optimize take longer to import than this module: imported by the optimisers
    # only, so that the discrepancy stage (TransmissionProblem, no optimiser) does not pay for them
    from pymoo.algorithms.soo.nonconvex.ga import GA
    from pymoo.core.callback import Callback
    from pymoo.core.problem import Problem
    from pymoo.operators.crossover.sbx import SBX
    from pymoo.operators.mutation.pm import PM
    from pymoo.optimize import minimize

    lo, hi = np.array(bounds).T

    class _P(Problem):
        def __init__(self):
            super().__init__(n_var=3, n_obj=1, xl=lo, xu=hi)

        def _evaluate(self, x, out, *args, **kwargs):
            out["F"] = problem.evaluate(x)[:, None]

    history = []
    bar = progress(total=ga.n_gen, desc="GA generations", unit="gen")

    class _History(Callback):
        def notify(self, algorithm):
            opt = algorithm.opt[0]
            history.append({"iteration": int(algorithm.n_gen), "objective": float(opt.F[0]),
                            "params": [float(v) for v in opt.X], "evaluations": int(algorithm.evaluator.n_eval)})
            bar.update()

    start_evals = problem.evaluations
    t0 = time.perf_counter()
    algo = GA(pop_size=ga.pop_size, crossover=SBX(prob=ga.crossover_prob, eta=ga.crossover_eta),
              mutation=PM(eta=ga.mutation_eta), eliminate_duplicates=True)
    with bar:
        res = minimize(_P(), algo, ("n_gen", ga.n_gen), seed=ga.seed, callback=_History(), verbose=False)
    return {"method": "GA", "start": None, "params": [float(v) for v in res.X], "objective": float(res.F[0]),
            "evaluations": problem.evaluations - start_evals, "wall_time_s": time.perf_counter() - t0,
            "history": history, "settings": ga.__dict__}


def fit_slsqp(problem: TransmissionProblem, bounds, x0, sl: SLSQPSettings, method: str = "SLSQP") -> dict:
    """scipy SLSQP in bound-normalised coordinates, gradients by batched finite differences."""
    from scipy.optimize import minimize  # slow to import: see fit_ga

    start_evals = problem.evaluations
    t0 = time.perf_counter()
    history = []
    h = sl.step

    last = {}

    def f(u):
        key = tuple(np.asarray(u, dtype=float))
        if key not in last:  # the callback asks again for the accepted point: no second simulation
            last.clear()
            last[key] = float(problem.evaluate(_denormalise(u, bounds))[0])
        return last[key]

    def grad(u):
        # central differences for all three parameters in ONE batched simulation (6 rows)
        u = np.asarray(u, dtype=float)
        pts = np.repeat(u[None, :], 6, axis=0)
        for i in range(3):
            pts[2 * i, i] += h
            pts[2 * i + 1, i] -= h
        vals = problem.evaluate(_denormalise(pts, bounds))
        return (vals[0::2] - vals[1::2]) / (2 * h)

    bar = progress(total=sl.maxiter, desc=f"{method} iterations", unit="it")

    def callback(u):
        history.append({"iteration": len(history) + 1, "objective": f(u),
                        "params": [float(v) for v in _denormalise(u, bounds)],
                        "evaluations": problem.evaluations - start_evals})
        bar.update()

    u0 = np.clip(_normalise(x0, bounds), 0.0, 1.0)
    history.append({"iteration": 0, "objective": f(u0), "params": [float(v) for v in _denormalise(u0, bounds)],
                    "evaluations": problem.evaluations - start_evals})
    with bar:
        res = minimize(f, u0, jac=grad, method=method, bounds=[(0.0, 1.0)] * 3,
                       options={"maxiter": sl.maxiter, "ftol": sl.ftol}, callback=callback)
    x = _denormalise(res.x, bounds)
    return {"method": method, "start": [float(v) for v in x0], "params": [float(v) for v in x],
            "objective": float(res.fun), "evaluations": problem.evaluations - start_evals,
            "wall_time_s": time.perf_counter() - t0, "history": history, "message": str(res.message),
            "success": bool(res.success), "iterations": int(res.nit)}


def fit_hybrid(problem: TransmissionProblem, bounds, ga: GASettings, sl: SLSQPSettings) -> dict:
    """The thesis' proposal: a GA with a small budget, then SLSQP from its best point."""
    t0 = time.perf_counter()
    g = fit_ga(problem, bounds, ga)
    s = fit_slsqp(problem, bounds, g["params"], sl)
    offset = g["history"][-1]["evaluations"] if g["history"] else 0
    hist = g["history"] + [dict(h, iteration=len(g["history"]) + h["iteration"], evaluations=offset + h["evaluations"])
                           for h in s["history"][1:]]
    return {"method": "GA+SLSQP", "start": None, "params": s["params"], "objective": s["objective"],
            "evaluations": g["evaluations"] + s["evaluations"], "wall_time_s": time.perf_counter() - t0,
            "history": hist, "ga_part": {k: g[k] for k in ("params", "objective", "evaluations")},
            "settings": {"ga": ga.__dict__}}


# ----------------------------------------------------------------------------- uncertainty

def uncertainty(problem: TransmissionProblem, theta, rel_step: float = 1e-3) -> dict:
    """Standard errors and correlation from the Gauss-Newton Hessian of the least-squares objective.

    The residuals of a grey-box model are autocorrelated, so the noise variance is scaled by the
    effective sample size N (1 - rho) / (1 + rho) with rho the lag-1 autocorrelation (AR(1)).
    """
    theta = np.asarray(theta, dtype=float)
    steps = np.maximum(np.abs(theta) * rel_step, np.array([1e-4, 1e-3, 1e-5]))
    pts = np.repeat(theta[None, :], 7, axis=0)
    for i in range(3):
        pts[1 + 2 * i, i] += steps[i]
        pts[2 + 2 * i, i] -= steps[i]
    r = problem.residuals(pts)
    jac = np.stack([(r[1 + 2 * i] - r[2 + 2 * i]) / (2 * steps[i]) for i in range(3)], axis=1)  # (N, 3)
    r0 = r[0]
    n = r0.size
    rho = lag1_autocorrelation(r0)
    n_eff = max(n * (1 - rho) / (1 + rho), 4.0)
    sigma2 = float(np.dot(r0, r0) / max(n - 3, 1))
    jtj = jac.T @ jac
    # a parameter the log does not move (no transient, no open interval at speed) has no curvature:
    # its standard error is infinite, reported as None, instead of a singular-matrix crash
    ok = np.diag(jtj) > 1e-12 * max(float(np.max(np.diag(jtj))), 1e-300)
    cov = np.full((3, 3), np.nan)
    if ok.any():
        sub = np.linalg.pinv(jtj[np.ix_(ok, ok)])
        cov[np.ix_(ok, ok)] = sub * sigma2 * (n / n_eff)
    std = np.sqrt(np.abs(np.diag(cov)))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    std = [float(s) if np.isfinite(s) else None for s in std]
    corr = [[float(c) if np.isfinite(c) else None for c in row] for row in corr]
    return {"std": std, "correlation": corr,
            "residual_rms_radps": float(np.sqrt(np.mean(r0 * r0))), "lag1_autocorrelation": rho,
            "n_samples": int(n), "n_effective": float(n_eff), "_jacobian": jac, "_residuals": r0}


def interval_jackknife(data: list[TransmissionData], vehicle: Vehicle, theta, settings: "EstimationSettings") -> dict | None:
    """Model error in the uncertainty: the open-clutch intervals of all fit logs, in time order, in
    ``settings.jackknife_groups`` contiguous groups; each group left out in turn and the rest refitted
    (SLSQP from ``theta``). The jackknife spread sqrt((K-1)/K sum (theta_k - mean)^2) covers what
    changes between launches, kick-downs and logs -- the model's error varies with the operating
    point -- which the Gauss-Newton errors (noise only) do not. None with fewer than 3 intervals."""
    k = int(settings.jackknife_groups)
    items = [(di, i) for di, d in enumerate(data) for i in range(len(d.starts))]
    if k < 2 or len(items) < 3:
        return None
    k = min(k, len(items))
    groups = np.array_split(np.arange(len(items)), k)
    fits = []
    sl = replace(settings.slsqp, maxiter=min(settings.slsqp.maxiter, 40))
    for g in groups:
        drop = {items[i] for i in g}
        sub = []
        for di, d in enumerate(data):
            keep = [i for i in range(len(d.starts)) if (di, i) not in drop]
            if keep:
                sub.append(replace(d, starts=d.starts[keep], lengths=d.lengths[keep]))
        try:
            prob = TransmissionProblem.for_settings(sub, vehicle, settings)
        except EstimationError:
            continue
        fits.append(fit_slsqp(prob, settings.bounds, theta, sl)["params"])
    if len(fits) < 2:
        return None
    f = np.array(fits)
    n = len(f)
    std = np.sqrt((n - 1) / n * np.sum((f - f.mean(axis=0)) ** 2, axis=0))
    return {"groups": n, "std": [float(v) for v in std], "estimates": f.tolist()}


def objective_map(problem: TransmissionProblem, theta, bounds, pair=(0, 1), n: int = 31, span: float = 0.5) -> dict:
    """The objective over two parameters (others at ``theta``), +-span relative around theta, one batch.

    Evidence for the local-minimum question: one basin or several.
    """
    theta = np.asarray(theta, dtype=float)
    i, j = pair
    lo, hi = np.array(bounds).T
    gi = np.clip(np.linspace(theta[i] * (1 - span), theta[i] * (1 + span), n), lo[i], hi[i])
    gj = np.clip(np.linspace(theta[j] * (1 - span), theta[j] * (1 + span), n), lo[j], hi[j])
    GI, GJ = np.meshgrid(gi, gj, indexing="ij")
    P = np.repeat(theta[None, :], n * n, axis=0)
    P[:, i] = GI.ravel()
    P[:, j] = GJ.ravel()
    f = problem.evaluate(P).reshape(n, n)
    return {"pair": [PARAMETERS[i], PARAMETERS[j]], "x": gi.tolist(), "y": gj.tolist(), "objective": f.tolist()}


def count_local_minima(grid, rel_tol: float = 1e-6) -> int:
    """Local minima of a 2-D grid (8-neighbourhood, boundaries included) that are lower than every
    neighbour by more than ``rel_tol`` of their value: round-off ripples along a flat valley
    floor are not counted as separate minima."""
    f = np.asarray(grid, dtype=float)
    return max(int(local_minima_mask(f, rel_tol).sum()), 1) if np.isfinite(f).any() else 0


def separate_minima(grid, rel_gap: float = 0.01) -> int:
    """Local minima (as :func:`count_local_minima`) whose objective lies more than ``rel_gap`` above
    the grid's lowest value: minima of another basin, not ripples on one valley floor."""
    f = np.asarray(grid, dtype=float)
    is_min = local_minima_mask(f)
    interior = np.zeros_like(is_min)
    interior[1:-1, 1:-1] = True  # a minimum on the map's edge is where the valley leaves the map
    return int(np.sum(is_min & interior & (f > np.nanmin(f) * (1 + rel_gap))))


# ----------------------------------------------------------------------------- the study

#: The parameter pairs of the objective maps around the estimate: (J, T_c) and (T_c, nu).
MAP_PAIRS = ((0, 1), (1, 2))
#: The basin test restarts from at most this many grid minima of a map (the lowest).
MAX_BASIN_STARTS = 6


def _basins(mp: dict, problem: TransmissionProblem, theta, bounds, pair) -> None:
    """A map's grid minima and the basin test from them (restarts of a local search in the map's two
    parameters): ``other_basins`` counts only minima a restart converges to away from the optimum
    and higher, not grid points along a flat valley (``grid_local_minima``, ``grid_other_minima``)."""
    from rigenergy.study.estimation.basins import basin_test, grid_minima  # scipy.optimize: slow to import

    mp["grid_local_minima"] = count_local_minima(mp["objective"])
    mp["grid_other_minima"] = separate_minima(mp["objective"])
    x, y, f = mp["x"], mp["y"], np.asarray(mp["objective"], dtype=float)
    cells = sorted(grid_minima(mp), key=lambda xy: f[x.index(xy[0]), y.index(xy[1])])[:MAX_BASIN_STARTS]
    mp["basins"] = basin_test(problem.evaluate, theta, bounds, pair, cells)
    mp["local_minima"] = len(cells)
    mp["other_basins"] = mp["basins"]["other_basins"]


def _row(run: dict) -> dict:
    return {k: run[k] for k in ("method", "start", "params", "objective", "evaluations", "wall_time_s")}


def estimate_transmission(fit: list[TransmissionData], vehicle: Vehicle, settings: EstimationSettings,
                          validate: list[TransmissionData] = (), methods: tuple | None = None,
                          maps: bool = True) -> dict:
    """The Table 4.1 comparison on the ``fit`` logs, the chosen estimate with uncertainties, the
    objective map, and validation on other logs. Wall times are in the runs (not deterministic).
    ``methods``: those of :data:`METHODS` to compare (default ``settings.methods``). ``maps``: the
    objective maps and their basin test (``maps`` of the report, [] without; about a third of the
    time of a GA+SLSQP estimate: the command ``estimate-transmission``, which writes no map, skips them)."""
    methods = settings.methods if methods is None else methods
    problem = TransmissionProblem.for_settings(list(fit), vehicle, settings)
    nominal = [float(vehicle.driveline.transmission.inertia_kgm2), float(vehicle.driveline.transmission.coulomb_friction_Nm),
               float(vehicle.driveline.transmission.viscous_friction_Nms)]
    runs = []
    if "ga" in methods:
        runs.append(fit_ga(problem, settings.bounds, settings.ga))
    if "slsqp" in methods:
        for x0 in settings.slsqp.starts:
            runs.append(fit_slsqp(problem, settings.bounds, x0, settings.slsqp))
    if "hybrid" in methods:
        runs.append(fit_hybrid(problem, settings.bounds, settings.hybrid_ga, settings.slsqp))
    best = min(runs, key=lambda r: r["objective"])
    # polish the best with SLSQP (it is already a local optimum for SLSQP and hybrid runs)
    theta = np.array(best["params"])
    unc = uncertainty(problem, theta)
    jac, res = unc.pop("_jacobian"), unc.pop("_residuals")
    unc["std_hessian"] = list(unc["std"])
    # lack of fit: the residual's RMS over the measured speed's white-noise level (robust second
    # differences); a model that fits to the noise has 1, a structural misfit more
    noise = float(np.median([speed_noise_radps(d) for d in fit]))
    lof = max(unc["residual_rms_radps"] / noise, 1.0) if noise > 0 else 1.0
    unc["speed_noise_radps"] = noise
    unc["lack_of_fit_factor"] = lof
    unc.update(model_error(jac, res, interval_labels(fit), unc["std_hessian"], lof, settings.jackknife_groups))
    unc["jackknife"] = interval_jackknife(list(fit), vehicle, theta, settings) if settings.jackknife_refits else None
    # the reported error: the method settings.model_error picks (docs/validation.md, measured by
    # the coverage evaluation), as std = 95 % half-width / 1.96 so that est +- 1.96 std is the interval
    unc["model_error"] = settings.model_error
    unc["std"] = [None if h is None else h / 1.96 for h in unc["half_width_95"][settings.model_error]]
    f_nominal = float(problem.evaluate(np.array([nominal]))[0])
    pairs = MAP_PAIRS if maps else ()
    maps = [objective_map(problem, theta, settings.bounds, pair, settings.map_points) for pair in pairs]
    for mp, pair in zip(maps, pairs):
        _basins(mp, problem, theta, settings.bounds, pair)
    validation = []
    for d in validate:
        vp = TransmissionProblem.for_settings([d], vehicle, settings)
        f_est, f_nom = vp.evaluate(np.array([theta, nominal]))
        validation.append({"log": d.log_id, "objective_estimate": float(f_est), "objective_nominal": float(f_nom),
                           "rms_rpm_estimate": float(np.sqrt(f_est) / RPM_TO_RADPS), "rms_rpm_nominal": float(np.sqrt(f_nom) / RPM_TO_RADPS),
                           "n_samples": d.n_samples})
    return {
        "fit_logs": [d.log_id for d in fit], "n_samples": problem.n_samples,
        "parameters": list(PARAMETERS), "bounds": [list(b) for b in settings.bounds],
        "estimate": dict(zip(PARAMETERS, [float(v) for v in theta])),
        "std": dict(zip(PARAMETERS, unc["std"])), "correlation": unc["correlation"],
        "uncertainty": unc, "best_method": best["method"], "objective": float(best["objective"]),
        "objective_nominal": f_nominal, "nominal": dict(zip(PARAMETERS, nominal)),
        "rms_rpm": float(np.sqrt(best["objective"]) / RPM_TO_RADPS), "rms_rpm_nominal": float(np.sqrt(f_nominal) / RPM_TO_RADPS),
        "runs": runs, "table": [_row(r) for r in runs], "maps": maps, "validation": validation,
        "referred_to": "motor shaft (torque-converter pump side); J excludes the motor rotor "
                       f"({problem.rotor_j} kg m^2, added in the model)",
    }
