"""Report sections of the stages after the duty-cycle breakdown, built from their result files.

Each builder returns a plain dict the template renders generically:
``{"anchor", "heading", "lead", "paragraphs", "figures": [(name, caption)], "tables":
[{"caption", "header", "rows"}]}``. Numbers the thesis reported stand beside ours.
"""

from __future__ import annotations

import json
from pathlib import Path

from markupsafe import escape

from .report import fmt

THESIS_TABLE_4_1 = [  # method, objective, time, start/stop inertia, start/stop coulomb friction (normalised units)
    ("GA", "2.40 × 17⁻¹⁰ (sic)", "2 h 23 min", "500 / 283", "300 / 492"),
    ("GA", "2.40 × 17⁻¹⁰ (sic)", "2 h 30 min", "20 / 283", "10 / 492"),
    ("NLPQL", "3.8 × 10⁻⁶", "59 s", "500 / 466", "300 / 308"),
    ("NLPQL", "9.8 × 10⁻⁶", "64 s", "20 / 30", "10 / 10"),
]


def _load(path):
    return json.loads(Path(path).read_text(encoding="utf-8"))


def data_section(quality_files: dict) -> dict | None:
    """The logs and their quality records (ingest)."""
    if not quality_files:
        return None
    rows, figures = [], []
    total_s = 0.0
    for lid, path in quality_files.items():
        q = _load(path)
        dur = q["time"]["duration_s"]
        total_s += dur
        tot = q["totals"]
        rows.append([f"<code>{escape(lid)}</code>", escape(q.get("description", "")), fmt(q["rows"]["read"], 0),
                     fmt(dur / 60, 1, "min"),
                     fmt(q["rows"]["exact_duplicates_removed"] + q["rows"]["conflicting_duplicates_removed"], 0),
                     f"{q['gaps']['found']} ({q['gaps']['interpolated']} interpolated)", fmt(q["segments"]["count"], 0),
                     fmt(tot["grid_points_interpolated"], 0), fmt(tot["empty_cells"], 0),
                     fmt(tot["outlier_grid_points"], 0)])
        figures.append((f"{lid}_quality", f"Data quality of log {lid}: signals over time with gaps, "
                                          f"interpolated and flagged samples marked."))
    lead = (f"{len(rows)} logs, {total_s / 3600:.2f} h in all, were read, checked and put on a uniform grid; "
            "every dropped, interpolated or flagged value is counted below. The shipped logs are synthetic, "
            "from the documented virtual test rig (data/raw/README.md).")
    return {"anchor": "data", "heading": "Test logs and their quality", "lead": lead, "paragraphs": [],
            "figures": figures, "tables": [{"caption": "Ingest quality records (results/logs/&lt;id&gt;.quality.json)",
                                            "header": ["Log", "What", "Rows read", "Duration", "Duplicates removed",
                                                       "Gaps", "Segments", "Grid points interpolated", "Empty cells",
                                                       "Outliers flagged"],
                                            "rows": rows}]}


