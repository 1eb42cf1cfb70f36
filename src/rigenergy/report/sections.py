"""Report sections of the data, validation, estimation, discrepancy and speed-optimisation stages.

Each builder reads its stage's result files and returns a plain dict the template renders
generically: ``anchor``, ``heading``, ``lead`` (one sentence of key numbers), ``paragraphs``,
``tables`` (:func:`rigenergy.report.tables.table`), ``figures`` (a grid of figures), ``tabs`` (one
panel of figures per log or case), ``open`` (whether the section starts open) and ``answers``
(``(key, text)`` lines of the summary at the top). Text is plain: the template escapes it.
Numbers go through :func:`rigenergy.report.numbers.num`. The design sections are in
:mod:`rigenergy.report.design`.
"""

from __future__ import annotations

import json
from pathlib import Path

from rigenergy.report import claims
from rigenergy.report.numbers import NBSP, num, plus_minus
from rigenergy.report.tables import Column as C
from rigenergy.report.tables import table

from rigenergy.study.discrepancy.criteria import CRITERIA, PYBAMM_CRITERION

#: The thesis' Table 4.1: method, objective, time, start/stop inertia, start/stop coulomb friction (normalised).
THESIS_TABLE_4_1 = [
    ("GA", "2.40 × 17⁻¹⁰ (sic)", "2 h 23 min", "500 / 283", "300 / 492"),
    ("GA", "2.40 × 17⁻¹⁰ (sic)", "2 h 30 min", "20 / 283", "10 / 492"),
    ("NLPQL", "3.8 × 10⁻⁶", "59 s", "500 / 466", "300 / 308"),
    ("NLPQL", "9.8 × 10⁻⁶", "64 s", "20 / 30", "10 / 10"),
]

#: how the report says which interval the estimation reports (estimation.model_error, docs/validation.md)
MODEL_ERROR_WORDS = {
    "hessian": "from the measurement noise alone", "lack_of_fit": "inflated by the fit's lack of fit",
    "cluster": "from the spread between open-clutch intervals (cluster sandwich)",
    "jackknife": "from a jackknife over open-clutch intervals",
    "max_lof_jackknife": "the wider of the lack-of-fit inflation and the jackknife over open-clutch intervals",
    "max_lof_cluster": "the wider of the lack-of-fit inflation and the spread between open-clutch intervals"}
#: how the report names the sources of evaluation logs
RIG_LABELS = {"own": "project's rig", "variant": "variant rig", "pybamm": "PyBaMM cells"}
PARAMETER_SYMBOLS = {"inertia_kgm2": "J", "coulomb_friction_Nm": "T_c", "viscous_friction_Nms_per_rad": "ν"}
#: an effect-free calibration gain below this (noise variances per sample) is reported as "no gain"
NO_GAIN = 1e-6

SIGNAL_LABELS = {"voltage": "battery voltage (V)", "soc": "SOC (%-points)", "current": "battery current (A)",
                 "torque": "motor torque (N m)", "motor_speed": "motor speed, clutch open (rad/s)",
                 "lockup_speed": "motor speed, lockup closed (rad/s)"}


def figure_key(path) -> str:
    """How the report names a figure file: its stem under results/figures, else '<dir>/<stem>'."""
    p = Path(path)
    return p.stem if p.parent.name == "figures" else f"{p.parent.name}/{p.stem}"


def fig(key: str, title: str, caption: str = "") -> dict:
    """A figure of a section: its key in the figure map, a short title above it and a caption."""
    return {"key": key, "title": title, "caption": caption}


def load(path):
    return json.loads(Path(path).read_text(encoding="utf-8"))


def maybe(path):
    return load(path) if path and Path(path).is_file() else None


def _by_log(paths, suffix: str) -> dict:
    """log id -> path for result files named <id><suffix>."""
    return {Path(p).name[: -len(suffix)]: p for p in paths}


# ----------------------------------------------------------------------------- data

