"""Candidate effects fitted in batches: every candidate's parameter on a grid (one batched model
evaluation per candidate), scored by blocked cross-validation in time (docs/discrepancy.md).

Every log is split into ``n_blocks`` contiguous blocks; fold k fits on the other blocks of all
logs and scores block k. The score is the held-out gain in noise variances per sample, summed
over the signals the candidate moves. The effects accepted so far are part of every prediction
and are refitted jointly (coordinate descent, :func:`refit_jointly`).
"""

from __future__ import annotations

import numpy as np

from rigenergy.study.discrepancy.settings import CANDIDATES, EXPONENT_T_MIN, SHAPE_PENALTY, Settings
from rigenergy.study.discrepancy.chain import SOC0_BOUND_PCT, SOC0_PRIOR_SD_PCT
from rigenergy.study.discrepancy.signals import (SIGNALS, LogInputs, block_index, noise_rms, predict, residuals,
                                                 signal_stats, soc0_window)


def _refine(grid: np.ndarray, j: np.ndarray) -> float:
    """Minimiser of ``j`` over ``grid``, refined by a parabola through the neighbours."""
    k = int(np.argmin(j))
    if 0 < k < len(grid) - 1:
        y0, y1, y2 = j[k - 1], j[k], j[k + 1]
        den = y0 - 2.0 * y1 + y2
        if den > 0:
            off = 0.5 * (y0 - y2) / den
            return float(grid[k] + off * (grid[1] - grid[0]))
    return float(grid[k])


