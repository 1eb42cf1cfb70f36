"""Naming the missing effects: the search over the candidates, its acceptance rules and the
findings per log (docs/discrepancy.md).

1. Find. Regions where the residual's mean leaves the noise band are listed (time windows and
   operating regions: SOC, temperature, current, speed, clutch, grade).
2. Name. The best candidate (:mod:`rigenergy.study.discrepancy.candidates`) is accepted when its
   held-out gain beats ``margin`` (calibrated on effect-free logs,
   :func:`rigenergy.study.discrepancy.evaluation.calibrate`) and :func:`rejection` finds nothing
   against it; the search repeats on top of the accepted effects until no candidate helps.
3. Show the gap shrink: every log's residuals before and after each named effect, a verdict and
   sentences a person can act on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rigenergy.parameters.effects import EFFECTS
from rigenergy.study.discrepancy.candidates import Search, refit_jointly
from rigenergy.study.discrepancy.chain import SOC0_BOUND_PCT, profile_offset
from rigenergy.study.discrepancy.settings import CANDIDATES, Settings
from rigenergy.study.discrepancy.signals import (LABELS, SIGNALS, UNITS, LogInputs, predict, prepare_log,
                                                 residuals, signal_stats, soc0_window)
from rigenergy.units import KMH_PER_MPS


#: Held-out gains are compared to this many decimals (noise variances per sample): gains that
#: agree closer than that are a tie, whatever the last bits (which differ between runs and
#: machines), and a tie goes to the candidate id first in alphabetical order.
GAIN_DECIMALS = 9


def gain_rank(fit: dict) -> tuple:
    """Sort key of candidate fits, best first, deterministic on ties (:data:`GAIN_DECIMALS`)."""
    return (-round(float(fit["gain"]), GAIN_DECIMALS), fit["id"])


def rejection(fit: dict, excess: dict, settings: Settings) -> dict | None:
    """Why candidate ``fit`` may not be named, or None. ``excess`` is {signal: [excess per log]} with
    the effects accepted so far.

    - ``inconsistent``: with the accepted effects refitted around it (``fit["joint_change"]``, the
      change of each signal's mean squared residual in noise variances per sample; the held-out
      ``gain_by_signal`` without it) it makes one of its signals worse by more than ``consistency``;
    - ``at_noise_level``: no signal it improves has a structured residual (excess above
      ``residual_threshold`` in any log) -- it would fit the effect-free model error, not an effect;
    - ``at_bound``: its best value lies on a nonzero physical bound of the candidate: the shape
      of the effect does not fit the residual (reported as "at bound", never named).
    """
    if fit.get("id") in CANDIDATES and _at_bound(fit["id"], fit.get("value", 0.0)):
        # a fit on its physical bound is not a magnitude but a sign that the shape does not fit
        return {"reason": "at_bound", "bound": fit["value"]}
    if fit.get("shape_at_bound"):  # the same for a candidate's second parameter (time constant, exponent)
        c = CANDIDATES[fit["id"]]
        return {"reason": "at_bound", "bound": fit["shape"], "parameter": c.shape[0] if c.shape else "exponent"}
    by = fit.get("gain_by_signal", {})
    change = fit.get("joint_change", by)
    worse = {sig: -g for sig, g in change.items() if -g > settings.consistency}
    if worse:
        return {"reason": "inconsistent", "worse_signals": worse}
    improved = [sig for sig, g in by.items() if g > settings.margin]
    if not any(max(excess.get(sig, [0.0])) > settings.residual_threshold.get(sig, 1.0) for sig in improved):
        return {"reason": "at_noise_level", "excess": {sig: max(excess.get(sig, [0.0])) for sig in improved}}
    return None


def _covariates(lg: LogInputs, signal: str, soc_model: np.ndarray) -> dict:
    if signal in ("torque", "lockup_speed"):
        sel = lambda x: x[:-1][lg.masks[signal]]
    else:
        m = lg.masks[signal]
        sel = lambda x: x[m]
    return {"time_s": sel(lg.t), "soc_pct": sel(soc_model), "temperature_C": sel(lg.temp),
            "current_A": sel(lg.current), "speed_kmh": sel(lg.speed * KMH_PER_MPS), "clutch_locked": sel(lg.lock),
            "grade_pct": sel(lg.grade * 100.0), "standstill": sel(lg.still.astype(float))}


REGION_BINS = {"soc_pct": [0, 20, 30, 50, 80, 101], "temperature_C": [-40, 10, 20, 25, 60],
               "current_A": [-1e4, -5, 5, 100, 200, 1e4], "speed_kmh": [-1, 0.1, 4, 8, 50],
               "clutch_locked": [-0.5, 0.5, 1.5], "grade_pct": [-100, -2, 2, 100], "standstill": [-0.5, 0.5, 1.5]}


def regions(r: np.ndarray, sigma: float, cov: dict, n_windows: int = 10, min_samples: int = 50) -> list[dict]:
    """Where the residual's mean leaves the noise band (|mean| > noise / 2 over >= min_samples)."""
    out = []
    t = cov["time_s"]
    if r.size < min_samples:
        return out
    edges = np.linspace(t[0], t[-1], n_windows + 1)
    for a, b in zip(edges[:-1], edges[1:]):
        m = (t >= a) & (t <= b)
        if m.sum() >= min_samples and abs(r[m].mean()) > 0.5 * sigma:
            out.append({"kind": "time", "from": float(a), "to": float(b), "samples": int(m.sum()),
                        "mean": float(r[m].mean()), "mean_in_noise": float(r[m].mean() / sigma)})
    for name, e in REGION_BINS.items():
        x = cov[name]
        for a, b in zip(e[:-1], e[1:]):
            m = (x >= a) & (x < b)
            if m.sum() >= min_samples and abs(r[m].mean()) > 0.5 * sigma:
                out.append({"kind": name, "from": float(a), "to": float(b), "samples": int(m.sum()),
                            "mean": float(r[m].mean()), "mean_in_noise": float(r[m].mean() / sigma)})
    out.sort(key=lambda d: -abs(d["mean_in_noise"]))
    return out[:12]


