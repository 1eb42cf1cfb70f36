"""Claims generated from the data: each lead sentence of the report computed from the results it
summarises, so that a sentence cannot say more than the numbers do.

Every function is pure: its inputs are the result dicts as the stages write them (or parts of
them), its output a dict with ``sentence`` (plain text, no HTML) and the flags that decided it.
The rules:

- **bound** (:func:`bound_claim`, :func:`gear_claims`): an optimum within 1 % of the bound's
  width of a bound is "at its upper (lower) bound", and the sentence says the bound, not the
  objective, decided it.
- **basin** (:func:`minima_claim`): "local minima" only when a basin test (restarts converging
  elsewhere, :func:`rigenergy.study.estimation.basins.basin_test`) found other basins; grid
  points lower than their neighbours along a flat valley are "one basin, a flat valley".
- **shrink** (:func:`shrink_claim`, :func:`discrepancy_signal_claims`): "explained" only when the
  gap shrank (RMS after below RMS before by more than ``min_shrink``) and what remains is at the
  noise level; a gap at the noise level before is "at noise level", one that did not shrink
  "not explained".
- **DDP narrative** (:func:`ddp_narrative`): what the optimal profile does relative to the speed
  limits (share of each section at its limit), whether the trip-time limit binds, against the
  constant-speed drive and the route's own drive, and the speed dips at section boundaries
  (``summary["boundaries"]``) with what the motor does in them.
- **scaling** (:func:`ranking_claim`): the configuration ranking under the configured
  motor-scaling law, the laws under which it changes, and its robustness share.
"""

from __future__ import annotations

from typing import Mapping, Sequence

LABELS = {"central": "central", "axle": "axle", "hub": "hub", "hub_planetary": "hub + planetary"}
SCALING_LABELS = {"length": "active length", "diameter": "diameter", "both": "length and diameter together"}


def _label(c: str) -> str:
    return LABELS.get(c, c)


def _num(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}g}"


# ----------------------------------------------------------------------------- bound

def bound_claim(name: str, value: float, bounds: Sequence[float], rtol: float = 0.01, digits: int = 4) -> dict:
    """Sentence on an optimum ``value`` of ``name`` within ``bounds``."""
    lo, hi = float(bounds[0]), float(bounds[1])
    tol = rtol * (hi - lo)
    where = "upper" if value >= hi - tol else "lower" if value <= lo + tol else None
    v, b = _num(value, digits), _num(hi if where == "upper" else lo, digits)
    if where:
        sentence = (f"The optimal {name} is {v}, at its {where} bound ({b}): the bound, not the objective, "
                    f"decides it; a wider range would move it further.")
    else:
        sentence = f"The optimal {name} is {v}, inside its bounds {_num(lo, digits)}-{_num(hi, digits)}."
    return {"sentence": sentence, "at_bound": where, "value": float(value), "bounds": [lo, hi]}


def gear_claims(gear_summary: Mapping) -> dict[str, dict]:
    """:func:`bound_claim` for every optimised configuration of ``results/gear/summary.json``."""
    out = {}
    for conf, c in gear_summary.get("configurations", {}).items():
        stage = c.get("stage", "ratio")
        out[conf] = bound_claim(f"{_label(conf)} {stage} ratio", float(c["ratio_optimal"]), c["bounds_2_29"])
    return out


# ----------------------------------------------------------------------------- basin

def minima_claim(basins: Mapping | None, grid_minima: int | None = None) -> dict:
    """Sentence on the minima of an objective map from a basin test (``basin_test``'s dict).
    Without a basin test nothing is claimed about local minima."""
    if basins is None:
        return {"sentence": "No basin test was run, so nothing is claimed about local minima.",
                "local_minima": None, "tested": False}
    n_other = int(basins["other_basins"])
    n_starts = len(basins["restarts"])
    if n_other == 0:
        flat = int(basins.get("same_valley", 0))
        tail = (f"; {flat} end elsewhere on the same flat valley floor, as low as the optimum" if flat else "")
        grid = (f" from the map's {grid_minima} grid minim{'um' if grid_minima == 1 else 'a'}" if grid_minima else "")
        runs = "the one local restart" if n_starts == 1 else f"all {n_starts} local restarts"
        sentence = (f"One basin: {runs}{grid} converge{'s' if n_starts == 1 else ''} to the optimum's valley{tail}. "
                    f"The map has no other local minimum.")
    else:
        objs = ", ".join(_num(b["objective"]) for b in basins["basins"])
        sentence = (f"{n_other} other local minim{'um' if n_other == 1 else 'a'}: of {n_starts} local restarts, "
                    f"some converge to separate basins (objective {objs} against {_num(basins['best_objective'])}).")
    return {"sentence": sentence, "local_minima": n_other, "tested": True}