class Search:
    """Residual bookkeeping over the logs: block sums of squared residuals in noise units."""

    def __init__(self, logs: list[LogInputs], settings: Settings):
        self.logs = logs
        self.s = settings
        self.K = settings.n_blocks
        base = [residuals(lg, predict(lg, {})) for lg in logs]
        self.noise = [{sig: noise_rms(r[sig][0], settings.noise_floor.get(sig, 0.0)) for sig in r} for r in base]
        self.n = {}
        for lg, r in zip(logs, base):
            for sig, x in r.items():
                self.n[sig] = self.n.get(sig, 0) + x.shape[1]
        self.base_res = base
        self.cache = {}
        self.shape = {}  # candidate id -> its fitted shape parameter (e.g. the RC pair's time constant)

    def with_shapes(self, values: dict) -> dict:
        """``values`` with the second parameter of every candidate in it that has one (unless given):
        a shaped candidate's as last fitted, else its grid's middle; a profiled one's as last fitted
        (else none: the signal model's default)."""
        out = dict(values)
        for cid in values:
            c = CANDIDATES.get(cid)
            if c is None:
                continue
            if c.shape is not None and c.shape[0] not in out:
                out[c.shape[0]] = self.shape.get(cid, _shape_default(c))
            elif c.profile and c.profile_key not in out and cid in self.shape:
                out[c.profile_key] = self.shape[cid]
        return out

    def block_scores(self, res_per_log: list[dict], signals) -> tuple[np.ndarray, dict]:
        """(B, K) total score (sum over signals of SSE / (noise^2 N_signal)) and per (log, signal) parts."""
        total = None
        parts = {}
        for li, (lg, res) in enumerate(zip(self.logs, res_per_log)):
            for sig in signals:
                if sig not in res:
                    continue
                r = res[sig]
                blk = block_index(lg, sig)
                sq = r * r / (self.noise[li][sig] ** 2 * self.n[sig])
                sc = np.zeros((r.shape[0], self.K))
                for k in range(self.K):
                    sc[:, k] = sq[:, blk == k].sum(axis=1)
                parts[(lg.log_id, sig)] = sc
                total = sc if total is None else total + sc
        return total, parts

    def joint_change(self, cid: str, value: float, accepted: dict, shape: float | None = None) -> dict:
        """{signal: decrease of the mean squared residual (noise variances per sample, all logs)} when
        ``cid`` = ``value`` (with its ``shape`` parameter) joins the accepted effects and all are
        refitted jointly (:func:`refit_jointly`)."""
        saved = dict(self.shape)
        if shape is not None:
            self.shape[cid] = shape
        new = {**accepted, cid: value}
        refit_jointly(self, new, self.s.refit_passes)
        signals = set(CANDIDATES[cid].signals).union(*(CANDIDATES[k].signals for k in accepted))
        self.shape, trial = saved, dict(self.shape)
        _, before = self.block_scores(self.evaluate(dict(accepted), signals), signals)
        self.shape = trial
        _, after = self.block_scores(self.evaluate(new, signals), signals)
        self.shape = saved
        out = {}
        for (lid, sig), sc in before.items():
            out[sig] = out.get(sig, 0.0) + float(sc[0].sum() - after[(lid, sig)][0].sum())
        return out

    def excess(self, values: dict) -> dict:
        """{signal: [excess rms^2/noise^2 - 1 per log]} of the model with ``values``."""
        out = {}
        for li, (lg, res) in enumerate(zip(self.logs, self.evaluate(values, SIGNALS))):
            for sig, r in res.items():
                out.setdefault(sig, []).append(signal_stats(r[0], self.noise[li][sig])["excess"])
        return out

    def evaluate(self, values: dict, signals) -> list[dict]:
        """Residuals of every log with effect magnitudes ``values`` (only ``signals`` computed; the
        candidates' second parameters from :meth:`with_shapes` unless given)."""
        values = self.with_shapes(values)
        return [residuals(lg, _requested(predict(lg, values, signals), signals)) for lg in self.logs]

    def scores_shaped(self, cid: str, accepted: dict, grid: np.ndarray, sgrid: np.ndarray, signals):
        """:meth:`block_scores` of the magnitude x shape grid of a shaped candidate (rows shape-major)
        from two predictions per shape, the grid's end magnitudes: a shaped candidate's predictions
        are linear in its magnitude at a fixed shape (the RC pair's voltage is), so every block's sum
        of squares is a quadratic in the magnitude. The voltage's initial-SOC offset
        (:func:`rigenergy.study.discrepancy.chain.profile_offset`: linear, but clipped to its bound)
        is profiled out per grid row from the same block sums, so the scores equal a full evaluation."""
        c = CANDIDATES[cid]
        ends = np.array([grid[0], grid[-1]])
        values = self.with_shapes({**accepted, cid: np.tile(ends, len(sgrid)), c.shape[0]: np.repeat(sgrid, 2)})
        w = (grid - grid[0]) / (grid[-1] - grid[0])
        ns, nm = len(sgrid), len(w)
        total, parts = None, {}
        for li, lg in enumerate(self.logs):
            pred = _requested(predict(lg, values, signals), signals)
            slope = pred.pop("voltage_slope", None)
            res = residuals(lg, pred)  # without the slope: the voltage's SOC offset is not yet profiled out
            for sig in signals:
                if sig not in res:
                    continue
                r0, dr = res[sig][0::2], res[sig][1::2] - res[sig][0::2]
                g = None
                d = np.zeros((ns, nm))
                if sig == "voltage" and slope is not None:
                    g = np.asarray(slope)[0::2][:, lg.masks["voltage"]]
                    win = soc0_window(lg)
                    gg = np.sum(g[:, win] ** 2, axis=1) + (lg.voltage_noise_V / SOC0_PRIOR_SD_PCT) ** 2
                    num = np.sum(r0[:, win] * g[:, win], axis=1)[:, None] + w[None, :] * np.sum(
                        dr[:, win] * g[:, win], axis=1)[:, None]
                    d = np.clip(num / gg[:, None], -SOC0_BOUND_PCT, SOC0_BOUND_PCT)
                blk = block_index(lg, sig)
                scale = 1.0 / (self.noise[li][sig] ** 2 * self.n[sig])
                sc = np.zeros((ns, nm, self.K))
                for k in range(self.K):
                    sel = blk == k
                    a, b = r0[:, sel], dr[:, sel]
                    sse = (np.sum(a * a, axis=1)[:, None] + 2.0 * w[None, :] * np.sum(a * b, axis=1)[:, None]
                           + (w * w)[None, :] * np.sum(b * b, axis=1)[:, None])
                    if g is not None:
                        gk = g[:, sel]
                        sse += (-2.0 * d * (np.sum(a * gk, axis=1)[:, None] + w[None, :] * np.sum(b * gk, axis=1)[:, None])
                                + d * d * np.sum(gk * gk, axis=1)[:, None])
                    sc[:, :, k] = scale * sse
                sc = sc.reshape(ns * nm, self.K)
                parts[(lg.log_id, sig)] = sc
                total = sc if total is None else total + sc
        return total, parts

    def fit(self, cid: str, accepted: dict) -> dict:
        """Fit and cross-validate candidate ``cid`` on top of ``accepted`` (cached: a fit only
        depends on the accepted effects that move one of its signals)."""
        c = CANDIDATES[cid]
        key = (cid, tuple(sorted((k, round(v, 12), round(self.shape.get(k, 0.0), 9)) for k, v in accepted.items()
                                 if set(CANDIDATES[k].signals) & set(c.signals))))
        if key not in self.cache:
            self.cache[key] = self._fit(cid, accepted)
        return self.cache[key]

    def _fit(self, cid: str, accepted: dict) -> dict:
        """The grid fit of ``cid`` (all grid values in one batched evaluation) and its fold scores."""
        c = CANDIDATES[cid]
        grid = np.linspace(c.bounds[0], c.bounds[1], self.s.grid_points)
        if c.bounds[0] < 0.0 < c.bounds[1] and 0.0 not in grid:
            grid = np.sort(np.append(grid, 0.0))
        signals = set(c.signals)  # the accepted effects are part of every prediction
        m = len(grid)
        sgrid = _shape_grid(c)
        prof = np.asarray(c.profile, float) if c.profile else None
        nested = None
        if sgrid is not None:  # magnitude x shape on one grid, one batched evaluation (rows: shape-major)
            sc, parts = self.scores_shaped(cid, accepted, grid, sgrid, signals)
        elif prof is not None:  # magnitude x profiled values, one batched evaluation (rows: profile-major);
            # the nested values not in the profile are extra rows after it, for the exponent's test only
            extra = [k for k in c.nested if k not in prof]
            rows = np.concatenate([prof, extra])
            sc, parts = self.block_scores(self.evaluate({**accepted, cid: np.tile(grid, len(rows)),
                                                         c.profile_key: np.repeat(rows, m)}, signals), signals)
            nested = [int(np.flatnonzero(rows == k)[0]) for k in c.nested]
        else:
            sc, parts = self.block_scores(self.evaluate({**accepted, cid: grid}, signals), signals)
        sc0, parts0 = self.block_scores(self.evaluate(dict(accepted), signals), signals)
        if sc is None:
            return {"id": cid, "gain": -np.inf, "value": 0.0, "uncertainty": None, "signals": []}
        sc0 = sc0[0]
        folds, gain = [], 0.0
        gain_parts = {key: 0.0 for key in parts}
        n_sel = len(prof) * m if prof is not None else sc.shape[0]  # the rows a fold may choose
        chosen = []
        for k in range(self.K):
            train = np.delete(np.arange(self.K), k)
            jt = sc[:, train].sum(axis=1)
            x, rows, w = _best_row(grid, jt, n_sel // m)
            chosen.append((rows, w))
            folds.append(x)
            gain += sc0[k] - float(w @ sc[rows, k])
            for key in parts:
                gain_parts[key] += parts0[key][0, k] - float(w @ parts[key][rows, k])
        shape = None
        if sgrid is None and prof is None:
            value = _refine(grid, sc.sum(axis=1))
        elif prof is not None:  # the best profiled value, the magnitude refined at it
            value, rows, _ = _best_row(grid, sc.sum(axis=1), n_sel // m)
            shape = float(prof[int(rows[0]) // m])
        else:  # the shape refined by a parabola in its logarithm, then the magnitude at that shape
            prof = sc.sum(axis=1).reshape(len(sgrid), m).min(axis=1)
            shape = float(np.exp(_refine(np.log(sgrid), prof)))
            sc_s, _ = self.block_scores(self.evaluate({**accepted, cid: grid, c.shape[0]: shape}, signals), signals)
            value = _refine(grid, sc_s.sum(axis=1))
        support = _exponent_support(sc, parts, chosen, nested, grid) if nested else None
        if shape is not None and not (support is not None and support >= EXPONENT_T_MIN):
            gain -= SHAPE_PENALTY * self.s.margin  # the second parameter pays for itself
            for key in gain_parts:  # (spread over the parts by their share)
                gain_parts[key] -= SHAPE_PENALTY * self.s.margin / len(gain_parts)
        folds = np.array(folds)
        unc = float(np.sqrt((self.K - 1) / self.K * np.sum((folds - folds.mean()) ** 2)))
        # a step of the grid is the resolution of the fold fits: never claim better than a tenth of it
        unc = max(unc, 0.1 * float(grid[1] - grid[0]))
        by_signal, by_log = {}, {}
        for (lid, sig), g in gain_parts.items():
            by_signal[sig] = by_signal.get(sig, 0.0) + g
            by_log[lid] = by_log.get(lid, 0.0) + g
        out = {"id": cid, "gain": float(gain), "value": value, "uncertainty": unc, "signals": sorted(signals),
               "gain_by_signal": by_signal, "gain_by_log": by_log, "at_bound": bool(
                   abs(value - c.bounds[0]) < 1e-3 * (c.bounds[1] - c.bounds[0])
                   or abs(value - c.bounds[1]) < 1e-3 * (c.bounds[1] - c.bounds[0]))}
        if support is not None:
            out["exponent_support_t"] = support
        if shape is not None:
            out["shape"] = shape
            # a time constant at either end of its grid; a profiled exponent at its upper end (the lower
            # end is next to the one-parameter candidate's shape)
            out["shape_at_bound"] = (bool(shape == prof[-1]) if prof is not None else bool(
                min(abs(np.log(shape / c.shape[1])), abs(np.log(shape / c.shape[2])))
                < 1e-3 * np.log(c.shape[2] / c.shape[1])))
        return out


def _fold_choice(grid: np.ndarray, jt: np.ndarray, r0: int) -> tuple[float, np.ndarray, np.ndarray]:
    """A fold's magnitude in the grid row starting at ``r0`` of the training scores ``jt``: the
    parabola-refined minimiser x (:func:`_refine`), and how its held-out score is read from the
    grid's: rows and weights of the quadratic (Lagrange) interpolation through the grid values around
    the minimum -- exact where the block sums of squares are quadratic in the magnitude (every
    candidate linear in it), so a fold is scored at its fitted value, not at the nearest grid value
    (a grade bias's grid step is 0.2 %-points, about 5 N m at the motor). At the grid's ends: that
    grid value."""
    m = len(grid)
    j = int(np.argmin(jt[r0:r0 + m]))
    x = _refine(grid, jt[r0:r0 + m])
    if not 0 < j < m - 1:
        return x, np.array([r0 + j]), np.ones(1)
    g = grid[j - 1:j + 2]
    w = np.array([(x - g[1]) * (x - g[2]) / ((g[0] - g[1]) * (g[0] - g[2])),
                  (x - g[0]) * (x - g[2]) / ((g[1] - g[0]) * (g[1] - g[2])),
                  (x - g[0]) * (x - g[1]) / ((g[2] - g[0]) * (g[2] - g[1]))])
    return x, np.arange(r0 + j - 1, r0 + j + 2), w


def _best_row(grid: np.ndarray, jt: np.ndarray, n_rows: int) -> tuple[float, np.ndarray, np.ndarray]:
    """:func:`_fold_choice` in the best of the first ``n_rows`` grid rows of ``jt`` (a second
    parameter's values, row-major), judged by the interpolated score at each row's refined magnitude
    (not by the rows' grid minima: with a step of 0.67 N m the idle loss's grid preferred k = 1.25 to
    the true 1.5 by where 5.0 N m fell between grid values)."""
    m = len(grid)
    best = None
    for r in range(n_rows):
        x, rows, w = _fold_choice(grid, jt, r * m)
        v = float(w @ jt[rows])
        if best is None or v < best[0]:
            best = (v, x, rows, w)
    return best[1], best[2], best[3]


def _exponent_support(sc: np.ndarray, parts: dict, chosen: list, nested: list[int], grid: np.ndarray) -> float:
    """How well the held-out blocks support a profiled second parameter against its nested values
    (``Candidate.nested``): per block (log x fold) the held-out score of the fold's choice against the
    fold's best magnitude at each nested value (rows ``nested[i] * len(grid) ...``; both read as
    :func:`_fold_choice` reads them), and the paired t of the
    improvement (mean over its standard error); the smallest over the nested values. A profiled
    exponent that only refits the model error improves some blocks and not others (t near 0); one the
    data need improves every block (measured on the variant's k = 1.5 idle loss: see
    docs/discrepancy.md, "Twins")."""
    K, m = sc.shape[1], len(grid)
    logs = sorted({lid for lid, _ in parts})
    worst = np.inf
    for ni in nested:
        d = []
        for k in range(K):
            train = np.delete(np.arange(K), k)
            _, rn, wn = _fold_choice(grid, sc[:, train].sum(axis=1), ni * m)
            rows, w = chosen[k]
            for lid in logs:
                d.append(sum(float(wn @ p[rn, k] - w @ p[rows, k]) for (li, _), p in parts.items() if li == lid))
        d = np.asarray(d, float)
        sd = float(np.std(d, ddof=1)) if len(d) > 1 else 0.0
        t = float(np.mean(d)) / (sd / np.sqrt(len(d))) if sd > 0 else (np.inf if np.mean(d) > 0 else 0.0)
        worst = min(worst, t)
    return float(worst)


#: Predictions the residuals of a signal need besides the signal itself.
_NEEDS = {"voltage": ("voltage_slope",), "soc": ("soc_model", "soc_coulomb")}


def _requested(pred: dict, signals) -> dict:
    """The predictions of the requested ``signals`` only (a voltage candidate's SOC residual, which
    its score does not use, is not computed)."""
    keep = set(signals).union(*(_NEEDS.get(sig, ()) for sig in signals))
    return {k: v for k, v in pred.items() if k in keep}


def _shape_grid(c) -> np.ndarray | None:
    """The log-spaced grid of a shaped candidate's second parameter (None: a one-parameter candidate)."""
    if c.shape is None:
        return None
    _, lo, hi, n = c.shape
    return np.geomspace(lo, hi, int(n))


def _shape_default(c) -> float:
    """The shape parameter of a shaped candidate before it is fitted: its grid's geometric middle."""
    return float(np.sqrt(c.shape[1] * c.shape[2]))


def refit_jointly(search: Search, accepted: dict, passes: int) -> None:
    """Coordinate descent over the accepted effects (in place) until no value moves by more than
    1e-4 of its candidate's range, at most ``passes`` passes. Correlated effects (capacity fade
    and resistance growth both lower the voltage under load) need several: one pass left the
    shipped logs' capacity fade at 0.142 against a converged 0.12."""
    if len(accepted) < 2:
        return
    for _ in range(passes):
        moved = 0.0
        for eid in list(accepted):
            c = CANDIDATES[eid]
            lo, hi = c.bounds
            fit = search.fit(eid, {k: v for k, v in accepted.items() if k != eid})
            new = fit["value"]
            moved = max(moved, abs(new - accepted[eid]) / (hi - lo))
            accepted[eid] = new
            if "shape" in fit:
                old = search.shape.get(eid, fit["shape"])
                if c.shape:  # a time constant: moves relative to its log-spaced range
                    moved = max(moved, abs(np.log(fit["shape"] / old)) / np.log(c.shape[2] / c.shape[1]))
                else:  # a profiled value: moves relative to the profile's range
                    moved = max(moved, abs(fit["shape"] - old) / (max(c.profile) - min(c.profile)))
                search.shape[eid] = fit["shape"]
        if moved < 1e-4:
            return