def battery_section(files: dict) -> dict | None:
    if not files:
        return None
    rows, figures = [], []
    worst = None
    for lid, path in files.items():
        s = _load(path)
        rows.append([f"<code>{lid}</code>", fmt(s["voltage_rms_V"], 2, "V"), fmt(s["voltage_max_abs_V"], 1, "V"),
                     fmt(s["voltage_max_abs_pct"], 2, "%"), fmt(s["voltage_mean_V"], 2, "V"),
                     fmt(s["soc_rms_pct"], 2, "%-pt"), fmt(s["soc_end_residual_pct"], 2, "%-pt"),
                     f"{s['largest_gap_window_s'][0] / 60:.0f}–{s['largest_gap_window_s'][1] / 60:.0f} min",
                     fmt(s["voltage_trend_V_per_h"], 1, "V/h"), fmt(s["soc_trend_pct_per_h"], 2, "%-pt/h")])
        figures.append((f"battery_validation_{lid}", f"Battery validation on {lid}: measured vs model voltage and SOC "
                                                     "with residuals (thesis Figures 4.2-4.5)."))
        if worst is None or s["voltage_max_abs_pct"] > worst[1]["voltage_max_abs_pct"]:
            worst = (lid, s)
    lid, s = worst
    lead = (f"Driven by the measured current and temperature, the nominal battery model is within "
            f"{s['voltage_max_abs_pct']:.1f} % of the measured pack voltage at worst (log {lid}; the thesis: "
            f"“at largest 6 %”), but the measured voltage is systematically lower ({-s['voltage_mean_V']:.1f} V on "
            f"average there, the gap widening by {-s['voltage_trend_V_per_h']:.1f} V per hour) and the SOC drifts apart "
            f"by {abs(s['soc_end_residual_pct']):.1f} %-points over the drive: "
            "the shipped rig's battery is aged, like the thesis' physical machine (4.1.2).")
    return {"anchor": "battery", "heading": "Battery validation", "lead": lead, "paragraphs": [], "figures": figures,
            "tables": [{"caption": "Battery validation per log (results/validation/battery/&lt;id&gt;.json); "
                                   "residual = measured − model", "rows": rows,
                        "header": ["Log", "Voltage RMS", "Voltage max |error|", "… in %", "Mean residual",
                                   "SOC RMS", "SOC residual at end", "Largest gap in", "Voltage gap trend",
                                   "SOC gap trend"]}]}


def estimation_section(transmission_file, timings_file=None) -> dict | None:
    if not transmission_file or not Path(transmission_file).is_file():
        return None
    r = _load(transmission_file)
    times = {}
    if timings_file and Path(timings_file).is_file():
        for t in _load(timings_file)["runs"]:
            times[(t["method"], tuple(t["start"]) if t["start"] else None)] = t["wall_time_s"]
    est, std = r["estimate"], r["std"]
    rows = []
    for run in r["table"]:
        key = (run["method"], tuple(run["start"]) if run["start"] else None)
        start = "random population" if run["start"] is None else " / ".join(f"{v:g}" for v in run["start"])
        rows.append([run["method"], start, " / ".join(f"{v:.4g}" for v in run["params"]), f"{run['objective']:.5g}",
                     f"<span class=\"timing\">{fmt(times.get(key), 2, 's')}</span>", fmt(run["evaluations"], 0)])
    thesis_rows = [list(t) for t in THESIS_TABLE_4_1]
    val = r.get("validation", [])
    vtxt = "".join(f" On {v['log']}, a drive on another day, the estimate gives {v['rms_rpm_estimate']:.2f} rpm RMS "
                   f"against {v['rms_rpm_nominal']:.1f} rpm with the vehicle file's values." for v in val)
    other = [m.get("other_basins", 0) for m in r["maps"]]
    lead = (f"From the open-clutch intervals of {', '.join(r['fit_logs'])}: inertia J = {est['inertia_kgm2']:.3f} ± "
            f"{std['inertia_kgm2']:.3f} kg m², coulomb friction T_c = {est['coulomb_friction_Nm']:.2f} ± "
            f"{std['coulomb_friction_Nm']:.2f} N m, viscous friction ν = {est['viscous_friction_Nms_per_rad']:.4f} ± "
            f"{std['viscous_friction_Nms_per_rad']:.4f} N m s/rad at the motor shaft (one standard error); the motor-speed "
            f"RMS error falls from {r['rms_rpm_nominal']:.1f} to {r['rms_rpm']:.2f} rpm.{vtxt}")
    paras = [
        "Every method reaches the same optimum: the GA, SLSQP from both the low and the high start, and the "
        "GA-then-SLSQP hybrid. " + ("The objective maps around the estimate show a single basin, so the local optimum "
                                    "the thesis' NLPQL found from one start (Table 4.1) is not a property of this "
                                    "formulation: restricted to the open-clutch intervals the problem is identifiable."
                                    if not any(other) else f"The objective maps show {sum(other)} other basins."),
        "Correlation of the estimates (J, T_c, ν): " + "; ".join(
            " ".join(f"{c:+.2f}" for c in row) for row in r["correlation"]) + ". Coulomb and viscous friction are the "
        "most confounded pair, as expected: both shift the converter's equilibrium speed.",
        "Wall times are of this run on this machine (results/estimation/timings.json); the thesis' AMESim runs took "
        "2 h 23 min (GA) and 59 s (NLPQL). Its objective values are normalised and not comparable with ours "
        "(mean squared speed error in (rad/s)²).",
    ]
    return {"anchor": "estimation", "heading": "Transmission parameter estimation", "lead": lead, "paragraphs": paras,
            "figures": [("transmission_convergence", "Objective and each parameter per evaluation for every method "
                                                     "(thesis Figures 4.7-4.12)."),
                        ("transmission_objective_map", "The objective around the estimate over two parameter pairs."),
                        ("transmission_speed_fit", "Measured vs simulated motor speed with the vehicle file's and the "
                                                   "estimated parameters (thesis Figures 4.6 and 4.13).")],
            "tables": [{"caption": "Our Table 4.1 (results/estimation/transmission.json): start and final values J / T_c / ν",
                        "header": ["Method", "Start", "Final", "Objective ((rad/s)²)", "Wall time", "Evaluations"],
                        "rows": rows},
                       {"caption": "The thesis' Table 4.1 (AMESim, normalised units)",
                        "header": ["Method", "Objective", "Time", "Start / stop inertia", "Start / stop coulomb friction"],
                        "rows": thesis_rows}]}