def structure(r: np.ndarray, cov: dict) -> dict:
    """Whiteness and input correlation of a residual (Ljung): lag-1 autocorrelation, correlations."""
    if r.size < 10 or np.std(r) == 0:
        return {"lag1_autocorrelation": None}
    x = r - r.mean()
    out = {"lag1_autocorrelation": float(np.dot(x[1:], x[:-1]) / np.dot(x, x))}
    for k in ("current_A", "soc_pct", "temperature_C", "speed_kmh", "grade_pct"):
        c = cov[k]
        out[f"correlation_{k}"] = float(np.corrcoef(r, c)[0, 1]) if np.std(c) > 0 else None
    return out


# ----------------------------------------------------------------------------- the search

@dataclass
class Analysis:
    """What the search found on a set of logs; :func:`findings` writes it up."""

    settings: Settings
    logs: list[LogInputs]
    search: Search
    accepted: dict          # effect id -> jointly refitted magnitude
    named: list[dict]       # the accepted candidates' fits, in the order they were named
    rounds: list[list]      # every round's candidates: id, held-out gain, value
    rejected: list[dict]    # candidates that beat the margin but were not named, and why
    steps: list[dict]       # the effect magnitudes of the model before and after each named effect
    res_steps: list[list]   # residuals (per log: {signal: (1, n)}) of the model at each step