def data_section(quality_files: dict) -> dict | None:
    """The logs and their quality records (ingest); starts collapsed."""
    if not quality_files:
        return None
    rows, tabs, total_s, dates = [], [], 0.0, []
    for lid, path in quality_files.items():
        q = load(path)
        dur = q["time"]["duration_s"]
        total_s += dur
        tot = q["totals"]
        rows.append([lid, q.get("description", ""), q["rows"]["read"], dur / 60,
                     q["rows"]["exact_duplicates_removed"] + q["rows"]["conflicting_duplicates_removed"],
                     q["gaps"]["found"], q["gaps"]["interpolated"], q["segments"]["count"],
                     tot["grid_points_interpolated"], tot["empty_cells"], tot["outlier_grid_points"]])
        tabs.append({"label": lid, "figures": [fig(f"{lid}_quality", f"Data quality of log {lid}",
                                                   "Signals over time with gaps, interpolated and flagged samples "
                                                   "marked.")]})
        dates += [line.split("start_time:", 1)[1].strip()[:10] for line in q.get("metadata_lines", [])
                  if "start_time:" in line]
    dates.sort()
    when = f" recorded {dates[0]}" + (f" to {dates[-1]}" if dates[-1] != dates[0] else "") if dates else ""
    lead = (f"{num(len(rows), 'count')} logs{when}, {num(total_s / 3600, 'ratio')} h in all, were read, checked and "
            "put on a uniform grid; every dropped, interpolated or flagged value is counted below. The shipped logs "
            "are synthetic, from the documented virtual test rig (data/raw/README.md).")
    cols = [C("Log", code=True), C("What"), C("Rows read", "count"), C("Duration", "duration_min"),
            C("Duplicates removed", "count"), C("Gaps", "count"), C("Gaps interpolated", "count"),
            C("Segments", "count"), C("Grid points interpolated", "count"), C("Empty cells", "count"),
            C("Outliers flagged", "count")]
    return {"anchor": "data", "heading": "Test logs and their quality", "lead": lead, "open": False,
            "tables": [table("ingest_quality", "Ingest quality records", cols, rows,
                             source="results/logs/<id>.quality.json")], "tabs": tabs}


# ----------------------------------------------------------------------------- validation and estimation

def battery_section(files: dict) -> dict | None:
    """Battery validation per log: the worst log leads, one tab of figures per log."""
    if not files:
        return None
    rows, tabs, worst = [], [], None
    for lid, path in files.items():
        s = load(path)
        gap = s["largest_gap_window_s"]
        rows.append([lid, s["voltage_rms_V"], s["voltage_max_abs_V"], s["voltage_max_abs_pct"], s["voltage_mean_V"],
                     s["soc_rms_pct"], s["soc_end_residual_pct"], gap[0] / 60, gap[1] / 60,
                     s["voltage_trend_V_per_h"], s["soc_trend_pct_per_h"]])
        tabs.append({"label": lid, "figures": [fig(f"battery_validation_{lid}", f"Battery validation on {lid}",
                                                   "Measured against model voltage and SOC with the residuals "
                                                   "(thesis Figures 4.2-4.5).")]})
        if worst is None or s["voltage_max_abs_pct"] > worst[1]["voltage_max_abs_pct"]:
            worst = (lid, s)
    lid, s = worst
    lead = (f"Driven by the measured current and temperature, the nominal battery model is within "
            f"{num(s['voltage_max_abs_pct'], 'pct')} of the measured pack voltage at worst (log {lid}; the thesis: "
            f"“at largest 6 %”), but the measured voltage is systematically lower "
            f"({num(-s['voltage_mean_V'], 'voltage_V')} on average there, the gap widening by "
            f"{num(-s['voltage_trend_V_per_h'], 'trend_V_per_h')}) and the SOC drifts apart by "
            f"{num(abs(s['soc_end_residual_pct']), 'pct_points')} over the drive: the shipped rig's battery is aged, "
            "like the thesis' physical machine (4.1.2).")
    cols = [C("Log", code=True), C("Voltage RMS", "voltage_V"), C("Voltage max |error|", "voltage_V"),
            C("Voltage max |error| in %", "pct_fine"), C("Mean residual", "voltage_V"), C("SOC RMS", "pct_points"),
            C("SOC residual at end", "pct_points"), C("Largest gap from", "duration_min"),
            C("Largest gap to", "duration_min"), C("Voltage gap trend", "trend_V_per_h"),
            C("SOC gap trend", "trend_pct_points_per_h")]
    answer = (f"Battery model: voltage within {num(s['voltage_max_abs_pct'], 'pct')} at worst (thesis: at largest "
              f"6 %), SOC drift {num(abs(s['soc_end_residual_pct']), 'pct_points')} (log {lid}).")
    return {"anchor": "battery", "heading": "Battery validation", "lead": lead, "tabs": tabs,
            "answers": [("validation", answer)],
            "tables": [table("battery_validation", "Battery validation per log; residual = measured − model", cols,
                             rows, source="results/validation/battery/<id>.json")]}


