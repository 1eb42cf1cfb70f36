"""Candidate effects fitted in batches: every candidate's parameter on a grid (one batched model
evaluation per candidate), scored by blocked cross-validation in time (docs/discrepancy.md).

Every log is split into ``n_blocks`` contiguous blocks; fold k fits on the other blocks of all
logs and scores block k. The score is the held-out gain in noise variances per sample, summed
over the signals the candidate moves. The effects accepted so far are part of every prediction
and are refitted jointly (coordinate descent, :func:`refit_jointly`).
"""

from __future__ import annotations

import numpy as np

from rigenergy.study.discrepancy.settings import CANDIDATES, Settings
from rigenergy.study.discrepancy.signals import (SIGNALS, LogInputs, block_index, noise_rms, predict, residuals,
                                                 signal_stats)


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
        # the profiled second parameter of every candidate that has one (settings.Candidate.profile),
        # as its last fit chose it: part of every prediction with that candidate
        self.shape = {}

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

    def joint_change(self, cid: str, value: float, accepted: dict) -> dict:
        """{signal: decrease of the mean squared residual (noise variances per sample, all logs)} when
        ``cid`` = ``value`` joins the accepted effects and all are refitted jointly (:func:`refit_jointly`)."""
        new = {**accepted, cid: value}
        refit_jointly(self, new, self.s.refit_passes)
        signals = set(CANDIDATES[cid].signals).union(*(CANDIDATES[k].signals for k in accepted))
        _, before = self.block_scores(self.evaluate(dict(accepted), signals), signals)
        _, after = self.block_scores(self.evaluate(new, signals), signals)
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

    def evaluate(self, values: dict, signals, shape: dict | None = None) -> list[dict]:
        """Residuals of every log with effect magnitudes ``values`` (only ``signals`` computed);
        ``shape``: profiled second parameters (default: as last fitted, :attr:`shape`)."""
        shape = {k: x for k, x in {**self.shape, **(shape or {})}.items() if k in values}
        return [residuals(lg, predict(lg, values, signals, shape)) for lg in self.logs]

    def fit(self, cid: str, accepted: dict) -> dict:
        """Fit and cross-validate candidate ``cid`` on top of ``accepted`` (cached: a fit only
        depends on the accepted effects that move one of its signals)."""
        c = CANDIDATES[cid]
        key = (cid, tuple(sorted((k, round(v, 12), self.shape.get(k)) for k, v in accepted.items()
                                 if set(CANDIDATES[k].signals) & set(c.signals))))
        if key not in self.cache:
            self.cache[key] = self._fit(cid, accepted)
        if "shape" in self.cache[key]:
            self.shape[cid] = self.cache[key]["shape"]
        return self.cache[key]

    def _fit(self, cid: str, accepted: dict) -> dict:
        """The grid fit of ``cid`` (all grid values in one batched evaluation) and its fold scores."""
        c = CANDIDATES[cid]
        grid = np.linspace(c.bounds[0], c.bounds[1], self.s.grid_points)
        if c.bounds[0] < 0.0 < c.bounds[1] and 0.0 not in grid:
            grid = np.sort(np.append(grid, 0.0))
        signals = set(c.signals)  # the accepted effects are part of every prediction
        n_g = len(grid)
        prof = np.asarray(c.profile or (np.nan,), float)
        values = {**accepted, cid: np.tile(grid, len(prof))}
        shape = {cid: np.repeat(prof, n_g)} if c.profile else None
        sc, parts = self.block_scores(self.evaluate(values, signals, shape), signals)
        sc0, parts0 = self.block_scores(self.evaluate(dict(accepted), signals), signals)
        if sc is None:
            return {"id": cid, "gain": -np.inf, "value": 0.0, "uncertainty": None, "signals": []}
        sc0 = sc0[0]
        folds, gain = [], 0.0
        gain_parts = {key: 0.0 for key in parts}
        for k in range(self.K):
            train = np.delete(np.arange(self.K), k)
            jt = sc[:, train].sum(axis=1)
            b = int(np.argmin(jt))
            p = b // n_g
            folds.append(_refine(grid, jt[p * n_g:(p + 1) * n_g]))
            gain += sc0[k] - sc[b, k]
            for key in parts:
                gain_parts[key] += parts0[key][0, k] - parts[key][b, k]
        j_all = sc.sum(axis=1)
        p_best = int(np.argmin(j_all)) // n_g
        value = _refine(grid, j_all[p_best * n_g:(p_best + 1) * n_g])
        extra = {}
        if c.profile:
            # the second parameter pays like an effect of its own: one margin off the held-out gain
            gain -= self.s.margin
            self.shape[cid] = float(prof[p_best])
            extra = {"shape": float(prof[p_best]), "shape_at_bound": bool(p_best == len(prof) - 1)}
        folds = np.array(folds)
        unc = float(np.sqrt((self.K - 1) / self.K * np.sum((folds - folds.mean()) ** 2)))
        # a step of the grid is the resolution of the fold fits: never claim better than a tenth of it
        unc = max(unc, 0.1 * float(grid[1] - grid[0]))
        by_signal, by_log = {}, {}
        for (lid, sig), g in gain_parts.items():
            by_signal[sig] = by_signal.get(sig, 0.0) + g
            by_log[lid] = by_log.get(lid, 0.0) + g
        return {"id": cid, "gain": float(gain), "value": value, "uncertainty": unc, "signals": sorted(signals),
                "gain_by_signal": by_signal, "gain_by_log": by_log, "at_bound": bool(
                    abs(value - c.bounds[0]) < 1e-3 * (c.bounds[1] - c.bounds[0])
                    or abs(value - c.bounds[1]) < 1e-3 * (c.bounds[1] - c.bounds[0])), **extra}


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
            lo, hi = CANDIDATES[eid].bounds
            new = search.fit(eid, {k: v for k, v in accepted.items() if k != eid})["value"]
            moved = max(moved, abs(new - accepted[eid]) / (hi - lo))
            accepted[eid] = new
        if moved < 1e-4:
            return
