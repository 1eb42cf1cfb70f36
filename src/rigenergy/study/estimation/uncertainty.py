"""Model error in the transmission estimate's uncertainty (issue 13): pure numpy on the residuals
r (N,) and their Jacobian (N, 3) at the estimate, with every objective sample labelled by the
open-clutch interval it belongs to.

The Gauss-Newton errors (:func:`rigenergy.study.estimation.transmission.uncertainty`) count only
the noise. A grey-box model's error is structured: it changes from one launch or kick-down to the
next (the operating point moves along the converter's curves). The open-clutch intervals are
therefore the natural blocks of the data -- independent enough (separated by closed-clutch
driving) and each long enough to hold its own autocorrelated stretch of model error:

- :func:`cluster_sandwich`: the cluster-robust ("sandwich") covariance
  A^-1 (sum_k g_k g_k^T) A^-1 K/(K-1) with A = J^T J and g_k = J_k^T r_k of interval k; it is what
  a block bootstrap that resamples whole intervals gives in the linear limit, without the
  resampling noise or its refits.
- :func:`linear_jackknife`: the delete-one-group jackknife of the estimate, each refit replaced by
  its Gauss-Newton step from the estimate, (A - A_k)^-1 (g - g_k) (the objective is quadratic
  near the optimum: measured against SLSQP refits in docs/validation.md).

Both have K - 1 degrees of freedom (K intervals or groups): the 95 % half-width uses Student's t
quantile, not 1.96 (:func:`t95`).
"""

from __future__ import annotations

import numpy as np

#: Student's t 97.5 % quantiles for 1..30 degrees of freedom (two-sided 95 %); 1.96 beyond.
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
         2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
         2.052, 2.048, 2.045, 2.042)


def t95(dof: float) -> float:
    """Two-sided 95 % quantile of Student's t with ``dof`` degrees of freedom (table; 1.96 above 30)."""
    d = int(np.floor(dof))
    if d < 1:
        return float("inf")
    return _T975[d - 1] if d <= len(_T975) else 1.96


def lag1_autocorrelation(r: np.ndarray) -> float:
    r = r - r.mean()
    den = float(np.dot(r, r))
    return float(np.dot(r[:-1], r[1:]) / den) if den > 0 else 0.0


def speed_noise_radps(d) -> float:
    """White-noise level of the measured motor speed in the open intervals of a
    :class:`~rigenergy.study.estimation.transmission.TransmissionData`: the MAD of its second
    differences / sqrt(6) (a smooth speed has small second differences; white noise has 6 sigma^2)."""
    parts = [np.diff(d.motor_radps[s:s + n], 2) for s, n in zip(d.starts, d.lengths) if n > 3]
    if not parts:
        return 0.0
    x = np.concatenate(parts)
    x = x[np.isfinite(x)]
    return float(1.4826 * np.median(np.abs(x - np.median(x))) / np.sqrt(6.0)) if x.size else 0.0


def interval_labels(data) -> np.ndarray:
    """(N,) the running interval index of every objective sample, in the order of
    ``TransmissionProblem.residuals`` (logs in order, each interval's samples after its first)."""
    lengths = np.concatenate([np.asarray(d.lengths, dtype=np.int64) - 1 for d in data])
    return np.repeat(np.arange(len(lengths)), lengths)


def _usable(a: np.ndarray) -> np.ndarray:
    d = np.diag(a)
    return d > 1e-12 * max(float(np.max(d)), 1e-300)


def cluster_sandwich(jac: np.ndarray, r: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(3,) standard errors from the cluster-robust covariance over the labelled blocks (NaN for a
    parameter the data do not move, or with fewer than 2 blocks)."""
    out = np.full(jac.shape[1], np.nan)
    k = np.unique(labels)
    ok = _usable(jac.T @ jac)
    if len(k) < 2 or not ok.any():
        return out
    j = jac[:, ok]
    g = np.stack([j[labels == i].T @ r[labels == i] for i in k])  # (K, p) score per block
    a_inv = np.linalg.pinv(j.T @ j)
    cov = a_inv @ (g.T @ g) @ a_inv * len(k) / (len(k) - 1)
    out[ok] = np.sqrt(np.abs(np.diag(cov)))
    return out


def linear_jackknife(jac: np.ndarray, r: np.ndarray, labels: np.ndarray, groups: int) -> tuple[np.ndarray, np.ndarray]:
    """(std (3,), estimates' shifts (K, 3)): the delete-one-group jackknife over ``groups``
    contiguous groups of the labelled blocks, each refit one Gauss-Newton step from the estimate."""
    blocks = np.unique(labels)
    p = jac.shape[1]
    ok = _usable(jac.T @ jac)
    k = min(int(groups), len(blocks))
    if k < 2 or not ok.any():
        return np.full(p, np.nan), np.zeros((0, p))
    j = jac[:, ok]
    a, g = j.T @ j, j.T @ r
    shifts = []
    for grp in np.array_split(blocks, k):
        m = np.isin(labels, grp)
        a_k, g_k = a - j[m].T @ j[m], g - j[m].T @ r[m]
        shifts.append(-np.linalg.pinv(a_k) @ g_k)
    s = np.zeros((k, p))
    s[:, ok] = np.array(shifts)
    std = np.sqrt((k - 1) / k * np.sum((s - s.mean(axis=0)) ** 2, axis=0))
    std[~ok] = np.nan
    return std, s


#: The 95 % intervals :func:`model_error` computes (``estimation.model_error`` picks the reported one):
#: hessian (noise only, 1.96 std_hessian), lack_of_fit (x F), cluster (t_{K-1} x sandwich over the
#: K intervals), jackknife (t_{G-1} x linearised jackknife over G groups), max_lof_jackknife (the
#: larger of lack_of_fit and 1.96 x jackknife, the rule before the coverage evaluation) and
#: max_lof_cluster (the larger of lack_of_fit and cluster).
MODEL_ERROR_METHODS = ("hessian", "lack_of_fit", "cluster", "jackknife", "max_lof_jackknife", "max_lof_cluster")


def model_error(jac: np.ndarray, r: np.ndarray, labels: np.ndarray, std_hessian, lack_of_fit: float,
                groups: int) -> dict:
    """The 95 % half-widths of every method of :data:`MODEL_ERROR_METHODS` (``half_width_95``:
    method -> 3 values, None where the data do not move a parameter) and their ingredients."""
    hess = np.array([np.nan if s is None else s for s in std_hessian], dtype=float)
    n_blocks = len(np.unique(labels))
    cl = cluster_sandwich(jac, r, labels)
    g = min(int(groups), n_blocks)
    jk, _ = linear_jackknife(jac, r, labels, g) if g >= 2 else (np.full(3, np.nan), None)
    hw = {"hessian": 1.96 * hess, "lack_of_fit": 1.96 * lack_of_fit * hess,
          "cluster": t95(n_blocks - 1) * cl, "jackknife": t95(g - 1) * jk}
    hw["max_lof_jackknife"] = np.fmax(hw["lack_of_fit"], 1.96 * jk)
    hw["max_lof_cluster"] = np.fmax(hw["lack_of_fit"], hw["cluster"])

    def out(x):
        return [float(v) if np.isfinite(v) else None for v in x]

    return {"intervals": int(n_blocks), "std_cluster": out(cl), "jackknife_groups": int(g), "std_jackknife": out(jk),
            "half_width_95": {k: out(np.where(np.isfinite(hess), v, np.nan)) for k, v in hw.items()}}