def _estimation_tables(r, times) -> list[dict]:
    rows = []
    for run in r["table"]:
        key = (run["method"], tuple(run["start"]) if run["start"] else None)
        start = [None, None, None] if run["start"] is None else list(run["start"])
        rows.append([run["method"], "random population" if run["start"] is None else "given", *start, *run["params"],
                     run["objective"], times.get(key), run["evaluations"]])
    cols = [C("Method"), C("Start"), C("Start J", "value", "kg m²"), C("Start T_c", "value", "N m"),
            C("Start ν", "value", "N m s/rad"), C("Final J", "objective", "kg m²"), C("Final T_c", "objective", "N m"),
            C("Final ν", "objective", "N m s/rad"), C("Objective", "objective", "(rad/s)²"),
            C("Wall time", "time_s", timing=True), C("Evaluations", "count")]
    ours = table("estimation_table_4_1", "Our Table 4.1: start and final values of J, T_c and ν per method", cols,
                 rows, source="results/estimation/transmission.json")
    thesis = table("thesis_table_4_1", "The thesis' Table 4.1 (AMESim, normalised units)",
                   [C("Method"), C("Objective"), C("Time"), C("Start / stop inertia"),
                    C("Start / stop coulomb friction")], THESIS_TABLE_4_1, collapsed=True)
    return [ours, thesis]


def _agreement(runs) -> str:
    """Whether the methods of Table 4.1 end in the same optimum (objectives within 1 %)."""
    objectives = [run["objective"] for run in runs]
    spread = max(objectives) / min(objectives) - 1.0 if objectives and min(objectives) > 0 else float("inf")
    methods = ", ".join(dict.fromkeys(run["method"] for run in runs))
    if spread <= 0.01:
        return (f"Every run ({methods}) ends in the same optimum: the final objectives differ by "
                f"{num(spread, 'share')} at most.")
    return f"The runs ({methods}) end in different optima: the final objectives differ by up to {num(spread, 'share')}."


def _coverage_table(coverage_file) -> tuple[str, dict] | None:
    """How often the 95 % intervals held the truth on rig logs of drawn truth (results/estimation/
    coverage.json): a sentence and a table per rig and parameter."""
    cov = maybe(coverage_file) if coverage_file else None
    if not cov:
        return None
    rows = [[RIG_LABELS.get(rig, rig), PARAMETER_SYMBOLS.get(k, k), p["covered"], p["cases"], p["coverage_pct"] / 100.0,
             p["mean_abs_error"], p.get("within_10_pct"), p.get("within_25_pct"), p["mean_half_width"]]
            for rig, r in cov["rigs"].items() for k, p in r["parameters"].items()]
    said = "; ".join(f"{RIG_LABELS.get(rig, rig)} {num(r['coverage_pct'] / 100.0, 'share')} of "
                     f"{num(sum(p['cases'] for p in r['parameters'].values()), 'count')} intervals"
                     for rig, r in cov["rigs"].items())
    how = MODEL_ERROR_WORDS.get(cov["model_error"], cov["model_error"])
    sentence = (f"Do the intervals hold the truth? On rig logs of known, drawn truth ({num(cov['seeds'], 'count')} "
                f"cases per rig; intervals {how}), the share of 95 % intervals that held the truth: {said} (goal "
                f"{cov['goal_coverage_pct']:g} %).")
    return sentence, table("estimation_coverage", "Coverage of the 95 % intervals on rig logs of drawn truth "
                           "(errors and half-widths relative to the truth)",
                           [C("Rig"), C("Parameter"), C("Covered", "count"), C("Cases", "count"),
                            C("Coverage", "share"), C("Mean |error|", "share"), C("Within 10 %", "count"),
                            C("Within 25 %", "count"), C("Mean half-width", "share")],
                           rows, source="results/estimation/coverage.json")