def _name_effects(search: Search, settings: Settings) -> tuple[dict, list, list, list]:
    """Rounds of the search: the best candidate that beats the margin and is not rejected joins
    the accepted effects (all refitted jointly), until none does or ``max_effects`` are named.
    Returns (accepted, named, rounds, rejected)."""
    accepted: dict[str, float] = {}
    named, rounds, rejected = [], [], []
    excluded: set[str] = set()  # candidates whose joint refit ended on a bound
    while len(accepted) < settings.max_effects:
        fits = [search.fit(cid, accepted) for cid in settings.candidates if cid not in accepted and cid not in excluded]
        fits.sort(key=gain_rank)
        excess = search.excess(accepted)
        best = None
        for f in fits:
            lo, hi = CANDIDATES[f["id"]].bounds
            if f["gain"] <= settings.margin or f["at_bound"] and abs(f["value"]) < 1e-3 * (hi - lo):
                break
            f = dict(f, joint_change=search.joint_change(f["id"], f["value"], accepted, f.get("shape")))
            reason = rejection(f, excess, settings)
            if reason is None:
                best = f
                break
            rejected.append({"round": len(rounds), "id": f["id"], "gain": f["gain"], "value": f["value"],
                             "gain_by_signal": f["gain_by_signal"], "joint_change": f["joint_change"], **reason})
        rounds.append([{k: f[k] for k in ("id", "gain", "value")} for f in fits])
        if best is None:
            break
        best = _twin(best, fits, accepted, excess, search, settings)
        rivals = [f["id"] for f in fits if f is not best and f["gain"] >= (1.0 - settings.ambiguity) * best["gain"]]
        before, shapes_before = dict(accepted), dict(search.shape)
        accepted[best["id"]] = best["value"]
        if "shape" in best:
            search.shape[best["id"]] = best["shape"]
        refit_jointly(search, accepted, settings.refit_passes)
        if _at_bound(best["id"], accepted[best["id"]]):  # the joint refit pushed it onto a bound
            search.shape = shapes_before
            rejected.append({"round": len(rounds) - 1, "id": best["id"], "gain": best["gain"],
                             "value": accepted[best["id"]], "gain_by_signal": best["gain_by_signal"],
                             "reason": "at_bound", "bound": accepted[best["id"]]})
            accepted.clear()
            accepted.update(before)
            excluded.add(best["id"])
            continue
        named.append(dict(best, ambiguous_with=rivals))
    return accepted, named, rounds, rejected


#: Confounded twins (docs/discrepancy.md, "Twins"): a rival within the ambiguity band that shares the
#: winner's main signal is named instead when the signals only it moves gain this many margins more
#: (held-out, noise variances per sample) than the signals only the winner moves.
TWIN_EVIDENCE_MARGINS = 0.2


def _exclusive_gain(f: dict, other: dict, floor: dict) -> float:
    """Held-out gain of fit ``f`` on the signals that candidate ``other`` does not move, each in
    units of its effect-free residual variance (noise variances / (1 + ``floor[signal]``), the
    effect-free excess): a gain on a signal with a large model error of its own (the open-clutch
    motor speed keeps 5 noise variances without any effect) is weaker evidence."""
    theirs = set(CANDIDATES[other["id"]].signals)
    return float(sum(g / (1.0 + max(floor.get(sig, 0.0), 0.0)) for sig, g in f.get("gain_by_signal", {}).items()
                     if sig not in theirs))


def _twin(best: dict, fits: list[dict], accepted: dict, excess: dict, search: Search, settings: Settings) -> dict:
    """``best``, or its confounded twin: a rival with at least (1 - ambiguity) of its gain, sharing a
    signal with it, whose exclusive signals carry :data:`TWIN_EVIDENCE_MARGINS` x margin more held-out
    gain (:func:`_exclusive_gain`) and which passes :func:`rejection`. Measured on the variant rig (a BMS that only counts, so the
    SOC says nothing): a 3 A current-sensor offset and a 1760 W auxiliary load fit the current alike
    (the load 0.1-0.2 noise variances better whichever is true); the offset's own voltage evidence
    is +0.03 to +0.05 where it is true and -0.15 to -0.19 where the load is."""
    for f in fits:
        if f is best or f["gain"] < (1.0 - settings.ambiguity) * best["gain"] or f.get("at_bound"):
            continue
        if not set(CANDIDATES[f["id"]].signals) & set(CANDIDATES[best["id"]].signals):
            continue
        evidence = _exclusive_gain(f, best, settings.excess_floor) - _exclusive_gain(best, f, settings.excess_floor)
        if evidence <= TWIN_EVIDENCE_MARGINS * settings.margin:
            continue
        f = dict(f, joint_change=search.joint_change(f["id"], f["value"], accepted, f.get("shape")))
        if rejection(f, excess, settings) is None:
            return dict(f, twin_of=best["id"], twin_evidence=evidence)
    return best


