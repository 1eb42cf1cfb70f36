"""Figures of the design studies, in the project style (:mod:`rigenergy.plotting.style`).

Each function takes the JSON-ready summary of its study (and, where the figure needs time
series, the study's figure data) and returns a matplotlib Figure; save with
:func:`rigenergy.plotting.style.save_figure`. Axes carry quantity and unit.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from matplotlib.figure import Figure

from rigenergy.plotting.style import COLOURS, OKABE_ITO, WIDTH_IN, new_figure, style

CONF_LABELS = {"central": "central", "axle": "axle", "hub": "hub", "hub_planetary": "hub + planetary"}
CONF_COLOURS = {"central": OKABE_ITO["blue"], "axle": OKABE_ITO["orange"], "hub": OKABE_ITO["bluish_green"],
                "hub_planetary": OKABE_ITO["vermillion"]}


def _label(conf: str) -> str:
    return CONF_LABELS.get(conf, conf)


def _fmt_value(v: float) -> str:
    """A parameter value for a label: whole numbers without exponent, else 4 significant digits."""
    if abs(v) >= 1000 or float(v).is_integer():
        return f"{v:.0f}"
    return f"{v:.4g}"


def _fmt_sp(v) -> str:
    if v is None:
        return "n/a"
    if v == 0 or abs(v) >= 0.01:
        return f"{v:.3f}"
    return f"{v:.1e}"


# ----------------------------------------------------------------------------- sensitivity

def local_sensitivity_figure(local: Mapping) -> Figure:
    """S_p (2.37) per parameter: ours with the thesis' +50 % steps, ours with a small step, and
    the thesis' Table 4.2 values where it gives them."""
    params = list(local["parameters"])
    rows = [local["parameters"][p] for p in params]
    series = [("this model, thesis step (+50 %)", [r["thesis_step"]["S_p"] for r in rows], COLOURS[0]),
              ("this model, small step (central difference)", [r["small_step"]["S_p_central"] for r in rows], COLOURS[2]),
              ("thesis, Table 4.2", [r["thesis"]["S_p"] for r in rows], COLOURS[1])]
    with style():
        fig = new_figure(WIDTH_IN, 1.4 + 0.55 * len(params))
        ax = fig.subplots()
        h = 0.26
        for j, (name, vals, colour) in enumerate(series):
            y = np.arange(len(params)) + (j - 1) * h
            x = [0.0 if v is None else v for v in vals]
            ax.barh(y, x, height=h * 0.92, color=colour, label=name)
            for yi, v in zip(y, vals):
                ax.annotate(_fmt_sp(v), (0.0 if v is None else max(v, 0.0), yi), xytext=(3, 0),
                            textcoords="offset points", va="center", fontsize=8)
        labels = []
        for p, r in zip(params, rows):
            ts = r["thesis_step"]
            labels.append(f"{r['label']}\n{_fmt_value(ts['old'])} \u2192 {_fmt_value(ts['new'])} "
                          f"{r['unit'] if r['unit'] != '-' else ''}".strip())
        ax.set_yticks(range(len(params)), labels, fontsize=8.5)
        ax.set_ylim(len(params) - 0.5, -0.5)
        xmax = max([v for _, vals, _ in series for v in vals if v is not None] + [0.1])
        ax.set_xlim(min(0.0, min(v for _, vals, _ in series for v in vals if v is not None)) * 1.1, xmax * 1.18)
        ax.set_xlabel("relative sensitivity S_p of the cycle energy (2.37) (-)")
        ax.set_title(f"Local sensitivity: {local['vehicle']} on {local['cycle']} "
                     f"(E = {local['energy_base_kWh']:.2f} kWh)")
        ax.legend(loc="lower right")
        ax.grid(axis="y", visible=False)
    return fig