# ----------------------------------------------------------------------------- shrink

def shrink_claim(name: str, rms_before: float, rms_after: float, noise_rms: float, min_shrink: float = 0.05,
                 noise_margin: float = 0.05, unit: str = "") -> dict:
    """Verdict on one gap: ``explained`` (shrank by more than ``min_shrink`` and is at the noise
    level, within ``noise_margin``, after), ``reduced`` (shrank, still above noise),
    ``at_noise_level`` (already at noise before), ``not_explained`` (did not shrink)."""
    u = f" {unit}" if unit else ""
    at_noise = lambda x: x <= noise_rms * (1 + noise_margin)  # noqa: E731
    shrank = rms_after < rms_before * (1 - min_shrink)
    if at_noise(rms_before) and not shrank:
        verdict = "at_noise_level"
        sentence = (f"{name}: already at the noise level ({_num(rms_before)}{u} against {_num(noise_rms)}{u}); "
                    f"nothing to explain.")
    elif shrank and at_noise(rms_after):
        verdict = "explained"
        sentence = f"{name}: explained, the gap shrank from {_num(rms_before)} to {_num(rms_after)}{u} (noise {_num(noise_rms)}{u})."
    elif shrank:
        verdict = "reduced"
        sentence = (f"{name}: reduced from {_num(rms_before)} to {_num(rms_after)}{u}, still above the noise "
                    f"({_num(noise_rms)}{u}); not explained.")
    else:
        verdict = "not_explained"
        above = 100 * (rms_after / noise_rms - 1) if noise_rms > 0 else float("inf")
        sentence = (f"{name}: not explained, the gap did not shrink ({_num(rms_before)} -> {_num(rms_after)}{u}) "
                    f"and is {above:.0f} % above the noise ({_num(noise_rms)}{u}).")
    return {"sentence": sentence, "verdict": verdict, "shrank": bool(shrank), "rms_before": float(rms_before),
            "rms_after": float(rms_after), "noise_rms": float(noise_rms)}


def discrepancy_signal_claims(findings: Mapping, labels: Mapping[str, str] | None = None) -> dict[str, dict[str, dict]]:
    """:func:`shrink_claim` per log and signal of ``results/discrepancy/findings.json``
    (``logs.<log>.signals.<signal>`` with ``rms_before``, ``rms_after``, ``noise_rms``, ``unit``)."""
    labels = labels or {}
    out: dict[str, dict[str, dict]] = {}
    for lid, log in findings.get("logs", {}).items():
        out[lid] = {}
        for s, v in log.get("signals", {}).items():
            if v.get("rms_before") is None or v.get("rms_after") is None or v.get("noise_rms") is None:
                continue
            out[lid][s] = shrink_claim(labels.get(s, s), float(v["rms_before"]), float(v["rms_after"]),
                                       float(v["noise_rms"]), unit=v.get("unit", ""))
    return out


# ----------------------------------------------------------------------------- DDP narrative

def _share_at_limit(sections) -> float | None:
    got = [(s["end_m"] - s["start_m"], s["at_limit_share"]) for s in sections if s.get("at_limit_share") is not None]
    if not got:
        return None
    return sum(length * share for length, share in got) / sum(length for length, _ in got)


_MOTOR = {"coasting": "coasts (the motor idles)", "driving": "drives", "braking": "brakes through the motor"}


def _dip_reason(b: Mapping) -> str:
    """Why a dip at a section boundary: what the motor does before and after it."""
    before, after = b.get("motor_before"), b.get("motor_after")
    down = b["grade_after_pct"] < b["grade_before_pct"]
    s = []
    if before and before == after:
        s.append(f"on both sides of it the vehicle {_MOTOR[before]}")
    else:
        if before:
            s.append(f"before it the vehicle {_MOTOR[before]}")
        if after:
            s.append(f"after it, it {_MOTOR[after]}")
    text = ", ".join(s) or "the motor state does not change"
    if down and before == "coasting":
        text += ("; the kinetic energy pays the rolling resistance and the steeper descent gives the speed back, "
                 "which is cheaper than braking that energy through motor, inverter and battery")
    elif not down and before in ("coasting", "braking"):
        text += "; the vehicle rolls off the climb rather than climb its last metres at speed"
    return text