def estimation_section(transmission_file, timings_file=None, coverage_file=None) -> dict | None:
    """Transmission estimation: the estimate, our Table 4.1 beside the thesis', and (when computed)
    the coverage of its intervals."""
    r = maybe(transmission_file)
    if not r:
        return None
    times = {}
    if timings_file and Path(timings_file).is_file():
        for t in load(timings_file)["runs"]:
            times[(t["method"], tuple(t["start"]) if t["start"] else None)] = t["wall_time_s"]
    est, std = r["estimate"], r["std"]
    vtxt = "".join(f" On {v['log']}, a drive on another day, the estimate gives {num(v['rms_rpm_estimate'], 'speed_rpm')} "
                   f"RMS against {num(v['rms_rpm_nominal'], 'speed_rpm')} with the vehicle file's values."
                   for v in r.get("validation", []))
    other = [m.get("other_basins", 0) for m in r["maps"]]
    pairs = [" and ".join(PARAMETER_SYMBOLS.get(k, k) for k in m.get("pair", ())) for m in r["maps"]]
    # "local minima" only where the basin test (restarts from the grid minima) finds them
    tested = [claims.minima_claim(m.get("basins"), m.get("local_minima")) for m in r["maps"]]
    # one sentence (or two) per parameter pair: each claim ends with its own full stop
    basins = " ".join(f"{'Around the estimate, over' if i == 0 else 'Over'} {pair}: {c['sentence']}"
                      for i, (pair, c) in enumerate(zip(pairs, tested)))
    if all(c["tested"] for c in tested) and not any(other):
        basins += (" So the local optimum the thesis' NLPQL found from one start (Table 4.1) is not a property "
                   "of this formulation: restricted to the open-clutch intervals the problem is identifiable.")
    lead = (f"From the open-clutch intervals of {', '.join(r['fit_logs'])}: inertia J = "
            f"{plus_minus(est['inertia_kgm2'], std['inertia_kgm2'], 'kg m²')}, coulomb friction T_c = "
            f"{plus_minus(est['coulomb_friction_Nm'], std['coulomb_friction_Nm'], 'N m')}, viscous friction ν = "
            f"{plus_minus(est['viscous_friction_Nms_per_rad'], std['viscous_friction_Nms_per_rad'], 'N m s/rad')} "
            "at the motor shaft (one standard "
            f"error); the motor-speed RMS error falls from {num(r['rms_rpm_nominal'], 'speed_rpm')} to "
            f"{num(r['rms_rpm'], 'speed_rpm')}.{vtxt}")
    paras = [
        _agreement(r["table"]) + " " + basins,
        "Correlation of the estimates (J, T_c, ν): " + "; ".join(" ".join(f"{c:+.2f}".replace("-", "−") for c in row)
                                                                for row in r["correlation"])
        + ". Coulomb and viscous friction are the most confounded pair, as expected: both shift the converter's "
        "equilibrium speed.",
        "Wall times are of this run on this machine (results/estimation/timings.json); the thesis' AMESim runs took "
        "2 h 23 min (GA) and 59 s (NLPQL). Its objective values are normalised and not comparable with ours "
        "(mean squared speed error in (rad/s)²).",
    ]
    answer = (f"Transmission estimate: motor-speed RMS error {num(r['rms_rpm_nominal'], 'speed_rpm')} → "
              f"{num(r['rms_rpm'], 'speed_rpm')} (the thesis reports only normalised objectives).")
    tables = _estimation_tables(r, times)
    coverage = _coverage_table(coverage_file)
    if coverage:
        paras.insert(1, coverage[0])
        tables = [*tables, coverage[1]]
    return {"anchor": "estimation", "heading": "Transmission parameter estimation", "lead": lead, "paragraphs": paras,
            "answers": [("validation", answer)], "tables": tables,
            "figures": [fig("transmission_convergence", "Convergence of every method",
                            "Objective and each parameter per evaluation (thesis Figures 4.7-4.12)."),
                        fig("transmission_objective_map", "The objective around the estimate",
                            "Over two parameter pairs."),
                        fig("transmission_speed_fit", "Measured against simulated motor speed",
                            "With the vehicle file's and the estimated parameters (thesis Figures 4.6 and 4.13).")]}