def sobol_figure(glob: Mapping) -> Figure:
    """Sobol first- and total-order indices with their confidence intervals, largest first."""
    idx = glob["indices"]
    names = sorted(idx, key=lambda p: -idx[p]["ST"])
    with style():
        fig = new_figure(WIDTH_IN, 1.4 + 0.45 * len(names))
        ax = fig.subplots()
        h = 0.38
        y = np.arange(len(names))
        for j, (key, name, colour) in enumerate((("S1", "first order S1", COLOURS[0]), ("ST", "total order ST", COLOURS[1]))):
            vals = np.array([idx[p][key] for p in names])
            conf = np.array([idx[p][f"{key}_conf"] for p in names])
            ax.barh(y + (j - 0.5) * h, vals, height=h * 0.92, xerr=conf, color=colour, label=name,
                    error_kw={"elinewidth": 0.9, "capsize": 2, "ecolor": "#404040"})
        labels = [f"{idx[p]['label']}\n[{_fmt_value(idx[p]['bounds'][0])}, {_fmt_value(idx[p]['bounds'][1])}]"
                  + (f" {idx[p]['unit']}" if idx[p]["unit"] != "-" else "") for p in names]
        ax.set_yticks(y, labels, fontsize=8.5)
        ax.set_ylim(len(names) - 0.5, -0.5)
        ax.axvline(0.0, color="#404040", linewidth=0.8)
        ax.set_xlabel(f"Sobol index of the cycle energy (-), bars: {100 * glob['conf_level']:.0f} % confidence interval")
        ax.set_title(f"Global sensitivity (Sobol, {glob['evaluations']} simulations, sum S1 = {glob['sum_S1']:.2f})")
        ax.legend(loc="lower right")
        ax.grid(axis="y", visible=False)
    return fig


# ----------------------------------------------------------------------------- sizing

def battery_figure(summary: Mapping, series: Mapping) -> Figure:
    """SOC, cell voltage and cell current over the cycle with the chosen pack, against the limits;
    and the mass fixed point's iterations."""
    t = np.asarray(series["time_s"]) / 60.0
    lim = series["cell_limits"]
    with style():
        fig = new_figure(WIDTH_IN, 8.0)
        gs = fig.add_gridspec(4, 1, height_ratios=[1.2, 1, 1, 1])
        ax = [fig.add_subplot(gs[i]) for i in range(3)]
        ax[0].plot(t, series["soc_pct"], color=COLOURS[0])
        for v, lab in ((series["soc_max_pct"], "SOC window"), (series["soc_min_pct"], None)):
            ax[0].axhline(v, color=COLOURS[3], linestyle="--", linewidth=1.0, label=lab)
        ax[0].set_ylabel("SOC (%)")
        ax[0].set_ylim(0, 100)
        ch = summary["chosen"]
        ax[0].set_title(f"Chosen pack {series['label']}: {ch['pack_energy_kWh']:.1f} kWh, {ch['pack_mass_kg']:.0f} kg\n"
                        f"SOC {ch['checks']['soc_end_pct']:.1f} % at the end of {series['cycle']}, "
                        f"peak {ch['checks']['c_rate_max']:.2f} C", fontsize=10)
        ax[0].legend(loc="lower left")
        ax[1].plot(t, series["cell_voltage_V"], color=COLOURS[0], linewidth=1.0)
        for v in (lim["min_voltage_V"], lim["max_voltage_V"]):
            ax[1].axhline(v, color=COLOURS[3], linestyle="--", linewidth=1.0)
        ax[1].set_ylabel("cell voltage (V)")
        ax[1].set_ylim(lim["min_voltage_V"] - 0.15, lim["max_voltage_V"] + 0.15)
        ax[2].plot(t, series["cell_current_A"], color=COLOURS[0], linewidth=1.0, label="cell current")
        ax[2].axhline(lim["max_discharge_A"], color=COLOURS[3], linestyle="--", linewidth=1.0, label="cell limits")
        ax[2].axhline(-lim["max_charge_A"], color=COLOURS[3], linestyle="--", linewidth=1.0)
        ax[2].set_ylabel("cell current (A)\n(+ discharge)")
        ax[2].set_xlabel("time (min)")
        ax[2].legend(loc="center right", bbox_to_anchor=(1.0, 0.66), ncols=2)
        for a in ax[:2]:
            a.tick_params(labelbottom=False)
        for a in ax:
            a.set_xlim(t[0], t[-1])
        a3 = fig.add_subplot(gs[3])
        cont = series["continuous_iterations"]
        masses = [cont[0]["pack_mass_kg"]] + [r["next_pack_mass_kg"] for r in cont]
        a3.plot(range(len(masses)), masses, "o-", color=COLOURS[0], label="continuous pack")
        for i, m in enumerate(masses):
            a3.annotate(f"{m:.1f}", (i, m), xytext=(4, 4), textcoords="offset points", fontsize=8)
        it = series["iterations"]
        whole = [it[0]["pack_mass_kg"]] + [r["n_next"] * it[0]["pack_mass_kg"] / it[0]["n_subpacks"] for r in it]
        a3.plot(range(len(whole)), whole, "s--", color=COLOURS[1],
                label=f"whole subpacks (from ceil of the continuous result): {series['label']}")
        a3.set_xlabel("fixed-point iteration (-); 0 = the vehicle file's installed pack")
        a3.set_ylabel("pack mass (kg)")
        a3.xaxis.get_major_locator().set_params(integer=True)
        a3.legend(loc="best")
        a3.set_title("Mass fixed point: pack mass -> vehicle mass -> cycle energy -> required capacity", fontsize=10)
    return fig


