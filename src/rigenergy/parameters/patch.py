"""Model patches: named hidden effects (:data:`rigenergy.parameters.effects.EFFECTS`) with fitted
magnitudes, as the discrepancy stage writes them (results/discrepancy/model_patch.yaml,
docs/discrepancy.md), turned into vehicle parameters.

A patch's plant effects become dotted vehicle overrides (:func:`patch_overrides`, for
:func:`rigenergy.parameters.vehicle.with_values`); :func:`apply_patch` reads a patch file and adds
its plant effects to a vehicle. Sensor effects correct the logs, not the vehicle.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from rigenergy.io.config import load_yaml_text
from rigenergy.parameters.effects import EFFECTS
from rigenergy.parameters.vehicle import Vehicle, get_value, with_values


def _changed(a, b, prefix: str = "") -> list[str]:
    """Dotted names of the fields that differ between two dataclass trees of the same shape."""
    names = []
    for f in dataclasses.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(va):
            names += _changed(va, vb, key + ".")
        elif isinstance(va, np.ndarray) or isinstance(vb, np.ndarray):
            if not np.array_equal(np.asarray(va), np.asarray(vb)):
                names.append(key)
        elif va != vb:
            names.append(key)
    return names


def patch_overrides(vehicle: Vehicle, effects: dict[str, float]) -> dict:
    """Dotted vehicle overrides (for :func:`rigenergy.parameters.vehicle.with_values`) of the plant effects."""
    out = {}
    for eid, m in effects.items():
        eff = EFFECTS[eid]
        if eff.kind != "plant" or eff.apply is None:
            continue
        before = vehicle
        after = eff.apply(vehicle, float(m))
        for name in _changed(before, after):
            out[name] = get_value(after, name)
        vehicle = after
    return {k: (v.tolist() if isinstance(v, np.ndarray) else float(v) if isinstance(v, (int, float, np.floating)) else v)
            for k, v in out.items()}


def read_patch_effects(patch_path: str | Path) -> dict[str, float]:
    """The plant effects of a model patch file: effect id -> magnitude."""
    data = load_yaml_text(Path(patch_path).read_text(encoding="utf-8")) or {}
    return {k: float(v["magnitude"]) for k, v in (data.get("effects") or {}).items()
            if EFFECTS[k].kind == "plant"}


def apply_patch(vehicle: Vehicle, patch_path: str | Path) -> Vehicle:
    """The vehicle with a model patch's plant effects added (its ``overrides`` recomputed from the
    effects on *this* vehicle, so the patch also applies to a vehicle other than the logged one)."""
    effects = read_patch_effects(patch_path)
    return with_values(vehicle, patch_overrides(vehicle, effects)) if effects else vehicle