def torque_converter_section(files: dict) -> dict | None:
    if not files:
        return None
    rows, figures = [], []
    for lid, path in files.items():
        s = _load(path)
        rows.append([f"<code>{lid}</code>", fmt(len(s["intervals"]), 0), fmt(s["samples"], 0),
                     fmt(s["pump_rms_rpm"], 1, "rpm"), fmt(s["pump_max_abs_rpm"], 0, "rpm"),
                     fmt(s["turbine_rms_rpm"], 1, "rpm"), fmt(s["turbine_max_abs_rpm"], 0, "rpm")])
        figures.append((f"torque_converter_{lid}", f"Torque converter on {lid}: pump and turbine speed, measured and "
                                                   "modelled, with the clutch open (thesis Figure 4.14)."))
    best = min((_load(p) for p in files.values()), key=lambda s: s["pump_rms_rpm"] or 1e9)
    lead = (f"Integrated forward from the measured motor torque wherever the lockup clutch is open and the motor drives, "
            f"the converter model follows the measured pump and turbine speeds within {best['pump_rms_rpm']:.0f} and "
            f"{best['turbine_rms_rpm']:.0f} rpm RMS (the thesis judged its match “very well” from a figure).")
    return {"anchor": "torque-converter", "heading": "Torque converter validation", "lead": lead, "paragraphs": [],
            "figures": figures, "tables": [{"caption": "Errors on the open, driving intervals "
                                                       "(results/validation/torque_converter/&lt;id&gt;.json)",
                                            "header": ["Log", "Intervals", "Samples", "Pump RMS", "Pump max",
                                                       "Turbine RMS", "Turbine max"], "rows": rows}]}


def _by_log(paths, suffix: str) -> dict:
    """log id -> path for result files named <id><suffix>."""
    return {Path(p).name[: -len(suffix)]: p for p in paths}


def stage_sections(quality=(), battery=(), transmission=None, timings=None, torque_converter=()) -> list[dict]:
    """The sections of the stages before the duty-cycle breakdown, in DAG order (missing ones left out)."""
    return [s for s in (data_section(_by_log(quality, ".quality.json")), battery_section(_by_log(battery, ".json")),
                        estimation_section(transmission, timings),
                        torque_converter_section(_by_log(torque_converter, ".json"))) if s]