def motor_requirements_figure(req: Mapping) -> Figure:
    """Per-motor torque and power requirements of every configuration and the sized motor."""
    confs = list(req["configurations"])
    with style():
        fig = new_figure(WIDTH_IN, 4.8)
        axt, axp = fig.subplots(1, 2)
        colour = {"start on slope (2.21)": COLOURS[0], "acceleration (2.22, 2.23)": COLOURS[1], "duty peak": COLOURS[2],
                  "duty RMS": COLOURS[3], "sized motor, peak": COLOURS[6]}
        items_t = [("start on slope (2.21)", lambda r: r["equations"]["start_torque_Nm"]),
                   ("acceleration (2.22, 2.23)", lambda r: r["equations"]["acceleration_torque_Nm"]),
                   ("duty peak", lambda r: r["duty"]["peak_torque_Nm"]),
                   ("duty RMS", lambda r: r["duty"]["rms_torque_Nm"]),
                   ("sized motor, peak", lambda r: r["motor"]["max_torque_Nm"])]
        items_p = [("acceleration (2.22, 2.23)", lambda r: r["equations"]["acceleration_power_W"] / 1e3),
                   ("duty peak", lambda r: r["duty"]["peak_power_W"] / 1e3),
                   ("sized motor, peak", lambda r: r["motor"]["max_power_W"] / 1e3)]
        for ax, items, unit in ((axt, items_t, "torque per motor (N m, log scale)"), (axp, items_p, "power per motor (kW)")):
            h = 0.8 / len(items)
            for j, (name, fn) in enumerate(items):
                y = np.arange(len(confs)) + (j - (len(items) - 1) / 2) * h
                vals = [fn(req["configurations"][c]) for c in confs]
                ax.barh(y, vals, height=h * 0.92, color=colour[name], label=name if ax is axt else None)
                if name == "sized motor, peak":
                    for c, yi, v in zip(confs, y, vals):
                        m = req["configurations"][c]["motor"]
                        text = f"{v:.0f} N m" if ax is axt else f"{v:.0f} kW, {m['max_speed_rpm']:.0f} rpm, {m['mass_kg']:.0f} kg"
                        ax.annotate(text, (v, yi), xytext=(3, 0), textcoords="offset points", va="center", fontsize=7.5)
            ax.set_yticks(range(len(confs)), [f"{_label(c)}\n({req['configurations'][c]['equations']['n_motors']} motor"
                                              f"{'s' if req['configurations'][c]['equations']['n_motors'] > 1 else ''})"
                                              for c in confs])
            ax.set_ylim(len(confs) - 0.5, -0.5)
            ax.set_xlabel(unit)
            ax.grid(axis="y", visible=False)
        axp.set_xlim(0, max(r["motor"]["max_power_W"] for r in req["configurations"].values()) / 1e3 * 1.9)
        fig.legend(loc="outside lower center", ncols=5, fontsize=8)
        axt.set_xscale("log")
        axp.tick_params(labelleft=False)
        fig.suptitle(f"Motor requirements per configuration ({req['vehicle']}, duty cycle {req['cycle']})",
                     x=0.01, ha="left", fontweight="bold")
    return fig


