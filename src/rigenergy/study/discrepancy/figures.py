"""Figures of the discrepancy stage: residuals before/after, the waterfall of the RMS gap and the
evaluation. They plot what the stage computed (:func:`rigenergy.study.discrepancy.analysis.residual_series`,
the findings, the evaluation record) and recompute nothing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rigenergy.plotting.style import new_figure, save_figure, style
from rigenergy.study.discrepancy.criteria import CRITERIA, PYBAMM_CRITERION

FIGURES = ("discrepancy_residuals.png", "discrepancy_waterfall.png")


def _broken_at_gaps(t: np.ndarray, *ys: np.ndarray, factor: float = 5.0):
    """``t`` and ``ys`` with a NaN inserted where the time step exceeds ``factor`` x its median, so
    a line is not drawn across samples a signal does not use (e.g. between open-clutch intervals)."""
    if len(t) < 3:
        return (t, *ys)
    dt = np.diff(t)
    cut = np.flatnonzero(dt > factor * np.median(dt)) + 1
    return (np.insert(t.astype(float), cut, np.nan), *(np.insert(y.astype(float), cut, np.nan) for y in ys))


def residual_figure(series: dict):
    """The residual of every signal, measured - model, before and after the named effects; the logs
    in sequence. ``series``: :func:`rigenergy.study.discrepancy.analysis.residual_series`."""
    logs = series["logs"]
    sigs = [s for s in series["signals"] if any(s in lg["residuals"] for lg in logs)]
    fig = new_figure(height_in=1.6 * len(sigs) + 1.0)
    axes = fig.subplots(len(sigs), 1, squeeze=False)[:, 0]
    offset_t = 0.0
    for lg in logs:
        res = lg["residuals"]
        for ax, sig in zip(axes, sigs):
            if sig not in res:
                continue
            t = res[sig]["time_s"]
            step = max(1, len(t) // 3000)
            tt, before, after = _broken_at_gaps((t + offset_t)[::step] / 60, res[sig]["before"][::step],
                                                res[sig]["after"][::step])
            ax.plot(tt, before, lw=0.5, color="0.6", label="before" if lg is logs[0] else None)
            ax.plot(tt, after, lw=0.5, color="C0", label="after the named effects" if lg is logs[0] else None)
        offset_t += lg["end_s"] + 60.0  # a minute between the logs
        for ax in axes:
            ax.axvline(offset_t / 60 - 0.5, color="k", lw=0.5, ls=":")
    for ax, sig in zip(axes, sigs):
        ax.set_ylabel(f"{sig.replace('_', ' ')}\n[{series['units'][sig]}]")
    axes[0].legend(fontsize=7, loc="lower right", ncol=2)
    fig.suptitle("Residual (measured - model) per signal, the logs in sequence (dotted: end of a log)", fontsize=9)
    axes[-1].set_xlabel("time through the logs [min]")
    return fig


def waterfall_figure(findings: dict, signals):
    """The RMS gap per signal (in noise units, over the logs) after each added effect."""
    fig = new_figure(height_in=3.6)
    ax = fig.subplots()
    steps = ["model"] + [e["id"] for e in findings["effects"]]
    sigs = list(signals)
    width = 0.8 / len(sigs)
    for j, sig in enumerate(sigs):
        vals = []
        for k in range(len(steps)):
            num, den = 0.0, 0
            for lid, lf in findings["logs"].items():
                if sig not in lf["signals"]:
                    continue
                s = lf["signals"][sig]
                gap = s["gap_before"] if k == 0 else lf["effects"][k - 1]["gap_after"].get(sig, 0.0)
                num += (gap / s["noise_rms"]) ** 2
                den += 1
            vals.append(np.sqrt(num / den) if den else 0.0)
        ax.bar(np.arange(len(steps)) + (j - len(sigs) / 2 + 0.5) * width, vals, width, label=sig)
    ax.set_xticks(np.arange(len(steps)), ["nominal model"] + [f"+ {s}" for s in steps[1:]], rotation=15)
    ax.set_ylabel("RMS gap above the effect-free\nlevel [noise sd]")
    ax.set_title(f"RMS gap per signal after each added effect (verdict: {findings['verdict']})")
    ax.legend(fontsize=7, ncol=len(sigs))
    return fig


def write_figures(series: dict, findings: dict, out_dir) -> list[Path]:
    """The stage's figures (:data:`FIGURES`) in ``out_dir``."""
    out_dir = Path(out_dir)
    with style():
        return [save_figure(residual_figure(series), out_dir / FIGURES[0]),
                save_figure(waterfall_figure(findings, series["signals"]), out_dir / FIGURES[1])]


