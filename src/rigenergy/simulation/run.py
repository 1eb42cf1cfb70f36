"""One entry point for both simulation modes, used by the command line and the workflow."""

from __future__ import annotations

from pathlib import Path

from rigenergy.io.files import atomic_paths, write_json, write_table
from rigenergy.parameters.patch import apply_patch
from rigenergy.parameters.vehicle import Vehicle, load_vehicle
from rigenergy.simulation.cycle import Cycle, load_cycle
from rigenergy.simulation.ledger import summarise, time_series_frame
from rigenergy.simulation.qss import simulate_qss
from rigenergy.simulation.trace import TracePolicy, check_trace

MODES = ("qss", "dynamic")


def simulate(vehicle: Vehicle, cycle: Cycle, mode: str = "qss", **options):
    """Run ``mode`` ('qss' backward or 'dynamic' forward) and return the SimulationResult."""
    if mode == "qss":
        return simulate_qss(vehicle, cycle, **options)
    if mode == "dynamic":
        from rigenergy.simulation.dynamic import simulate_dynamic  # numba only where the kernel runs

        return simulate_dynamic(vehicle, cycle, **options)
    raise ValueError(f"unknown mode {mode!r}; expected one of {MODES}")


def simulate_files(vehicle_path: str | Path, cycle_path: str | Path, mode: str = "qss", patch=None,
                   trace: TracePolicy | dict | None = None, series: bool = True, engine: str = "numpy"):
    """Load, simulate, check the trace, summarise: returns (summary dict, time-series DataFrame, or
    None with ``series=False``: then pandas is not imported).

    ``patch``: a model patch of the discrepancy stage (results/discrepancy/model_patch.yaml,
    :mod:`rigenergy.parameters.patch`) whose named effects are added to the vehicle; the summary
    then records it under ``model_patch``.
    ``engine``: the QSS engine (:func:`rigenergy.simulation.qss.simulate_qss`; the dynamic mode has one).
    ``trace``: the trace-miss policy (:mod:`rigenergy.simulation.trace`; a mapping as config
    ``trace``); by default a drive the powertrain cannot follow raises
    :class:`~rigenergy.errors.TraceMissError`; an accepted miss is reported as ``trace_miss``.
    """
    policy = trace if isinstance(trace, TracePolicy) else TracePolicy.from_mapping(trace)
    vehicle = load_vehicle(vehicle_path)
    if patch:
        vehicle = apply_patch(vehicle, patch)
    cycle = load_cycle(cycle_path)
    result = simulate(vehicle, cycle, mode, **({"engine": engine} if mode == "qss" else {}))
    miss = check_trace(result, policy)
    summary = summarise(result)
    if miss is not None:
        summary["trace_miss"] = miss
    if patch:
        summary["model_patch"] = str(patch)
    return summary, (time_series_frame(result) if series else None)


def simulate_stage(vehicle_path, cycle_path, mode: str, summary_out, series_out, patch=None, trace=None) -> dict:
    """Rule ``simulate``: :func:`simulate_files`, then the JSON summary and the Parquet time series
    written as one unit (:func:`rigenergy.io.files.atomic_paths`). Returns the summary."""
    summary, series = simulate_files(vehicle_path, cycle_path, mode, patch=patch, trace=trace)
    with atomic_paths(summary_out, series_out) as (tmp_summary, tmp_series):
        write_json(tmp_summary, summary)
        write_table(tmp_series, series)
    return summary


def simulate_stages(runs, trace=None) -> list[dict]:
    """Rule ``simulate``: :func:`simulate_stage` for every run of the config in one job (one import,
    one kernel load for all). ``runs``: an iterable of {vehicle, cycle, mode, summary, series,
    patch (optional)}. Returns the summaries in order."""
    return [simulate_stage(r["vehicle"], r["cycle"], r["mode"], r["summary"], r["series"], patch=r.get("patch"),
                           trace=trace) for r in runs]