# ----------------------------------------------------------------------------- configurations

ENERGY_ITEMS = (
    ("energy_terms_kWh", "grade", "grade (potential energy)"), ("energy_terms_kWh", "rolling", "rolling resistance"),
    ("energy_terms_kWh", "aerodynamic", "aerodynamic drag"), ("losses_kWh", "battery", "battery"),
    ("losses_kWh", "inverter", "inverter"), ("losses_kWh", "motor", "motor"),
    ("losses_kWh", "transmission_friction", "transmission friction"), ("losses_kWh", "torque_converter", "torque converter"),
    ("losses_kWh", "gearbox", "gearbox"), ("losses_kWh", "differential", "differential"),
    ("losses_kWh", "planetary", "planetary"), ("losses_kWh", "dcdc", "DC/DC"), ("losses_kWh", "brakes", "friction brakes"),
    ("auxiliary_kWh", None, "auxiliaries"),
)


def configurations_energy_figure(summary: Mapping, cycles=None) -> Figure:
    """Stacked bars, one panel per cycle: where the battery energy of each configuration goes."""
    cycles = list(cycles or summary["cycles"])
    colours = [OKABE_ITO[k] for k in ("blue", "sky_blue", "black", "yellow", "orange", "vermillion", "reddish_purple",
                                     "bluish_green")] + ["#7f7f7f", "#b15928", "#6a3d9a", "#a6cee3", "#fb9a99", "#c0c0c0"]
    with style():
        fig = new_figure(WIDTH_IN, 1.6 + 2.3 * len(cycles))
        axes = np.atleast_1d(fig.subplots(len(cycles), 1))
        handles = {}
        for ax, cycle in zip(axes, cycles):
            confs = summary["ranking"][cycle]
            rows = {c: summary["configurations"][c]["cycles"][cycle] for c in confs}
            left = np.zeros(len(confs))
            neg = np.zeros(len(confs))
            for j, (group, key, label) in enumerate(ENERGY_ITEMS):
                vals = np.array([rows[c][group] if key is None else rows[c][group].get(key, 0.0) for c in confs], dtype=float)
                if np.all(np.abs(vals) < 1e-3):
                    continue
                start_ = np.where(vals >= 0, left, neg)
                bars = ax.barh(range(len(confs)), vals, left=start_, color=colours[j % len(colours)], label=label,
                               height=0.62, edgecolor="white", linewidth=0.4)
                handles.setdefault(label, bars)
                left = left + np.maximum(vals, 0.0)
                neg = neg + np.minimum(vals, 0.0)
            for i, c in enumerate(confs):
                r = rows[c]
                ax.annotate(f"{r['energy_kWh']:.2f} kWh net, {summary['configurations'][c]['vehicle_mass_kg']:.0f} kg, "
                            f"η_pt {r['powertrain_efficiency']:.2f}", (left[i], i), xytext=(4, 0),
                            textcoords="offset points", va="center", fontsize=8)
            ax.set_yticks(range(len(confs)), [_label(c) for c in confs])
            ax.set_ylim(len(confs) - 0.5, -0.5)
            ax.set_xlim(min(0.0, neg.min() * 1.1), left.max() * 1.45)
            ax.axvline(0.0, color="#404040", linewidth=0.8)
            ax.set_title(f"{cycle} (lowest battery energy on top)", fontsize=10)
            ax.grid(axis="y", visible=False)
        axes[-1].set_xlabel("energy over the cycle (kWh): net work at the wheels + losses + auxiliaries")
        fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncols=4, fontsize=8)
        fig.suptitle("Configurations: battery energy by term and component", x=0.01, ha="left", fontweight="bold")
    return fig


