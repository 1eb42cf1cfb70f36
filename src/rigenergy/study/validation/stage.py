"""Stage functions for the validation rules (one call per rule; also usable from Python).

Output keys are documented in docs/validation.md.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from rigenergy.io.files import write_json, write_table
from rigenergy.parameters.vehicle import load_vehicle
from rigenergy.plotting.style import save_figure
from rigenergy.study.validation.compare import validate_battery, validate_torque_converter
from rigenergy.study.validation.figures import battery_validation_figure, torque_converter_figure


def battery_stage(table_path, vehicle_path, log_id: str, out_json, out_series, out_figure) -> dict:
    """Rule validate_battery: the battery model against one cleaned log; writes the summary JSON,
    the series table and the figure."""
    table = pd.read_parquet(table_path)
    series, summary = validate_battery(table, load_vehicle(vehicle_path), log_id)
    write_table(out_series, series)
    write_json(out_json, summary)
    save_figure(battery_validation_figure(series, summary, log_id), out_figure)
    return summary


def torque_converter_stage(table_path, vehicle_path, transmission_json, log_id: str, out_json, out_figure) -> dict:
    """Rule validate_torque_converter: the converter model, with the estimated transmission
    parameters, against one cleaned log; writes the summary JSON and the figure."""
    est = json.loads(Path(transmission_json).read_text())["estimate"]
    series, summary = validate_torque_converter(pd.read_parquet(table_path), load_vehicle(vehicle_path), est, log_id)
    write_json(out_json, summary)
    save_figure(torque_converter_figure(series, summary, log_id), out_figure)
    return summary


def battery_stages(logs) -> dict[str, dict]:
    """Rule validate_battery: :func:`battery_stage` for every log in one job (one import for all).
    ``logs``: an iterable of {log, table, vehicle, json, series, figure}. Returns log id -> summary."""
    return {lg["log"]: battery_stage(lg["table"], lg["vehicle"], lg["log"], lg["json"], lg["series"], lg["figure"])
            for lg in logs}
