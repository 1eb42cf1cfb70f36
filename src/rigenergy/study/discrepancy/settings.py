"""Settings of the discrepancy search and the candidate effects it chooses from (docs/discrepancy.md).

:class:`Settings` is read from the study config's ``discrepancy`` block
(:meth:`Settings.from_mapping`), validated against the packaged schema
``rigenergy/io/schemas/discrepancy.schema.yaml`` by :func:`validated_block` (the workflow and the
command line alike, :func:`settings_from_config`), and sharpened by a calibration record
(:meth:`Settings.calibrated`, :func:`load_calibration`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from rigenergy.errors import ConfigError
from rigenergy.io.config import check_keys, load_schema, read_yaml, validate
from rigenergy.parameters.effects import EFFECTS, IDLE_LOSS_EXPONENTS


@dataclass(frozen=True)
class Candidate:
    """A parametric model change named after an effect id: bounds, grid and the signals it moves."""

    id: str
    bounds: tuple[float, float]
    signals: tuple[str, ...]
    unit: str = ""
    #: a second (shape) parameter fitted with the magnitude on a log-spaced grid: (values key, lower
    #: bound, upper bound, grid points); the RC pair's time constant
    shape: tuple | None = None
    #: or a second parameter profiled over these values (the idle loss's speed exponent), under the
    #: values key ``profile_key``. Either second parameter reaches the signal models in the effect
    #: values (``Search.with_shapes``) and pays :data:`SHAPE_PENALTY` margins of held-out gain
    profile: tuple[float, ...] = ()
    profile_key: str = ""
    #: profiled values at which the candidate is another one-parameter candidate's twin in its
    #: signals (the idle loss: k = 1 a constant torque, ``gearbox_idle_loss``; k = 2 a torque
    #: proportional to speed, ``viscous_friction`` with the clutch closed). The second parameter is
    #: charged :data:`SHAPE_PENALTY` unless the held-out blocks support it against every one of
    #: them (``candidates.Search._fit``, :data:`EXPONENT_T_MIN`)
    nested: tuple[float, ...] = ()


#: Held-out gain a candidate pays per parameter beyond its magnitude, in margins (the margin is the
#: gain an effect-free log's best one-parameter fit reaches at most, times two: a second parameter
#: may buy about as much again).
SHAPE_PENALTY = 1.0
#: A profiled second parameter is supported by the data (and pays no :data:`SHAPE_PENALTY`) when its
#: held-out improvement over each ``Candidate.nested`` value, per block (log x fold), has a mean
#: above this many standard errors: a paired test over the cross-validation's blocks, which charge the
#: fitted exponent already (a one-sided t of 3 over 10 blocks: p < 1 %).
EXPONENT_T_MIN = 3.0
#: Key of the RC pair's fitted time constant in the effect values (s).
RC_TAU_KEY = "rc_polarisation_tau_s"
#: Key of the idle loss's fitted speed exponent k in the effect values.
IDLE_EXPONENT_KEY = "gearbox_idle_loss_power_exponent"


CANDIDATES: dict[str, Candidate] = {c.id: c for c in [
    Candidate("capacity_fade", (0.0, 0.4), ("voltage", "soc")),
    Candidate("resistance_growth", (0.0, 1.5), ("voltage",)),
    # the RC pair's time constant is fitted too (5-600 s, 9 log-spaced values refined by a parabola)
    Candidate("rc_polarisation", (0.0, 1.5), ("voltage",), shape=(RC_TAU_KEY, 5.0, 600.0, 9)),
    Candidate("resistance_low_soc", (0.0, 8.0), ("voltage",)),
    Candidate("resistance_temperature", (0.0, 0.1), ("voltage",)),
    Candidate("ocv_hysteresis", (0.0, 0.04), ("voltage",)),
    Candidate("coulomb_friction", (0.0, 20.0), ("torque", "motor_speed")),
    Candidate("viscous_friction", (0.0, 0.15), ("torque", "motor_speed")),
    Candidate("gearbox_idle_loss", (0.0, 20.0), ("torque",)),
    Candidate("torque_converter_slip", (0.0, 0.5), ("motor_speed",)),
    Candidate("auxiliary_load", (0.0, 6000.0), ("current",)),
    Candidate("grade_error", (-0.3, 0.3), ("torque",)),
    Candidate("current_sensor_offset", (-10.0, 10.0), ("voltage", "soc", "current")),
    # --- battery / sensor side
    Candidate("voltage_sensor_gain", (-0.05, 0.05), ("voltage", "current")),
    # --- drive side ---
    Candidate("grade_bias", (-3.0, 3.0), ("torque",)),
    Candidate("gearbox_idle_loss_power", (0.0, 20.0), ("torque",), profile=IDLE_LOSS_EXPONENTS[1:],
              profile_key=IDLE_EXPONENT_KEY, nested=(1.0, 2.0)),
    Candidate("lockup_slip", (0.0, 0.1), ("lockup_speed",)),
]}
for _c in CANDIDATES.values():
    assert _c.id in EFFECTS, _c.id

#: Keys of the config's ``discrepancy`` block that are not search settings (the workflow reads them).
WORKFLOW_KEYS = ("apply_patch", "calibration", "evaluation_in_report")
#: Settings that are {signal: value}; a mapping given for one of them updates the defaults.
PER_SIGNAL = ("noise_floor", "residual_threshold", "excess_floor")


@dataclass(frozen=True)
class Settings:
    """Settings of the search (config ``discrepancy``; the defaults are the calibrated ones)."""

    n_blocks: int = 5
    grid_points: int = 31
    margin: float = 0.05               # held-out gain (noise variances per sample) to name an effect
    ambiguity: float = 0.25            # runner-up within this fraction of the winner's gain: ambiguous
    # excess (rms^2/noise^2 - 1) per signal above which a residual counts as structured
    residual_threshold: dict = field(default_factory=lambda: {"voltage": 1.0, "soc": 2.0, "current": 1.0,
                                                               "torque": 1.0, "motor_speed": 6.5,
                                                               "lockup_speed": 1.0})
    max_effects: int = 4
    refit_passes: int = 20             # coordinate-descent passes over the accepted effects (until converged)
    # consistency rule: a candidate that, with the effects accepted so far refitted around it, makes
    # one of its signals worse by more than this many noise variances per sample is rejected -- it is
    # the wrong mechanism fitting one signal at the expense of another (e.g. a current-sensor offset
    # standing in for an auxiliary load: right current, wrong voltage and SOC)
    consistency: float = 0.05
    # effect-free excess (rms^2/noise^2 - 1) per signal: the largest residual the model keeps on logs
    # without any missing effect (calibration on 12 effect-free rig logs, seeds 1001-1012, of
    # 2026-12-12; the workflow recomputes it, rule discrepancy_calibration); gaps are measured above it
    excess_floor: dict = field(default_factory=lambda: {"voltage": 0.12, "soc": 0.04, "current": 0.23,
                                                         "torque": 0.30, "motor_speed": 5.2,
                                                         "lockup_speed": 0.3})
    smooth_samples: int = 11
    noise_floor: dict = field(default_factory=lambda: {"voltage": 0.1, "soc": 0.03, "current": 0.3,
                                                        "torque": 1.0, "motor_speed": 0.5,
                                                        "lockup_speed": 0.05})
    candidates: tuple[str, ...] = tuple(CANDIDATES)

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any] | None, where: str = "config discrepancy") -> "Settings":
        """Settings from a mapping such as config['discrepancy'] (its :data:`WORKFLOW_KEYS` ignored).

        A per-signal setting (:data:`PER_SIGNAL`) updates the defaults' signals. An unknown key, an
        unknown signal or an unknown candidate id raises :class:`ConfigError` naming it."""
        mapping = dict(mapping or {})
        for k in WORKFLOW_KEYS:
            mapping.pop(k, None)
        names = {f.name for f in fields(cls)}
        check_keys(mapping, names, where)
        defaults = cls()
        for k in PER_SIGNAL:
            if k in mapping:
                known = getattr(defaults, k)
                for sig in mapping[k]:
                    if sig not in known:
                        raise ConfigError(where, f"unknown signal; allowed: {', '.join(known)}", key=f"{k}.{sig}")
                mapping[k] = {**known, **mapping[k]}
        if "candidates" in mapping:
            mapping["candidates"] = tuple(mapping["candidates"])
            for cid in mapping["candidates"]:
                if cid not in CANDIDATES:
                    raise ConfigError(where, f"unknown candidate {cid!r}; allowed: {', '.join(CANDIDATES)}",
                                      key="candidates")
        return cls(**mapping)

    def calibrated(self, calibration: dict | None) -> "Settings":
        """These settings with the margin, thresholds and floors of a calibration record
        (:func:`rigenergy.study.discrepancy.evaluation.calibrate`; None: unchanged)."""
        if not calibration:
            return self
        c = calibration["settings"]
        return replace(self, margin=float(c["margin"]),
                       residual_threshold={**self.residual_threshold, **c["residual_threshold"]},
                       excess_floor={**self.excess_floor, **c["excess_floor"]})


def validated_block(config: dict, path: str | Path) -> dict:
    """The ``discrepancy`` block of a study config (a mapping; the block is added when missing),
    validated against the packaged schema ``rigenergy/io/schemas/discrepancy.schema.yaml`` and its
    defaults filled in place; a bad entry raises :class:`ConfigError` naming ``discrepancy.<key>``.

    The workflow's config schema refers to the same file, but Snakemake's ``validate()`` fills no
    defaults behind a ``$ref``: the workflow (rules/discrepancy.smk) and the command line both
    call this."""
    config.setdefault("discrepancy", {})
    schema = {k: v for k, v in load_schema("discrepancy").items() if k != "$schema"}  # a sub-schema here
    validate({"discrepancy": config["discrepancy"]}, {"type": "object", "properties": {"discrepancy": schema}}, path)
    return config["discrepancy"]


def settings_from_config(path: str | Path) -> Settings:
    """The search settings of a study config file's ``discrepancy`` block (:func:`validated_block`);
    the built-in defaults without the block."""
    cfg = read_yaml(path)
    if not isinstance(cfg, dict):
        raise ConfigError(path, f"expected a mapping at the top level, got {type(cfg).__name__}")
    return Settings.from_mapping(validated_block(cfg, path), where=f"{path}: discrepancy")


def load_calibration(path: str | Path | None) -> dict | None:
    """A calibration record (results/discrepancy/calibration.json), checked; None without a path."""
    if not path:
        return None
    path = Path(path)
    try:
        cal = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: cannot read the discrepancy calibration ({exc})") from exc
    missing = [k for k in ("margin", "residual_threshold", "excess_floor") if k not in (cal.get("settings") or {})]
    if missing:
        raise ValueError(f"{path}: key `settings` of the discrepancy calibration lacks {missing}; expected the "
                         "record of rigenergy.study.discrepancy.evaluation.calibrate")
    return cal