def operating_points_figure(fig_data: Mapping, title: str = "") -> Figure:
    """Each configuration's motor efficiency map (motoring above, generating below zero torque)
    with the operating points of every cycle (thesis Figure 5.3 style)."""
    confs = list(fig_data)
    ncol = 2
    nrow = math.ceil(len(confs) / ncol)
    markers = ["o", "^", "s", "D"]
    with style():
        fig = new_figure(WIDTH_IN, 3.3 * nrow + 0.9)
        axes = np.atleast_1d(fig.subplots(nrow, ncol)).ravel()
        cs = None
        for ax, conf in zip(axes, confs):
            d = fig_data[conf]
            grid = d["motor_map"]
            speed_rpm, t, eta, env = grid["speed_rpm"], grid["torque_Nm"], grid["efficiency"], grid["envelope_Nm"]
            W, T = np.meshgrid(speed_rpm, t, indexing="ij")
            levels = [0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.92, 0.94, 0.95, 0.96, 0.97, 1.0]
            cs = ax.contourf(W, T, np.clip(eta, 0.5, 1.0), levels=levels, cmap="cividis", alpha=0.9)
            lines = ax.contour(W, T, eta, levels=[0.8, 0.9, 0.94, 0.96], colors="white", linewidths=0.5)
            ax.clabel(lines, fontsize=6.5, fmt="%.2f")
            ax.plot(speed_rpm, env, color="black", linewidth=1.0)
            ax.plot(speed_rpm, -env, color="black", linewidth=1.0)
            for j, (cyc, pts) in enumerate(fig_data[conf]["points"].items()):
                ax.scatter(pts["speed_rpm"], pts["torque_Nm"], s=5, marker=markers[j % 4],
                           color=[OKABE_ITO["vermillion"], OKABE_ITO["black"], OKABE_ITO["reddish_purple"]][j % 3],
                           label=cyc, alpha=0.6, linewidths=0)
            ax.axhline(0.0, color="#404040", linewidth=0.6)
            eff = d.get("operating_efficiency")   # energy-weighted motoring efficiency per cycle
            glyph = {"o": "●", "^": "▲", "s": "■", "D": "◆"}
            note = ("\nη at its points: " + " / ".join(f"{e:.2f} {glyph.get(markers[k % 4], '')}"
                                                    for k, e in enumerate(eff.values()) if e is not None)
                    if eff else "")
            ax.set_title(f"{_label(conf)}: {d['max_torque_Nm']:.0f} N m, {d['max_power_W'] / 1e3:.0f} kW{note}",
                         fontsize=9.5)
            ax.set_xlabel("motor speed (rpm)")
            ax.set_ylabel("motor torque (N m)")
            ax.grid(False)
        for ax in axes[len(confs):]:
            ax.set_visible(False)
        axes[0].legend(loc="lower left", fontsize=7.5, markerscale=2.5, framealpha=0.8, frameon=True)
        if cs is not None:
            cb = fig.colorbar(cs, ax=list(axes[:len(confs)]), shrink=0.85)
            cb.set_label("efficiency (-)")
        fig.suptitle(title or "Motor operating points over each configuration's efficiency map", x=0.01, ha="left",
                     fontweight="bold")
    return fig