def _final_ambiguity(search: Search, named: list[dict], accepted: dict, settings: Settings) -> list[dict]:
    """The named effects with their joint values and the ambiguity against the final set: a rival
    that, in place of an effect (the others kept), explains almost as much."""
    out = []
    for e in named:
        others = {k: v for k, v in accepted.items() if k != e["id"]}
        final = search.fit(e["id"], others)
        own = final["gain"]
        rivals = []
        for cid in settings.candidates:
            if cid in accepted:
                continue
            g = search.fit(cid, others)["gain"]
            if g >= (1.0 - settings.ambiguity) * own:
                rivals.append({"id": cid, "gain": g})
        # the value of the joint fit; its uncertainty from the folds with the others at their final values
        out.append(dict(e, value=accepted[e["id"]], uncertainty=final["uncertainty"],
                        ambiguous_with=[r["id"] for r in rivals], gain_alone_last=own, rivals=rivals,
                        **({"shape": search.shape[e["id"]]} if e["id"] in search.shape else {})))
    return out


def run_analysis(logs: list[tuple], settings: Settings = Settings()) -> Analysis:
    """Find and name: ``logs`` are (log id, cleaned table, vehicle[, source]); ``source`` is the
    manifest's ``vehicle`` or ``bench`` (absent or None: detected from the log)."""
    prepared = [prepare_log(lg[1], lg[2], lg[0], settings, lg[3] if len(lg) > 3 else None) for lg in logs]
    search = Search(prepared, settings)
    accepted, named, rounds, rejected = _name_effects(search, settings)
    named = _final_ambiguity(search, named, accepted, settings)
    # the model before and after every added effect
    steps = [dict()]
    for i in range(len(named)):
        steps.append(search.with_shapes({e["id"]: accepted[e["id"]] for e in named[:i + 1]}))
    res_steps = [search.evaluate(vals, SIGNALS) for vals in steps]
    return Analysis(settings, prepared, search, accepted, named, rounds, rejected, steps, res_steps)


# ----------------------------------------------------------------------------- findings

def _signal_findings(a: Analysis, li: int, soc_model: np.ndarray, moved: set) -> tuple[dict, list, list]:
    """Per signal of log ``li``: residual statistics before and after the named effects, regions and
    structure. Returns (signals, structured signals, the gap terms of the signals a named effect
    moves: (gap before^2, gap after^2, excess before, excess after) in noise variances)."""
    lg, settings = a.logs[li], a.settings
    sig_out, structured, terms = {}, [], []
    for sig in a.res_steps[0][li]:
        sigma = a.search.noise[li][sig]
        r0 = a.res_steps[0][li][sig][0]
        r1 = a.res_steps[-1][li][sig][0]
        fl = settings.excess_floor.get(sig, 0.0)
        s0, s1 = signal_stats(r0, sigma, fl), signal_stats(r1, sigma, fl)
        cov = _covariates(lg, sig, soc_model)
        thr = settings.residual_threshold.get(sig, 1.0)
        if s1["excess"] > thr:
            structured.append(sig)
        if sig in moved:
            terms.append(((s0["gap"] / sigma) ** 2, (s1["gap"] / sigma) ** 2,
                          max(s0["excess"], 0.0), max(s1["excess"], 0.0)))
        sig_out[sig] = {"unit": UNITS[sig], "samples": int(r0.size), "rms_before": s0["rms"], "noise_rms": sigma,
                        "gap_before": s0["gap"], "rms_after": s1["rms"], "gap_after": s1["gap"],
                        "excess_before": s0["excess"], "excess_after": s1["excess"], "structured_threshold": thr,
                        "structured_after": s1["excess"] > thr,
                        "regions": regions(r0, sigma, cov), "regions_after": regions(r1, sigma, cov)[:5],
                        "structure": structure(r0, cov), "structure_after": structure(r1, cov)}
    return sig_out, structured, terms


