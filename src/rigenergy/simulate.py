"""One entry point for both simulation modes, used by the command line and the workflow."""

from __future__ import annotations

from pathlib import Path

from .cycle import Cycle, load_cycle
from .ledger import summarise, time_series_frame
from .params import Vehicle, load_vehicle

MODES = ("qss", "dynamic")


def simulate(vehicle: Vehicle, cycle: Cycle, mode: str = "qss", **options):
    """Run ``mode`` ('qss' backward or 'dynamic' forward) and return the SimulationResult."""
    if mode == "qss":
        from .qss import simulate_qss
        return simulate_qss(vehicle, cycle, **options)
    if mode == "dynamic":
        from .dynamic import simulate_dynamic
        return simulate_dynamic(vehicle, cycle, **options)
    raise ValueError(f"unknown mode {mode!r}; expected one of {MODES}")


def simulate_files(vehicle_path: str | Path, cycle_path: str | Path, mode: str = "qss"):
    """Load, simulate, summarise: returns (summary dict, time-series DataFrame)."""
    vehicle = load_vehicle(vehicle_path)
    cycle = load_cycle(cycle_path)
    result = simulate(vehicle, cycle, mode)
    return summarise(result), time_series_frame(result)