def torque_converter_section(files: dict) -> dict | None:
    """Torque-converter validation per log."""
    if not files:
        return None
    rows, tabs, loaded = [], [], {}
    for lid, path in files.items():
        s = loaded[lid] = load(path)
        rows.append([lid, len(s["intervals"]), s["samples"], s["pump_rms_rpm"], s["pump_max_abs_rpm"],
                     s["turbine_rms_rpm"], s["turbine_max_abs_rpm"]])
        tabs.append({"label": lid, "figures": [fig(f"torque_converter_{lid}", f"Torque converter on {lid}",
                                                   "Pump and turbine speed, measured and modelled, with the clutch "
                                                   "open (thesis Figure 4.14).")]})
    pump = max(s["pump_rms_rpm"] or 0.0 for s in loaded.values())
    turbine = max(s["turbine_rms_rpm"] or 0.0 for s in loaded.values())
    logs = "every log" if len(loaded) > 1 else "the log"
    lead = (f"Integrated forward from the measured motor torque wherever the lockup clutch is open and the motor "
            f"drives, the converter model follows the measured pump speed within {num(pump, 'speed_rpm')} RMS and "
            f"the turbine speed within {num(turbine, 'speed_rpm')} RMS on {logs} (the thesis judged its match "
            "“very well” from a figure).")
    cols = [C("Log", code=True), C("Intervals", "count"), C("Samples", "count"), C("Pump RMS", "speed_rpm"),
            C("Pump max", "speed_rpm"), C("Turbine RMS", "speed_rpm"), C("Turbine max", "speed_rpm")]
    answer = (f"Torque converter: pump within {num(pump, 'speed_rpm')} RMS, turbine within "
              f"{num(turbine, 'speed_rpm')} RMS (thesis: “very well”, from a figure).")
    return {"anchor": "torque-converter", "heading": "Torque converter validation", "lead": lead, "tabs": tabs,
            "answers": [("validation", answer)],
            "tables": [table("torque_converter_validation", "Errors on the open, driving intervals", cols, rows,
                             source="results/validation/torque_converter/<id>.json")]}


def stage_sections(quality=(), battery=(), transmission=None, timings=None, torque_converter=(),
                   coverage=None) -> list[dict]:
    """The sections of the stages before the duty-cycle breakdown, in DAG order (missing ones left out)."""
    return [s for s in (data_section(_by_log(quality, ".quality.json")), battery_section(_by_log(battery, ".json")),
                        estimation_section(transmission, timings, coverage),
                        torque_converter_section(_by_log(torque_converter, ".json"))) if s]


# ----------------------------------------------------------------------------- discrepancy

def _by_rig(ev: dict) -> dict:
    """The evaluation's scores per source of logs in the order of :data:`RIG_LABELS` (an older file
    without ``rigs``: the own rig's top-level scores)."""
    rigs = ev.get("rigs") or {"own": ev}
    return {r: rigs[r] for r in sorted(rigs, key=lambda r: list(RIG_LABELS).index(r) if r in RIG_LABELS else 99)}