def _effect_findings(a: Analysis, li: int, sig_out: dict, partial: bool) -> list[dict]:
    """Per named effect in log ``li``: its main signal, the gaps after it and how much it closes."""
    lg, settings, noise = a.logs[li], a.settings, a.search.noise[li]
    effs = []
    for i, e in enumerate(a.named):
        after = {}
        for sig in a.res_steps[i + 1][li]:
            after[sig] = signal_stats(a.res_steps[i + 1][li][sig][0], noise[sig], settings.excess_floor.get(sig, 0.0))
        prev = {sig: signal_stats(a.res_steps[i][li][sig][0], noise[sig],
                                  settings.excess_floor.get(sig, 0.0)) for sig in after}
        # main signal: the one whose gap (in noise units) this effect closes most in this log;
        # the largest held-out gain where it closes none
        closes = {sig: (prev[sig]["gap"] ** 2 - after[sig]["gap"] ** 2) / noise[sig] ** 2
                  for sig in e["gain_by_signal"] if sig in after}
        main = (max(closes, key=closes.get) if closes and max(closes.values()) > 0
                else max(e["gain_by_signal"], key=lambda k: e["gain_by_signal"][k]))
        g0 = sig_out[main]["gap_before"] if main in sig_out else 0.0
        g_prev = prev[main]["gap"] if main in prev else 0.0
        g_after = after[main]["gap"] if main in after else 0.0
        effs.append({"id": e["id"], "params": {"magnitude": e["value"], "unit": EFFECTS[e["id"]].unit,
                                               **shape_params(e)},
                     "uncertainty": {"magnitude": e["uncertainty"]},
                     "main_signal": main,
                     "rms_after": {sig: s["rms"] for sig, s in after.items()},
                     "gap_after": {sig: s["gap"] for sig, s in after.items()},
                     "improvement_pct": 100.0 * (1.0 - g_after / g_prev) if g_prev > 0 else 0.0,
                     "improvement_from_start_pct": 100.0 * (1.0 - g_after / g0) if g0 > 0 else 0.0,
                     "heldout_gain": e["gain"], "heldout_gain_this_log": e["gain_by_log"].get(lg.log_id, 0.0),
                     "ambiguous_with": e["ambiguous_with"], "partial": partial,
                     **({"twin_of": e["twin_of"], "twin_evidence": e["twin_evidence"]} if "twin_of" in e else {})})
    return effs


def shape_params(e: dict) -> dict:
    """An effect's second parameter by name (``rc_polarisation``: ``{"tau_s": ...}``; a profiled one,
    ``gearbox_idle_loss_power``: ``{"exponent": k}``; else empty)."""
    c = CANDIDATES[e["id"]]
    if "shape" not in e or (c.shape is None and not c.profile):
        return {}
    return {c.shape[0].removeprefix(e["id"] + "_") if c.shape else "exponent": e["shape"]}


def _at_bound(eid: str, value: float) -> bool:
    """``value`` lies on a nonzero bound of candidate ``eid`` (within 1e-3 of its range)."""
    lo, hi = CANDIDATES[eid].bounds
    span = hi - lo
    return any(b != 0.0 and abs(value - b) < 1e-3 * span for b in (lo, hi))