def ddp_narrative(summary: Mapping, at_limit: float = 0.9, min_dip_kmh: float = 0.5) -> dict:
    """Sentences on a DDP optimum (``results/ddp/<case>/summary.json``): relation to the speed
    limits, the trip-time limit, the comparisons and the dips at section boundaries."""
    secs = summary["sections"]
    share = _share_at_limit(secs)
    sentences = []
    if share is not None and share >= at_limit:
        limits = ", ".join(f"{s['speed_limit_kmh']:.0f}" for s in secs if s.get("speed_limit_kmh"))
        lead = (f"The optimum drives at the speed limits: {100 * share:.0f} % of the route at its section's limit "
                f"({limits} km/h), because every second costs "
                f"the auxiliaries' power and no slower speed saves more than that.") if summary.get("auxiliaries", True) \
            else f"The optimum drives at the speed limits: {100 * share:.0f} % of the route at its section's limit."
        mode = "at_limits"
    else:
        parts = [f"{s['grade_pct']:+.0f} %: {s['mean_speed_kmh']:.1f} km/h" +
                 (f" (limit {s['speed_limit_kmh']:.0f})" if s.get("speed_limit_kmh") else "") for s in secs]
        lead = "The optimum drives below the speed limits where the motor map rewards it: " + "; ".join(parts) + "."
        mode = "below_limits"
        up = [s for s in secs if s["grade_pct"] > 0]
        down = [s for s in secs if s["grade_pct"] < 0]
        flat = [s for s in secs if s["grade_pct"] == 0]
        if flat and down:
            v_flat = min(s["mean_speed_kmh"] for s in flat)
            v_down = max(s["mean_speed_kmh"] for s in down)
            sentences.append(f"Downhill it drives {'faster' if v_down > v_flat else 'slower'} than on the flat "
                             f"({v_down:.1f} against {v_flat:.1f} km/h).")
        if flat and up:
            v_up = max(s["mean_speed_kmh"] for s in up)
            v_flat = min(s["mean_speed_kmh"] for s in flat)
            sentences.append(f"Uphill it drives {'faster' if v_up > v_flat else 'slower'} than on the flat "
                             f"({v_up:.1f} against {v_flat:.1f} km/h).")
    sentences.insert(0, lead)
    binds = bool(summary.get("time_limit_binds"))
    sentences.append(f"The trip-time limit {'binds (lambda = ' + _num(summary['lambda_W']) + ' W)' if binds else 'does not bind'}: "
                     f"{summary['trip_time_s']:.0f} s of {summary['max_trip_time_s']:.0f} s allowed." if summary.get("max_trip_time_s")
                     else f"No trip-time limit; the trip takes {summary['trip_time_s']:.0f} s.")
    cs, ref = summary.get("constant_speed"), summary.get("route_reference_drive")
    if cs:
        sentences.append(f"Against one constant speed in the same time ({cs['speed_kmh']:.1f} km/h"
                         f"{', capped at the limits' if cs.get('capped_at_limits') else ''}) it saves "
                         f"{1000 * cs['saving_kWh']:.1f} Wh ({cs['saving_pct']:.2f} %).")
    if ref:
        sentences.append(f"Against the route's own {ref['cruise_speed_kmh']:.0f} km/h drive it saves "
                         f"{ref['saving_kWh']:.2f} kWh ({ref['saving_pct']:.1f} %)"
                         + (", mostly by driving faster: the auxiliaries run for less time." if
                            summary["trip_time_s"] < 0.8 * ref["trip_time_s"] else "."))
    dips = [b for b in summary.get("boundaries", []) if b.get("dip_kmh", 0.0) >= min_dip_kmh]
    for b in dips:
        sentences.append(f"At {b['at_m']:.0f} m ({b['grade_before_pct']:+.0f} % to {b['grade_after_pct']:+.0f} %) the speed "
                         f"dips to {b['min_speed_kmh']:.1f} km/h, {b['dip_kmh']:.1f} km/h below the "
                         f"{b['reference_kmh']:.1f} km/h around it, over {b['dip_length_m']:.0f} m: " + _dip_reason(b) + ".")
    return {"sentences": sentences, "sentence": " ".join(sentences), "mode": mode, "share_at_limit": share,
            "time_limit_binds": binds, "dips": dips}