def write_evaluation_figure(evaluation: dict, path) -> Path:
    """The evaluation figure of an evaluation record (results/discrepancy/evaluation.json)."""
    with style():
        return save_figure(evaluation_figure(evaluation), path)


def evaluation_figure_file(evaluation_path: str | Path, path) -> Path:
    """The evaluation figure of an evaluation record file (results/discrepancy/evaluation.json)."""
    return write_evaluation_figure(json.loads(Path(evaluation_path).read_text(encoding="utf-8")), path)


def evaluation_figure(evaluation: dict):
    """Left: true effect against the first named effect (single effects and effect-free logs, own rig).
    Right: each acceptance criterion (:data:`rigenergy.study.discrepancy.criteria.CRITERIA`), achieved
    against its target, one bar per rig of ``rigs`` (own, variant; PyBaMM's own criterion)."""
    fig = new_figure(height_in=5.2, layout="constrained")
    ax, bx = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.3, 1.0]})
    conf = evaluation["confusion"]
    rows = sorted(conf)
    cols = sorted({c for r in conf.values() for c in r} | set(rows))
    m = np.array([[conf[r].get(c, 0) for c in cols] for r in rows])
    ax.imshow(m, cmap="Blues", vmin=0, vmax=max(int(m.max()), 1) * 1.3)
    ax.grid(False)
    for i in range(len(rows)):
        for j in range(len(cols)):
            if m[i, j]:
                ax.text(j, i, str(m[i, j]), ha="center", va="center", fontsize=7,
                        color="white" if m[i, j] > 0.6 * m.max() else "black")
    ax.set_xticks(range(len(cols)), cols, rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(rows)), rows, fontsize=7)
    ax.set_xlabel("first named effect")
    ax.set_ylabel("true hidden effect (none: effect-free logs)")
    ax.set_title("Project's rig: single effects and effect-free logs [cases]", fontsize=9)
    t = evaluation["targets"]
    rigs = {r: sc["targets"] for r, sc in evaluation.get("rigs", {}).items() if r != "pybamm"} or {"own": t}
    crit = [(label, key, target) for key, label, _, target in CRITERIA]
    pyb = evaluation.get("rigs", {}).get("pybamm")
    if pyb:
        key, label, target = PYBAMM_CRITERION
        crit.append((label, key, target))
        rigs = {**rigs, "pybamm": pyb["targets"]}
    y = np.arange(len(crit))[::-1].astype(float)
    h = 0.8 / len(rigs)
    for ri, (rig, tr) in enumerate(rigs.items()):
        vals = [tr.get(key) for _, key, _ in crit]
        yy = y + 0.4 - h * (ri + 0.5)
        shown = [(v if v is not None else 0.0) for v in vals]
        bx.barh(yy, shown, height=0.9 * h, color=f"C{ri}", label=rig, alpha=0.9)
        for yv, v, c in zip(yy, vals, crit):
            if v is not None:
                bx.text(max(min(v, 100), c[2]) + 2, yv, f"{v:.0f}" + ("" if v >= c[2] else " (missed)"),
                        ha="left", va="center", fontsize=6)  # right of the bar and of the target tick
    bx.scatter([c[2] for c in crit], y, marker="|", s=300, color="k", zorder=3)
    bx.set_yticks(y, [c[0] for c in crit], fontsize=7)
    bx.set_xlim(0, 140)  # room for the labels right of the bars
    bx.set_xlabel("cases meeting it [%]")
    bx.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.0, 1.0), title="rig", title_fontsize=6)
    n = t.get("counts") or next(iter(rigs.values())).get("counts", {})
    bx.set_title("Criteria per rig (tick: target)\nown rig: " + ", ".join(f"{v} {k}" for k, v in n.items()),
                 fontsize=8, loc="right")
    return fig