def measurement_chain(lg: LogInputs, pred: dict) -> dict:
    """The log's measurement-chain nuisances with the final model: the BMS model chosen
    (:func:`rigenergy.study.discrepancy.chain.bms_model`) and the initial-SOC offset profiled out of
    the voltage (%-points, with its standard error)."""
    out = {"bms": dict(lg.bms or {})}
    if "soc" in lg.masks and "soc_coulomb" in pred:  # which BMS model the final model's SOC residual chose
        m = lg.masks["soc"]
        rc = lg.soc_bms[m] - pred["soc_coulomb"][0, m]
        rc = rc - rc.mean()
        rr = residuals(lg, {k: v[:1] for k, v in pred.items()})["soc"][0]
        out["bms"]["fitted_model"] = "coulomb" if np.allclose(rr, rc) else "reanchor"
    if "voltage" in lg.masks and "voltage_slope" in pred:
        m = lg.masks["voltage"]
        r = lg.voltage[m][None, :] - pred["voltage"][:1, m]
        _, d, se = profile_offset(r, np.ascontiguousarray(pred["voltage_slope"][:1, m]), lg.voltage_noise_V,
                                  soc0_window(lg))
        out.update({"soc0_offset_pct": float(d[0]), "soc0_offset_se_pct": float(se[0]),
                    "soc0_at_bound": bool(abs(d[0]) >= SOC0_BOUND_PCT - 1e-9)})
    return out


def findings(a: Analysis) -> dict:
    """The findings: per log the residuals before and after, regions, effects and a verdict; the
    named effects over all logs and the gap shrink."""
    settings, named = a.settings, a.named
    final = [predict(lg, a.steps[-1], ("voltage",)) for lg in a.logs]
    soc_models = [p["soc_model"][0] if "soc_model" in p else np.full(len(lg.t), np.nan) for p, lg in zip(final, a.logs)]
    out_logs = {}
    # the gap shrink is judged on every signal a named effect moves (a friction effect shows in the
    # closed-clutch torque even where the open-clutch speed stays within its effect-free range)
    moved = {sig for e in named for sig in CANDIDATES[e["id"]].signals}
    any_structured = False
    tot_before, tot_after, raw_before, raw_after = 0.0, 0.0, 0.0, 0.0
    for li, lg in enumerate(a.logs):
        sig_out, structured, terms = _signal_findings(a, li, soc_models[li], moved)
        for b0, b1, x0, x1 in terms:
            tot_before += b0
            tot_after += b1
            raw_before += x0
            raw_after += x1
        effs = _effect_findings(a, li, sig_out, bool(structured))
        if structured:
            verdict = "unexplained_residual"
            any_structured = True
        elif named:
            verdict = "explained"
        else:
            verdict = "no_missing_effect"
        summary = summary_sentences(sig_out, effs, verdict, a.rejected)
        src = lg.source or {"kind": "vehicle", "from": "default"}
        if src["kind"] == "bench":
            how = ("the manifest says so" if src["from"] == "manifest" else
                   f"detected: {100 * src['idle_charge_share']:.0f} % of its charge flows with the motor idle")
            summary = (f"Bench log ({how}): the measured current is an input; only the voltage and SOC "
                       f"residuals are used. " + summary)
        out_logs[lg.log_id] = {"signals": sig_out, "effects": effs, "verdict": verdict,
                               "structured_signals": structured, "source": src, "summary": summary,
                               "measurement_chain": measurement_chain(lg, final[li])}
    effects = [{"id": e["id"], "value": e["value"], "uncertainty": e["uncertainty"], "unit": EFFECTS[e["id"]].unit,
                "heldout_gain": e["gain"], "gain_by_signal": e["gain_by_signal"], "gain_by_log": e["gain_by_log"],
                "ambiguous_with": e["ambiguous_with"], "partial": any_structured or _at_bound(e["id"], e["value"]),
                "at_bound": _at_bound(e["id"], e["value"]), **shape_params(e),
                **({"twin_of": e["twin_of"], "twin_evidence": e["twin_evidence"]} if "twin_of" in e else {})}
               for e in named]
    verdict = "unexplained_residual" if any_structured else ("explained" if named else "no_missing_effect")
    if any(e["at_bound"] for e in effects):
        verdict = "unexplained_residual"
    shrink = 100.0 * (1.0 - math.sqrt(tot_after) / math.sqrt(tot_before)) if tot_before > 0 else 0.0
    # the same above the noise only (no effect-free floor): what a plain RMS comparison shows
    shrink_raw = 100.0 * (1.0 - math.sqrt(raw_after) / math.sqrt(raw_before)) if raw_before > 0 else 0.0
    return {"logs": out_logs, "effects": effects, "verdict": verdict, "gap_shrink_pct": shrink,
            "gap_shrink_above_noise_pct": shrink_raw,
            "candidates_scored": a.rounds, "rejected": a.rejected,
            "settings": {"margin": settings.margin, "n_blocks": settings.n_blocks, "ambiguity": settings.ambiguity,
                         "consistency": settings.consistency, "residual_threshold": dict(settings.residual_threshold),
                         "excess_floor": dict(settings.excess_floor), "candidates": list(settings.candidates)}}