def robustness_figure(rob: Mapping, energy: Mapping[str, np.ndarray]) -> Figure:
    """Energy of each configuration over the sampled worlds and the share each one wins."""
    confs = rob["nominal_ranking"]
    with style():
        fig = new_figure(WIDTH_IN, 4.2)
        a1, a2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.7, 1]})
        data = [np.asarray(energy[c]) for c in confs]
        parts = a1.violinplot(data, vert=False, showmedians=True, widths=0.8)
        for body, c in zip(parts["bodies"], confs):
            body.set_facecolor(CONF_COLOURS.get(c, COLOURS[0]))
            body.set_alpha(0.85)
        for k in ("cbars", "cmins", "cmaxes", "cmedians"):
            parts[k].set_color("#404040")
            parts[k].set_linewidth(0.8)
        a1.scatter([rob["nominal_energy_kWh"][c] for c in confs], range(1, len(confs) + 1), marker="|", s=200,
                   color="black", label="nominal", zorder=3)
        a1.set_yticks(range(1, len(confs) + 1), [_label(c) for c in confs])
        a1.set_ylim(len(confs) + 0.6, 0.4)
        a1.set_xlabel(f"battery energy over {rob['cycle']} (kWh)")
        a1.legend(loc="upper right")
        laws = rob.get("motor_scaling_variables") or []
        a1.set_title(f"{rob['samples']} sampled parameter sets" + (f" (scaling law drawn: {', '.join(laws)})" if laws else ""),
                     fontsize=10)
        shares = [100 * rob["win_share"][c] for c in confs]
        a2.barh(range(len(confs)), shares, color=[CONF_COLOURS.get(c, COLOURS[0]) for c in confs], height=0.6)
        for i, s in enumerate(shares):
            a2.annotate(f"{s:.1f} %", (s, i), xytext=(3, 0), textcoords="offset points", va="center", fontsize=8.5)
        a2.set_yticks(range(len(confs)), [])
        a2.set_ylim(len(confs) - 0.4, -0.6)
        a2.set_xlim(0, 118)
        a2.set_xlabel("lowest energy (% of samples)")
        a2.set_title(f"nominal ranking holds: {100 * rob['nominal_ranking_share']:.1f} %", fontsize=10)
        for a in (a1, a2):
            a.grid(axis="y", visible=False)
        fig.suptitle("Does the ranking survive the uncertain parameters?", x=0.01, ha="left", fontweight="bold")
    return fig


SCALING_LABELS = {"length": "through the length", "diameter": "through the diameter",
                  "both": "length and diameter", "catalogue": "catalogue class"}


def scaling_figure(summary: Mapping) -> Figure:
    """Energy of each configuration per cycle under each motor-scaling law (and with the catalogue
    motor classes), annotated with the motor's energy-weighted efficiency at its operating points."""
    ms = summary["motor_scaling"]
    cycles = list(ms["cycles"])
    with style():
        fig = new_figure(WIDTH_IN, 1.4 + 2.6 * len(cycles))
        axes = np.atleast_1d(fig.subplots(len(cycles), 1))
        for ax, cyc in zip(axes, cycles):
            c = ms["cycles"][cyc]
            laws = list(c["variables"]) + (["catalogue"] if "catalogue" in c else [])
            rows = {v: c["by_variable"][v] for v in c["variables"]}
            if "catalogue" in c:
                rows["catalogue"] = c["catalogue"]["rows"]
            confs = c["ranking"][ms["variable"]]
            h = 0.8 / len(laws)
            for j, law in enumerate(laws):
                y = np.arange(len(confs)) - 0.4 + (j + 0.5) * h
                e = [rows[law][k]["energy_kWh"] for k in confs]
                ax.barh(y, e, height=h * 0.92, color=COLOURS[j % len(COLOURS)], label=SCALING_LABELS.get(law, law)
                        + (" (configured)" if law == ms["variable"] else ""))
                for yy, k, ee in zip(y, confs, e):
                    eta = rows[law][k]["motor_efficiency"]["motoring"]
                    ax.annotate(f"{ee:.2f} kWh, η {eta:.2f}", (ee, yy), xytext=(3, 0), textcoords="offset points",
                                va="center", fontsize=7)
            ax.set_yticks(range(len(confs)), [_label(k) for k in confs])
            ax.set_ylim(len(confs) - 0.5, -0.5)
            top = max(rows[law][k]["energy_kWh"] for law in laws for k in confs)
            ax.set_xlim(0, top * 1.32)
            ax.set_title(f"{cyc}: ranking " + "; ".join(f"{SCALING_LABELS.get(v, v)}: " + " < ".join(_label(k) for k in c["ranking"][v])
                                                      for v in c["variables"][:1]), fontsize=9)
            ax.grid(axis="y", visible=False)
        axes[-1].set_xlabel("battery energy over the cycle (kWh); η = motor efficiency at its operating points (motoring)")
        fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=2, fontsize=8)
        fig.suptitle("Configurations under each motor-scaling law (torque ~ D² L)", x=0.01, ha="left", fontweight="bold")
    return fig