def _evaluation_table(ev: dict | None) -> dict | None:
    """The acceptance criteria per source of logs (evaluation.json ``rigs``; an older file without it:
    the own rig's ``targets``): the share of cases meeting each criterion and their number; a rig
    a criterion does not apply to shows '–' (PyBaMM's cells have their own criterion)."""
    if not ev:
        return None
    rigs = {r: sc["targets"] for r, sc in _by_rig(ev).items()}
    crit = [(key, label, kinds, target, [r for r in rigs if r != "pybamm"]) for key, label, kinds, target in CRITERIA]
    if "pybamm" in rigs:
        key, label, target = PYBAMM_CRITERION
        crit.append((key, label, tuple(rigs["pybamm"].get("counts") or ()), target, ["pybamm"]))
    rows = []
    for key, label, kinds, target, applies in crit:
        row = [label, "all" if target == 100 else f"≥{NBSP}{target}{NBSP}%"]
        for r, t in rigs.items():
            n = sum((t.get("counts") or {}).get(k, 0) for k in kinds) if r in applies else 0
            share = t.get(key) / 100.0 if r in applies and t.get(key) is not None else None
            row += [share, n or None]
        rows.append(row)
    cols = [C("Criterion"), C("Target")]
    for r in rigs:
        cols += [C(f"Achieved, {RIG_LABELS.get(r, r)}", "share"), C(f"Cases, {RIG_LABELS.get(r, r)}", "count")]
    med = ", ".join(f"{RIG_LABELS.get(r, r)} {num(t['magnitude_error_median'], 'share')}"
                    for r, t in rigs.items() if t.get("magnitude_error_median") is not None)
    return table("discrepancy_evaluation", "Evaluation on logs with known hidden effects, per source of the logs "
                 "(the project's rig; the variant rig, whose physics, BMS and logger this model does not share; "
                 f"PyBaMM cells); median magnitude error where named right: {med or 'none named'}", cols, rows,
                 source="results/discrepancy/evaluation.json")


def _evaluation_sentence(ev: dict | None) -> str | None:
    """One sentence per source of logs: the criteria it meets and those it misses (with the figure)."""
    if not ev:
        return None
    parts = []
    for r, sc in _by_rig(ev).items():
        t = sc["targets"]
        crit = [(k, lab, tg) for k, lab, _, tg in CRITERIA] if r != "pybamm" else [PYBAMM_CRITERION]
        scored = [(lab, t[k], tg) for k, lab, tg in crit if t.get(k) is not None]
        missed = [f"{lab} {num(v / 100.0, 'share')} (target {tg} %)" for lab, v, tg in scored if v < tg]
        met = len(scored) - len(missed)
        label = RIG_LABELS.get(r, r)
        parts.append(f"{label[0].upper()}{label[1:]}: {met} of {len(scored)} criteria met"
                     + (f"; missed: {'; '.join(missed)}" if missed else ""))
    return "Evaluation on logs with known hidden effects. " + ". ".join(parts) + "."


def _rejected_paragraph(f) -> str | None:
    rej = {}
    for r in f.get("rejected") or []:
        rej.setdefault(r["id"], r)
    if not rej:
        return None
    why = {"inconsistent": lambda r: "made the " + ", ".join(SIGNAL_LABELS.get(k, k).split(" (")[0]
                                                           for k in r["worse_signals"]) + " worse on held-out data",
           "at_noise_level": lambda r: "would only fit residuals already at their effect-free level"}
    return "Candidates considered and not named: " + "; ".join(
        f"{i} (held-out gain {num(r['gain'], 'noise_variances')}, {why[r['reason']](r)})" for i, r in rej.items()) + "."