def analyse(logs: list[tuple], settings: Settings = Settings()) -> dict:
    """Find, name and add: ``logs`` are (log id, cleaned table, vehicle). Returns the findings."""
    return findings(run_analysis(logs, settings))


def residual_series(a: Analysis) -> dict:
    """The residual series of every log before and after the named effects (what the residual
    figure plots): ``signals`` (all modelled, in order), ``units`` and per log its ``log_id``,
    ``end_s`` and {signal: {time_s, before, after}} for the signals it has."""
    logs = []
    for li, lg in enumerate(a.logs):
        res0, res1 = a.res_steps[0][li], a.res_steps[-1][li]
        series = {}
        for sig in res0:
            t = lg.t[:-1][lg.masks[sig]] if sig in ("torque", "lockup_speed") else lg.t[lg.masks[sig]]
            series[sig] = {"time_s": t, "before": res0[sig][0], "after": res1[sig][0]}
        logs.append({"log_id": lg.log_id, "end_s": float(lg.t[-1]), "residuals": series})
    return {"signals": SIGNALS, "units": dict(UNITS), "logs": logs}


# ----------------------------------------------------------------------------- sentences

#: plain-language magnitudes for the sentences (the others quote the effect's meaning)
PLAIN = {
    "capacity_fade": lambda m, u: f"{100 * (1 - m):.1f} +/- {100 * u:.1f} % of nominal capacity",
    "resistance_growth": lambda m, u: f"internal resistance {100 * (1 + m):.0f} +/- {100 * u:.0f} % of the table",
    "auxiliary_load": lambda m, u: f"an unmodelled constant consumer of {m / 1000:.2f} +/- {u / 1000:.2f} kW",
    "current_sensor_offset": lambda m, u: f"the logged current reads {m:.2f} +/- {u:.2f} A too high",
    "voltage_sensor_gain": lambda m, u: f"the logged voltage reads {100 * m:.2f} +/- {100 * u:.2f} % too high",
    "grade_bias": lambda m, u: f"the logged grade reads {m:.2f} +/- {u:.2f} %-points too high",
    "lockup_slip": lambda m, u: f"the engaged lockup clutch slips {100 * m:.2f} +/- {100 * u:.2f} %",
}
REGION_LABELS = {"soc_pct": ("SOC", "%"), "temperature_C": ("battery temperature", "degC"),
                 "current_A": ("battery current", "A"), "speed_kmh": ("speed", "km/h"), "grade_pct": ("grade", "%")}