# ----------------------------------------------------------------------------- gear

def _stage_label(stage: str) -> str:
    return {"gearbox": "gearbox ratio", "planetary": "planetary ratio"}.get(stage, f"{stage} ratio")


def slsqp_history_figure(results: Mapping[str, Mapping]) -> Figure:
    """SLSQP iterations (thesis Figures 4.18-4.21): total objective, energy term, efficiency term
    and the ratio, for each optimised configuration."""
    with style():
        fig = new_figure(WIDTH_IN, 6.4)
        axes = fig.subplots(2, 2).ravel()
        keys = (("objective", "total objective (3.7) (-)"), ("energy_term", "energy term (-)"),
                ("efficiency_term", "efficiency term (-)"), ("ratio", "ratio (-)"))
        for j, (conf, r) in enumerate(results.items()):
            hist = r["slsqp"]["history"]
            it = [h["iteration"] for h in hist]
            for ax, (k, lab) in zip(axes, keys):
                ax.plot(it, [h[k] for h in hist], "o-", color=CONF_COLOURS.get(conf, COLOURS[j]),
                        label=f"{_label(conf)} ({_stage_label(r['stage'])})", markersize=4)
                ax.set_ylabel(lab)
                ax.set_xlabel("SLSQP iteration (-)")
                ax.xaxis.get_major_locator().set_params(integer=True)
        axes[0].legend(loc="best", fontsize=8)
        fig.suptitle("SLSQP search for the gear ratio (objective terms divided by their value at the start)",
                     x=0.01, ha="left", fontweight="bold")
    return fig


def objective_sweep_figure(results: Mapping[str, Mapping]) -> Figure:
    """The objective over the ratio (thesis Figures 5.1/5.2) with the bounds (2.29), the SLSQP and
    GA optima and infeasible ratios marked."""
    n = len(results)
    with style():
        fig = new_figure(WIDTH_IN, 3.6 * n + 0.4)
        axes = np.atleast_1d(fig.subplots(n, 1))
        for ax, (conf, r) in zip(axes, results.items()):
            pts = r["sweep"]["points"]
            x = np.array([p["ratio"] for p in pts])
            f = np.array([p["objective"] for p in pts])
            ok = np.array([p["feasible"] for p in pts])
            lo, hi = r["bounds_2_29"]
            ax.axvspan(x.min(), lo, color="#e0e0e0", zorder=0)
            ax.axvspan(hi, x.max(), color="#e0e0e0", zorder=0, label="outside the bounds (2.29)")
            ax.plot(x, f, color=CONF_COLOURS.get(conf, COLOURS[0]), label="objective (3.7)")
            ax.scatter(x[~ok], f[~ok], marker="x", color="black", s=18, label="violates (3.8)-(3.16)", zorder=3)
            ax.plot([r["ratio_initial"]], [1.0], "s", color="black", label=f"start {r['ratio_initial']:.3g}")
            ax.plot([r["ratio_optimal"]], [r["slsqp"]["best"]["objective"]], "o", color=OKABE_ITO["orange"], markersize=8,
                    label=f"SLSQP {r['ratio_optimal']:.3f}")
            ax.plot([r["ga"]["ratio"]], [r["ga"]["objective"]], "+", color=OKABE_ITO["reddish_purple"], markersize=12,
                    markeredgewidth=2, label=f"GA {r['ga']['ratio']:.3f}")
            ax.set_xlim(x.min(), x.max())
            fin = f[np.isfinite(f)]
            pad = 0.08 * (fin.max() - fin.min() or 1e-3)
            ax.set_ylim(fin.min() - pad, fin.max() + pad)
            ax.set_xlabel(f"{_stage_label(r['stage'])} (-)")
            ax.set_ylabel("objective (3.7) (-)")
            ax.set_title(f"{_label(conf)}: energy weight {r['weights']['alpha_energy']:g}, "
                         f"efficiency weight {r['weights']['alpha_efficiency']:g}", fontsize=10)
            ax.legend(loc="upper center", fontsize=7.5, ncols=3)
    return fig


