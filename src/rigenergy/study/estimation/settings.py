"""Settings of the transmission estimation (config block ``estimation``): the GA, SLSQP from
several starts, the hybrid, the bounds; one ``from_mapping`` that names an unknown key."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Mapping

from rigenergy.errors import ConfigError
from rigenergy.io.config import check_keys

#: The estimated parameters, in the order of every parameter vector.
PARAMETERS = ("inertia_kgm2", "coulomb_friction_Nm", "viscous_friction_Nms_per_rad")


@dataclass(frozen=True)
class GASettings:
    pop_size: int = 50
    n_gen: int = 100
    seed: int = 1
    crossover_prob: float = 0.9
    crossover_eta: float = 15.0
    mutation_eta: float = 20.0


@dataclass(frozen=True)
class SLSQPSettings:
    starts: tuple = ((0.2, 2.0, 0.005), (4.0, 40.0, 0.2))
    maxiter: int = 100
    ftol: float = 1e-12
    step: float = 1e-4  # finite-difference step in bound-normalised coordinates


#: The pump-speed integrators (:mod:`rigenergy.study.estimation.kernel`).
INTEGRATORS = ("euler", "heun")
#: The methods :func:`estimate_transmission` compares (hybrid = a small GA, then SLSQP).
METHODS = ("ga", "slsqp", "hybrid")
#: Keys of config['estimation'] that choose the logs or the coverage evaluation, not how they are
#: fitted (ignored here; the coverage block is :class:`CoverageSettings`).
LOG_KEYS = ("fit_logs", "validate_logs", "vehicle_log", "coverage", "coverage_in_report")


@dataclass(frozen=True)
class EstimationSettings:
    """How the transmission parameters are estimated (config/config.yaml, key ``estimation``)."""

    bounds: tuple = ((0.05, 5.0), (0.0, 50.0), (0.0, 0.3))  # (3.4)-(3.6)
    ga: GASettings = field(default_factory=GASettings)
    slsqp: SLSQPSettings = field(default_factory=SLSQPSettings)
    hybrid_ga: GASettings = field(default_factory=lambda: GASettings(pop_size=20, n_gen=8))
    substeps: int = 10  # integration substeps per 100 ms sample (kernel)
    integrator: str = "heun"  # "heun" (trapezoid sample means) or "euler" (left sums; before issue 13's fix)
    matched_start: bool = True  # each interval starts where its simulated first-sample mean is the measured one
    closing_samples: int = 2  # the last samples of every open interval left out (transmission_data)
    min_interval_samples: int = 5
    map_points: int = 31
    methods: tuple = METHODS
    jackknife_groups: int = 8  # model-error uncertainty: groups of intervals of the jackknife
    jackknife_refits: bool = False  # also the jackknife by SLSQP refits (``uncertainty.jackknife``; slow)
    model_error: str = "max_lof_cluster"  # the reported interval (uncertainty.MODEL_ERROR_METHODS)

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any] | None,
                     where: str = "config estimation") -> "EstimationSettings":
        """Settings from a mapping such as config['estimation'] (the log choice, fit_logs,
        validate_logs and vehicle_log, ignored); an unknown key, also inside bounds, ga, hybrid_ga
        and slsqp, raises :class:`~rigenergy.errors.ConfigError` naming it and the allowed keys.
        A ga, hybrid_ga or slsqp mapping overrides the defaults of :class:`GASettings` and
        :class:`SLSQPSettings`."""
        d = dict(mapping or {})
        for k in LOG_KEYS:
            d.pop(k, None)
        check_keys(d, [f.name for f in fields(cls)], where)
        b = d.get("bounds", {})
        check_keys(b, PARAMETERS, where, "bounds.")
        bounds = tuple(tuple(b.get(k, default)) for k, default in zip(PARAMETERS, cls.bounds))
        ga_keys = [f.name for f in fields(GASettings)]
        for k in ("ga", "hybrid_ga"):
            check_keys(d.get(k, {}), ga_keys, where, f"{k}.")
        sl = dict(d.get("slsqp", {}))
        check_keys(sl, [f.name for f in fields(SLSQPSettings)], where, "slsqp.")
        if "starts" in sl:
            for s in sl["starts"]:
                if isinstance(s, Mapping):
                    check_keys(s, PARAMETERS, where, "slsqp.starts.")
            sl["starts"] = tuple(tuple(s[k] for k in PARAMETERS) if isinstance(s, Mapping) else tuple(s)
                                 for s in sl["starts"])
        methods = tuple(d.get("methods", METHODS))
        for m in methods:
            if m not in METHODS:
                raise ConfigError(where, f"unknown method {m!r}; allowed: {', '.join(METHODS)}", key="methods")
        from rigenergy.study.estimation.uncertainty import MODEL_ERROR_METHODS

        model_error = d.get("model_error", cls.model_error)
        if model_error not in MODEL_ERROR_METHODS:
            raise ConfigError(where, f"unknown model_error {model_error!r}; allowed: {', '.join(MODEL_ERROR_METHODS)}",
                              key="model_error")
        integrator = d.get("integrator", cls.integrator)
        if integrator not in INTEGRATORS:
            raise ConfigError(where, f"unknown integrator {integrator!r}; allowed: {', '.join(INTEGRATORS)}",
                              key="integrator")
        closing = d.get("closing_samples", cls.closing_samples)
        if not isinstance(closing, int) or isinstance(closing, bool) or closing < 0:
            raise ConfigError(where, f"expected a whole number >= 0, got {closing!r}", key="closing_samples")
        return cls(bounds=bounds, ga=GASettings(**d.get("ga", {})), slsqp=SLSQPSettings(**sl),
                   hybrid_ga=GASettings(**d.get("hybrid_ga", {"pop_size": 20, "n_gen": 8})),
                   substeps=int(d.get("substeps", cls.substeps)), integrator=integrator,
                   matched_start=bool(d.get("matched_start", cls.matched_start)),
                   closing_samples=closing, min_interval_samples=d.get("min_interval_samples", 5),
                   map_points=d.get("map_points", 31), methods=methods,
                   jackknife_groups=d.get("jackknife_groups", 8), jackknife_refits=bool(d.get("jackknife_refits", False)),
                   model_error=model_error)


#: The rigs the coverage evaluation can run on (docs/validation.md).
COVERAGE_RIGS = ("own", "variant")


@dataclass(frozen=True)
class CoverageSettings:
    """The coverage evaluation of the estimate's 95 % intervals (config ``estimation.coverage``):
    ``seeds`` cases per rig, each with true parameters drawn uniformly in ``ranges`` and the log's
    noise seeded, all from ``seed``."""

    seeds: int = 10
    seed: int = 20261218
    rigs: tuple = COVERAGE_RIGS
    scenario: str = "shipped"          # the own rig's scenario (config/rig/scenarios.yaml) ...
    own_log: str = "tv-track-01"       # ... and its log; the variant rig's log is va-deep
    ranges: tuple = ((0.9, 1.6), (6.0, 14.0), (0.025, 0.07))  # per PARAMETERS, around the nominal

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any] | None,
                     where: str = "config estimation.coverage") -> "CoverageSettings":
        d = dict(mapping or {})
        check_keys(d, [f.name for f in fields(cls)], where)
        r = d.get("ranges", {})
        check_keys(r, PARAMETERS, where, "ranges.")
        ranges = tuple(tuple(float(x) for x in r.get(k, default)) for k, default in zip(PARAMETERS, cls.ranges))
        for k, (lo, hi) in zip(PARAMETERS, ranges):
            if not 0.0 <= lo <= hi:
                raise ConfigError(where, f"expected 0 <= low <= high, got [{lo}, {hi}]", key=f"ranges.{k}")
        rigs = tuple(d.get("rigs", COVERAGE_RIGS))
        for rg in rigs:
            if rg not in COVERAGE_RIGS:
                raise ConfigError(where, f"unknown rig {rg!r}; allowed: {', '.join(COVERAGE_RIGS)}", key="rigs")
        if int(d.get("seeds", cls.seeds)) < 1:
            raise ConfigError(where, "expected at least 1 seed", key="seeds")
        return cls(seeds=int(d.get("seeds", cls.seeds)), seed=int(d.get("seed", cls.seed)), rigs=rigs,
                   scenario=str(d.get("scenario", cls.scenario)), own_log=str(d.get("own_log", cls.own_log)),
                   ranges=ranges)