# ----------------------------------------------------------------------------- configuration ranking

def ranking_claim(summary: Mapping, cycle: str | None = None) -> dict:
    """The configuration ranking (``results/configurations/summary.json``) under the configured
    motor-scaling law, the laws under which it differs, and its robustness."""
    ms = summary["motor_scaling"]
    cycle = cycle or summary["cycles"][0]
    c = ms["cycles"][cycle]
    var = ms["variable"]
    rank = c["ranking"][var]
    rows = c["by_variable"][var]
    order = " < ".join(f"{_label(k)} {rows[k]['energy_kWh']:.2f}" for k in rank)
    eff = ", ".join(f"{_label(k)} {rows[k]['motor_efficiency']['motoring']:.2f}" for k in rank)
    others = [v for v in c["variables"] if v != var and c["ranking"][v] != rank]
    s = [f"On {cycle}, with the motors scaled through the {SCALING_LABELS.get(var, var)} (torque ~ D^2 L), the ranking is {order} kWh; "
         f"motor efficiency at the operating points {eff}."]
    if others:
        s.append("Scaled through the " + " or the ".join(SCALING_LABELS.get(v, v) for v in others) +
                 " instead, the order changes to " +
                 "; ".join(" < ".join(_label(k) for k in c["ranking"][v]) for v in others) + " respectively.")
    else:
        s.append("Every scaling law gives the same order.")
    rob = summary.get("robustness")
    if rob:
        win = max(rob["win_share"], key=rob["win_share"].get)
        s.append(f"Over {rob['samples']} sampled worlds (scaling law drawn among {', '.join(rob.get('motor_scaling_variables') or [var])}), "
                 f"{_label(win)} needs the least energy in {100 * rob['win_share'][win]:.0f} %, and the whole nominal ranking "
                 f"holds in {100 * rob['nominal_ranking_share']:.0f} %.")
    return {"sentence": " ".join(s), "ranking": rank, "variable": var, "changes_under": others}


# ----------------------------------------------------------------------------- reconciliation

def reconciliation_table(rec: Mapping) -> dict:
    """``results/design/reconciliation.json`` as a report table (plain text cells, to be escaped)
    with a lead sentence naming the reference and the sections that use the same model."""
    rows = []
    for r in rec["rows"]:
        m = r["model"]
        rows.append([r["section"], "-" if r["energy_kWh"] is None else f"{r['energy_kWh']:.2f} kWh",
                     f"{m['mass_kg']:.0f} kg", f"{m['pack_cells']}, {m['pack_kWh']:.1f} kWh",
                     "-" if r.get("gap_kWh") is None else f"{1000 * r['gap_kWh']:+.1f} Wh",
                     "; ".join(r["why"]) or ("reference" if r["section"] == rec["reference"] else "the same model")])
    same = [r["section"] for r in rec["rows"] if not r["why"] and r["section"] != rec["reference"]]
    sentence = (f"Every number of the boomer is reconciled against {rec['reference']}: "
                + (", ".join(same) + " use the same model" if same else "no other section uses the same model")
                + "; the others differ as listed.")
    log_rows = [[x["log"], f"{x['validation_voltage_rms_V']:.3f} V", f"{x['discrepancy_voltage_rms_before_V']:.3f} V",
                 f"{x['difference_V']:+.3f} V"] for x in rec.get("logs", [])]
    return {"sentence": sentence,
            "table": {"caption": "One boomer, many numbers: energy over the duty cycle, mass and pack per section, and "
                                 "why each differs from the reference (results/design/reconciliation.json)",
                      "header": ["Section", "Energy", "Mass", "Pack", "Gap to reference", "Why it differs"],
                      "rows": rows},
            "logs_table": {"caption": "Battery validation against the discrepancy stage's 'before' on the same log: "
                                      + (rec["logs"][0]["why"] if rec.get("logs") else ""),
                           "header": ["Log", "Validation voltage RMS", "Discrepancy RMS before", "Difference"],
                           "rows": log_rows} if log_rows else None}


__all__ = ["reconciliation_table", "bound_claim", "gear_claims", "minima_claim", "shrink_claim", "discrepancy_signal_claims",
           "ddp_narrative", "ranking_claim"]