def _where(reg: dict) -> str:
    """Where a region lies, in words."""
    k = reg["kind"]
    if k == "time":
        return f"between {reg['from']:.0f} s and {reg['to']:.0f} s"
    if k == "clutch_locked":
        return "with the lockup clutch " + ("closed" if reg["from"] > 0 else "open")
    if k == "standstill":
        return "at a standstill" if reg["from"] > 0 else "while driving"
    name, unit = REGION_LABELS.get(k, (k, ""))
    lo, hi = reg["from"], reg["to"]
    if lo <= -1e3 or (k == "temperature_C" and lo <= -40) or (k == "grade_pct" and lo <= -100):
        return f"for {name} below {hi:g} {unit}"
    if hi >= 1e3 or (k == "soc_pct" and hi > 100) or (k in ("temperature_C", "speed_kmh") and hi >= 50) or (
            k == "grade_pct" and hi >= 100):
        return f"for {name} above {lo:g} {unit}"
    return f"for {name} between {lo:g} and {hi:g} {unit}"


def _num(x, fmt: str) -> str:
    """``x`` formatted, or 'n/a' where it is missing (None or not a number)."""
    return format(x, fmt) if isinstance(x, (int, float)) and math.isfinite(x) else "n/a"


def summary_sentences(sig_out: dict, effs: list[dict], verdict: str, rejected: list[dict] = ()) -> str:
    """Sentences a person can act on."""
    parts = []
    worst = max(sig_out, key=lambda s: sig_out[s]["excess_before"]) if sig_out else None
    if worst is not None and sig_out[worst]["regions"]:
        reg = sig_out[worst]["regions"][0]
        direction = "higher" if reg["mean"] > 0 else "lower"
        parts.append(f"Measured {LABELS[worst]} is {direction} than modelled {_where(reg)} "
                     f"(by {abs(reg['mean']):.3g} {UNITS[worst]} on average).")
    for e in effs:
        sig = e["main_signal"]
        so = sig_out.get(sig) or {}
        alt = f" (ambiguous with {', '.join(e['ambiguous_with'])})" if e["ambiguous_with"] else ""
        m, u = e["params"]["magnitude"], e["uncertainty"]["magnitude"]
        fin = [float(x) if isinstance(x, (int, float)) else float("nan") for x in (m, u)]
        plain = PLAIN.get(e["id"], lambda m, u: f"{EFFECTS[e['id']].meaning}")(*fin)
        if "tau_s" in e["params"]:
            plain += f"; fitted time constant {_num(e['params']['tau_s'], '.0f')} s"
        if e.get("twin_of"):
            alt = (f" (ambiguous with {', '.join(e['ambiguous_with'])} in the shared signal; told apart from "
                   f"{e['twin_of'].replace('_', ' ')} by the signals only it moves, +{e['twin_evidence']:.3f} noise "
                   f"variances per sample)")
        text = (f"Best explained by {e['id'].replace('_', ' ')}: {_num(m, '.4g')} +/- {_num(u, '.2g')} "
                f"{e['params']['unit']} ({plain}){alt}.")
        if sig in LABELS and so.get("rms_before") is not None:
            # a named effect's main signal may have no samples in this log (then no RMS sentence)
            text += (f" RMS {LABELS[sig]} gap {_num(so.get('rms_before'), '.3g')} {UNITS[sig]} -> "
                     f"{_num((e.get('rms_after') or {}).get(sig), '.3g')} {UNITS[sig]} "
                     f"(noise {_num(so.get('noise_rms'), '.2g')}).")
        parts.append(text)
    if verdict == "no_missing_effect":
        parts.append("No missing effect: the residuals are at the noise level.")
    elif verdict == "unexplained_residual":
        parts.append("An unexplained residual remains" + (" after the named effects (partial explanation)." if effs else
                                                          ": no candidate explains it."))
        named = {e["id"] for e in effs}
        seen = set()
        for r in rejected:
            if r["reason"] != "inconsistent" or r["id"] in named or r["id"] in seen:
                continue
            seen.add(r["id"])
            helped = [LABELS[k] for k, g in r["gain_by_signal"].items() if g > 0]
            parts.append(f"The nearest candidate, {r['id'].replace('_', ' ')}, would fit the {' and '.join(helped)} but "
                         f"makes the {' and '.join(LABELS[k] for k in r['worse_signals'])} worse, so it is not named.")
    return " ".join(parts)