def before_after_figure(result: Mapping, series: Mapping) -> Figure:
    """Initial against optimised ratio (thesis Figures 4.22-4.24) for one configuration: motor
    efficiency over time, and the cumulative energy and efficiency term (the two curves differ by
    well under 1 %, so their difference, optimised minus initial, is shown beside the total)."""
    t = np.asarray(series["time_s"]) / 60.0
    r0, r1 = series["ratios"]
    labels = [f"initial ratio {r0:.3f}", f"optimised ratio {r1:.3f}"]
    colours = [COLOURS[0], COLOURS[1]]
    e = np.asarray(series["cumulative_energy_kWh"])
    h = np.asarray(series["cumulative_efficiency_h"])
    with style():
        fig = new_figure(WIDTH_IN, 7.4)
        axes = fig.subplots(3, 1, sharex=True)
        for i in range(2):
            axes[0].plot(t, series["motor_efficiency"][i], color=colours[i], linewidth=1.0, label=labels[i])
        eta = np.asarray(series["motor_efficiency"])
        fin = eta[np.isfinite(eta)]
        axes[0].set_ylim(max(0.0, np.percentile(fin, 1) - 0.02), min(1.0, fin.max() + 0.01))
        axes[0].set_ylabel("motor efficiency (-)")
        axes[0].legend(loc="lower right")
        for ax, d, unit, scale, total in ((axes[1], e, "Wh", 1e3, f"{e[0, -1]:.3f} -> {e[1, -1]:.3f} kWh"),
                                          (axes[2], h, "s", 3600.0, f"{h[0, -1]:.4f} -> {h[1, -1]:.4f} h")):
            ax.plot(t, (d[1] - d[0]) * scale, color=colours[1])
            ax.axhline(0.0, color="#404040", linewidth=0.8)
            ax.set_title(f"total over the cycle: {total}", fontsize=9, loc="right")
        axes[1].set_ylabel("battery energy,\noptimised - initial (Wh)")
        axes[2].set_ylabel("integral of 1/\u03b7_motor,\noptimised - initial (s)")
        axes[2].set_xlabel("time (min)")
        ba = result["before_after"]
        axes[0].set_title(f"{_label(result['configuration'])}: {ba['before']['energy_kWh']:.3f} -> "
                          f"{ba['after']['energy_kWh']:.3f} kWh (saves {ba['energy_saving_pct']:.2f} %), mean motor "
                          f"efficiency {ba['before']['mean_motor_efficiency']:.4f} -> {ba['after']['mean_motor_efficiency']:.4f}",
                          fontsize=9.5)
        axes[2].set_xlim(t[0], t[-1])
    return fig


def pareto_figure(pareto: Mapping) -> Figure:
    """NSGA-II front: energy per cycle against the motor's peak torque rating, coloured by ratio."""
    front = pareto["front"]
    with style():
        fig = new_figure(WIDTH_IN, 4.6)
        ax = fig.subplots()
        x = [p["motor_peak_torque_Nm"] for p in front]
        y = [p["energy_kWh"] for p in front]
        c = [p["ratio"] for p in front]
        sc = ax.scatter(x, y, c=c, cmap="cividis", s=28, edgecolors="black", linewidths=0.3, label="Pareto front (NSGA-II)")
        cb = fig.colorbar(sc, ax=ax)
        cb.set_label(f"{_stage_label(pareto['stage'])} (-)")
        d = pareto["design_point"]
        ax.plot([d["motor_peak_torque_Nm"]], [d["energy_kWh"]], "D", color=OKABE_ITO["vermillion"], markersize=8,
                label=f"sized design: ratio {d['ratio']:.3g}, {d['motor_peak_torque_Nm']:.0f} N m")
        ax.set_xlabel("motor peak torque rating (N m), a proxy for motor size and cost")
        ax.set_ylabel("battery energy over the cycle (kWh)")
        ax.set_title(f"{_label(pareto['configuration'])}: energy against motor size "
                     f"({pareto['pop_size']} x {pareto['n_gen']} evaluations)")
        ax.legend(loc="upper right")
    return fig