def discrepancy_section(findings_file, truth_note: str = "", evaluation_file=None) -> dict | None:
    """What the model misses (results/discrepancy/findings.json), per log and overall."""
    f = maybe(findings_file)
    if not f:
        return None
    eff_rows = [[e["id"], e["value"], e["uncertainty"], e["unit"], e["heldout_gain"], ", ".join(e["gain_by_signal"]),
                 ", ".join(e["ambiguous_with"]) or "none", "yes" if e["partial"] else "no"] for e in f["effects"]]
    # each signal's verdict from its own gap: "explained" only where it shrank to the noise level
    said = claims.discrepancy_signal_claims(f)
    words = {"explained": "explained", "reduced": "reduced, still above noise", "at_noise_level": "at the noise level",
             "not_explained": "not explained"}
    sig_rows = [[lid, SIGNAL_LABELS.get(s, s), v.get("rms_before"), v.get("rms_after"), v.get("noise_rms"),
                 words[said[lid][s]["verdict"]] if s in said.get(lid, {}) else "–"]
                for lid, log in f["logs"].items() for s, v in log["signals"].items()]
    names = ", ".join(f"{e['id']} ({num(e['value'], 'value', e['unit'])})" for e in f["effects"]) or "no missing effect"
    verdict = {"explained": "explained", "no_missing_effect": "no missing effect",
               "unexplained_residual": "an unexplained residual remains"}.get(f["verdict"], f["verdict"])
    cal = f.get("calibration") or {}
    if cal.get("seeds"):
        on = f"on {num(len(cal['seeds']), 'count')} effect-free rig logs"
        seen = (f"{on} no candidate gained anything (largest gain below 10⁻⁶), so the configured margin applies"
                if cal["largest_gain"] < NO_GAIN else
                f"{on} no candidate gained more than {num(cal['largest_gain'], 'noise_variances')}; the margin is "
                "at least twice that")
        how = (f"by more than the margin of {num(cal['margin'], 'value')} noise variances per sample ({seen}, "
               "results/discrepancy/calibration.json)")
    else:
        how = "by more than the built-in margin (docs/discrepancy.md)"
    lead = (f"Verdict: {verdict}. The model misses {names}; with them added the residual gap above the effect-free "
            f"level shrinks by {num(f['gap_shrink_pct'], 'pct')}. The thesis guessed at battery ageing for its "
            "faster-falling voltage and drifting SOC (4.1.2) but could not test the guess; here each named effect "
            f"beat “no missing effect” on held-out time blocks {how}, and made no other signal worse.")
    first = next(iter(f["logs"].values()))
    paras = [p for p in (first.get("summary", ""), truth_note, _rejected_paragraph(f)) if p]
    tables = [table("discrepancy_effects", "Named effects in order (model patch results/discrepancy/model_patch.yaml)",
                    [C("Effect", code=True), C("Fitted value", "value", ""), C("Uncertainty", "value", ""), C("Unit"),
                     C("Held-out gain", "noise_variances", "noise variances"), C("Evidence in"),
                     C("Ambiguous with"), C("Partial")], eff_rows, source="results/discrepancy/findings.json"),
              table("discrepancy_residuals", "RMS residual per log and signal before and after, against the noise "
                    "level estimated from the data (each in the signal's unit)",
                    [C("Log", code=True), C("Signal"), C("RMS before", "residual", ""), C("RMS after", "residual", ""),
                     C("Noise RMS", "residual", ""), C("Verdict")], sig_rows,
                    source="results/discrepancy/findings.json", collapsed=True)]
    figures = [fig("discrepancy_residuals", "Residuals before and after the named effects"),
               fig("discrepancy_waterfall", "RMS gap per signal after each added effect")]
    ev = maybe(evaluation_file) if evaluation_file else None
    evaluation = _evaluation_table(ev)
    if evaluation:
        tables.append(evaluation)
        paras.append(_evaluation_sentence(ev))
        figures.append(fig("discrepancy_evaluation", "Evaluation: true effect against the first named effect"))
    answer = (f"Discrepancy: {verdict}; the model misses {names}; the gap above the effect-free level shrinks by "
              f"{num(f['gap_shrink_pct'], 'pct')}.")
    return {"anchor": "discrepancy", "heading": "Discrepancy: what the model misses", "lead": lead,
            "paragraphs": paras, "tables": tables, "figures": figures, "answers": [("discrepancy", answer)]}


# ----------------------------------------------------------------------------- speed optimisation

def _ddp_speeds(s) -> str:
    """How an optimum drives: its mean speed uphill, on the flat and downhill, against the thesis (4.6)."""
    by = {}
    for sec in s.get("sections", ()):
        kind = "uphill" if sec["grade_pct"] > 0.5 else "downhill" if sec["grade_pct"] < -0.5 else "on the flat"
        length, time_s = by.get(kind, (0.0, 0.0))
        by[kind] = (length + sec["end_m"] - sec["start_m"], time_s + sec["time_s"])
    speed = {k: 3.6 * length / t for k, (length, t) in by.items() if t > 0}
    text = "it drives " + ", ".join(f"{num(v, 'ratio', 'km/h')} {k}" for k, v in speed.items()) + " (section means)"
    limit = (f"; the time limit binds (trip {num(s['trip_time_s'], 'time_s')})" if s["time_limit_binds"] else
             f"; the time limit does not bind (trip {num(s['trip_time_s'], 'time_s')} of "
             f"{num(s.get('max_trip_time_s'), 'time_s')} allowed)"
             + (": with the auxiliary load counted every second costs energy, so it keeps to the speed limits"
                if s.get("auxiliaries") else ""))
    if "downhill" in speed and "on the flat" in speed:
        faster = speed["downhill"] > speed["on the flat"] * 1.02
        limit += ("; faster downhill than on the flat, as the thesis found (4.6)." if faster else
                  "; no faster downhill than on the flat, unlike the thesis' case (4.6).")
    else:
        limit += "."
    return text + limit


DDP_FIGURES = (("speed", "Speed and slope over distance", ""),
               ("limits", "Power, torque and acceleration against their limits", "Thesis Figures 4.26-4.28."),
               ("efficiency_map", "Operating points on the efficiency map", "Thesis Figure 4.31."),
               ("comparison", "Against constant speed in the same time", ""))


def ddp_section(summary_files, figures=()) -> dict | None:
    """Speed-trajectory optimisation (results/ddp/<case>/summary.json): every case in one table, one tab per case."""
    cases = {Path(p).parent.name: load(p) for p in summary_files}
    if not cases:
        return None
    rows = []
    for case, s in sorted(cases.items()):
        cs, ref = s.get("constant_speed") or {}, s.get("route_reference_drive") or {}
        rows.append([case, s["vehicle"], s["n_gears"], s["energy_kWh"], s["trip_time_s"], s["lambda_W"],
                     "binds" if s["time_limit_binds"] else "does not bind",
                     1000 * cs["saving_kWh"] if cs.get("saving_kWh") is not None else None, cs.get("saving_pct"),
                     ref.get("saving_pct"), s["soc_start_pct"], s["soc_end_pct"]])
    first = cases.get("boomer") or next(iter(cases.values()))
    cs = first.get("constant_speed") or {}
    saving = (f"{num(1000 * cs.get('saving_kWh', 0), 'energy_Wh')} ({num(cs.get('saving_pct', 0), 'pct_fine')}) less "
              "than driving the same route at constant speed in the same time")
    if "sections" in first:  # what the optimum does against the limits and the reference drives, and why it dips
        lead = (f"On {first['route']} the optimal speed trajectory of the boomer takes "
                f"{num(first['energy_kWh'], 'energy_kWh')}. " + claims.ddp_narrative(first)["sentence"])
    else:
        lead = (f"On {first['route']} the optimal speed trajectory of the boomer takes "
                f"{num(first['energy_kWh'], 'energy_kWh')}, {saving}: {_ddp_speeds(first)}")
    binding = next((name for name, c in sorted(cases.items()) if c is not first and c["time_limit_binds"]
                    and c["vehicle"] == first["vehicle"]), None)
    if binding and not first["time_limit_binds"]:
        lead += f" In case {binding}: {_ddp_speeds(cases[binding])}"
    have = {figure_key(p) for p in figures}
    tabs = [{"label": case, "figures": [fig(f"{case}/{name}", title, cap) for name, title, cap in DDP_FIGURES
                                        if f"{case}/{name}" in have]} for case in sorted(cases)]
    cols = [C("Case", code=True), C("Vehicle", code=True), C("Gears", "count"), C("Energy", "energy_kWh"),
            C("Trip time", "time_s"), C("Time-limit multiplier", "multiplier_W"), C("Time limit"),
            C("Saving vs constant speed", "energy_Wh"), C("Saving vs constant speed in %", "pct_fine"),
            C("Saving vs the route's 5 km/h drive", "pct"), C("SOC start", "pct"), C("SOC end", "pct")]
    return {"anchor": "ddp", "heading": "Speed optimisation by dynamic programming", "lead": lead, "open": False,
            "answers": [("ddp", f"Speed optimisation (boomer on {first['route']}): {saving}.")],
            "paragraphs": ["Each case's objective, limits and grid are in config/config.yaml (ddp) and "
                           "results/ddp/<case>/summary.json; docs/ddp.md compares the findings with the thesis case "
                           "by case, including where they differ."],
            "tabs": [t for t in tabs if t["figures"]],
            "tables": [table("ddp_cases", "Speed-optimisation cases", cols, rows,
                             source="results/ddp/<case>/summary.json")]}
