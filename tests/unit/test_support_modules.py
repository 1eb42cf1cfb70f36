"""Direct tests of the support modules: number formats of the report, interpolation and select,
schema validation with defaults, byte-stable figure saving, the allocator switch, the energy
breakdown figure and the report's assembly from result files."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from rigenergy.errors import ConfigError
from rigenergy.io.config import validate
from rigenergy.numerics.interp import bilinear
from rigenergy.numerics.select import select
from rigenergy.plotting.style import new_figure, save_figure, style
from rigenergy.report.html import fmt, fmt_pct, fmt_small
from rigenergy.simulation.figures import energy_breakdown_figure, write_energy_breakdown

NBSP, MINUS = "\u00a0", "\u2212"


# ----------------------------------------------------------------------------- report number formats
def test_fmt_groups_thousands_with_no_break_spaces_and_uses_a_real_minus():
    assert fmt(12345.678, 1, "kWh") == f"12{NBSP}345.7{NBSP}kWh"
    assert fmt(-2.5, 2) == f"{MINUS}2.50"
    assert fmt(-0.0001, 2) == "0.00"  # no "-0.00"
    assert fmt(float("nan")) == fmt(None) == fmt(True) == "–"


def test_fmt_pct_and_fmt_small():
    assert fmt_pct(0.951) == f"95.1{NBSP}%"
    assert fmt_small(-3.552713678800501e-15) == f"{MINUS}3.55e{MINUS}15{NBSP}kWh"
    assert fmt_small(0.0, "") == "0"


# ----------------------------------------------------------------------------- numerics
def test_bilinear_gives_nan_for_nan_not_an_index_error():
    x, y = np.array([0.0, 1.0, 2.0]), np.array([0.0, 10.0])
    z = np.arange(6.0).reshape(3, 2)
    out = bilinear(x, y, z, np.array([0.5, np.nan, 5.0, -1.0]), np.array([5.0, 5.0, np.nan, 20.0]))
    assert np.isnan(out[1]) and np.isnan(out[2])
    assert out[0] == pytest.approx(0.5 * 2.0 + 0.5) and out[3] == pytest.approx(1.0)


def test_bilinear_reproduces_a_plane_and_clamps_at_the_edges():
    x, y = np.array([0.0, 1.0, 3.0]), np.array([10.0, 20.0])
    z = 2.0 * x[:, None] + 0.5 * y[None, :]  # a plane is interpolated exactly
    assert bilinear(x, y, z, 2.0, 15.0) == pytest.approx(2.0 * 2.0 + 0.5 * 15.0)
    assert bilinear(x, y, z, np.array([0.5, 2.5]), 12.0) == pytest.approx([1.0 + 6.0, 5.0 + 6.0])
    assert bilinear(x, y, z, -5.0, 99.0) == pytest.approx(z[0, -1])  # clamped, not extrapolated


def test_select_is_where_for_arrays_and_a_branch_in_compiled_code():
    assert np.array_equal(select(np.array([True, False]), 1.0, 2.0), [1.0, 2.0])
    from rigenergy.numerics.jit import register
    register()  # the numba overload is installed where a kernel runs (numerics.jit)

    @numba.njit
    def f(v):
        return select(v > 0.0, v, 0.0)

    assert f(3.0) == 3.0 and f(-1.0) == 0.0


def test_fma_is_one_rounding_in_compiled_code_and_two_in_numpy():
    """(1 + 2^-27)(1 - 2^-27) - 1 is exactly -2^-54: the fused multiply-add gives it, the product
    rounded first gives 0 (the product rounds to 1)."""
    from rigenergy.numerics.fma import fma
    from rigenergy.numerics.jit import register
    register()
    a, b, c = 1.0 + 2.0 ** -27, 1.0 - 2.0 ** -27, -1.0

    @numba.njit
    def f(a, b, c):
        return fma(a, b, c)

    assert f(a, b, c) == -(2.0 ** -54)
    assert fma(a, b, c) == 0.0
    assert np.array_equal(fma(np.array([a, 2.0]), np.array([b, 3.0]), c), [0.0, 5.0])  # numpy: elementwise
    assert f(2.0, 3.0, 1.0) == 7.0


def test_interp_segments_is_np_interp_to_within_rounding_inside_outside_at_knots_and_for_nan():
    from rigenergy.numerics.interp import interp_segments, segment_table
    from rigenergy.numerics.jit import register
    register()
    xp = np.array([0.0, 5.0, 10.0, 30.0, 60.0, 90.0, 100.0])
    fp = np.array([2.9, 3.1, 3.2, 3.25, 3.3, 3.45, 3.6])
    knots, a, b = segment_table(xp, fp)
    assert len(a) == len(b) == len(xp) + 1 and b[0] == b[-1] == 0.0

    @numba.njit
    def f(x, scale):
        return interp_segments(x, knots, a, b, scale)

    rng = np.random.default_rng(7)
    xs = np.concatenate([rng.uniform(-20.0, 120.0, 500), xp, [-1e9, 1e9]])
    for x in xs:
        assert f(x, 96.0) == pytest.approx(96.0 * np.interp(x, xp, fp), rel=4e-16, abs=0.0), x
    assert np.isnan(f(np.nan, 96.0))


# ----------------------------------------------------------------------------- schema validation
SCHEMA = {"type": "object", "additionalProperties": False,
          "properties": {"gravity_mps2": {"type": "number", "exclusiveMinimum": 0, "default": 9.80665},
                         "block": {"type": "object", "default": {},
                                   "properties": {"dt_s": {"type": "number", "default": 0.01}}}}}


def test_validate_fills_nested_defaults_from_the_schema():
    data = validate({}, SCHEMA, "f.yaml")
    assert data == {"gravity_mps2": 9.80665, "block": {"dt_s": 0.01}}


@pytest.mark.parametrize("data, key, words", [
    ({"gravity": 1.0}, "gravity", "unknown key; allowed here: block, gravity_mps2"),
    ({"gravity_mps2": -1.0}, "gravity_mps2", "expected a number > 0"),
    ({"block": {"dt_s": float("nan")}}, "block.dt_s", "expected a finite number"),
])
def test_validate_names_the_file_the_key_and_the_expectation(data, key, words):
    with pytest.raises(ConfigError) as exc:
        validate(data, SCHEMA, "f.yaml")
    text = str(exc.value)
    assert "f.yaml" in text and key in text and words in text


# ----------------------------------------------------------------------------- figures
def _figure():
    with style():
        fig = new_figure(4.0, 3.0)
        ax = fig.subplots()
        ax.plot([0, 1, 2], [1, 0, 2])
        ax.set_xlabel("time (s)")
    return fig


def test_save_figure_is_byte_stable_and_atomic(tmp_path):
    a, b = save_figure(_figure(), tmp_path / "a.png"), save_figure(_figure(), tmp_path / "b.png")
    assert a.read_bytes() == b.read_bytes() and a.read_bytes().startswith(b"\x89PNG")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png"]  # no temporary left behind


def _summary(mode, battery, terms, losses, aux):
    return {"mode": mode, "vehicle": "v", "cycle": "c", "duration_s": 600.0, "distance_m": 800.0,
            "battery_energy_kWh": battery, "energy_terms_kWh": terms, "losses_kWh": losses, "auxiliary_kWh": aux,
            "ledger": {"residual_kWh": battery - sum(terms.values()) - sum(losses.values()) - aux}}


def test_energy_breakdown_figure_shows_every_term_above_half_a_watt_hour(tmp_path):
    s = {"qss": _summary("qss", 2.0, {"grade": 1.5, "rolling": 0.3, "aerodynamic": 1e-5}, {"motor": 0.1}, 0.1),
         "dynamic": _summary("dynamic", 2.01, {"grade": 1.5, "rolling": 0.31, "aerodynamic": 1e-5}, {"motor": 0.1}, 0.1)}
    fig = energy_breakdown_figure(s)
    labels = [t.get_text() for ax in fig.axes for t in ax.get_yticklabels()]
    assert "Grade (potential energy)" in labels and "Motor" in labels
    assert "Aerodynamic drag" not in labels  # 0.01 Wh: left out and named in the note
    assert "Aerodynamic drag" in fig._supxlabel.get_text()  # the note under the panels
    paths = {}
    for mode, summ in s.items():
        paths[mode] = tmp_path / f"{mode}.json"
        paths[mode].write_text(json.dumps(summ))
    out = write_energy_breakdown(paths, tmp_path / "fig.png")
    assert out.read_bytes().startswith(b"\x89PNG")
    with pytest.raises(ValueError):
        energy_breakdown_figure({})


# ----------------------------------------------------------------------------- allocator tuning
def test_importing_rigenergy_does_not_tune_the_allocator_but_tune_does():
    code = ("import rigenergy, rigenergy._alloc as a; before = a.applied; "
            "import rigenergy.simulation.qss; after_import = a.applied; print(before, after_import, a.tune())")
    env = {k: v for k, v in os.environ.items() if k != "RIGENERGY_NO_MALLOPT"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout.split()
    assert out[:2] == ["False", "False"]
    if sys.platform.startswith("linux"):
        assert out[2] == "True"
    env["RIGENERGY_NO_MALLOPT"] = "1"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout.split()
    assert out == ["False", "False", "False"]


def test_job_environment_sets_what_is_unset_and_keeps_what_the_user_set():
    from rigenergy._alloc import JOB_ENVIRONMENT, job_environment

    env = {"OPENBLAS_NUM_THREADS": "4", "PATH": "/bin"}
    added = job_environment(env)
    assert env["OPENBLAS_NUM_THREADS"] == "4"  # the user's value stays
    assert env["NUMPY_MADVISE_HUGEPAGE"] == "0" and added == {"NUMPY_MADVISE_HUGEPAGE": "0"}
    assert env["PATH"] == "/bin"
    assert job_environment(env) == {}  # nothing left to set
    assert set(JOB_ENVIRONMENT) == {"OPENBLAS_NUM_THREADS", "NUMPY_MADVISE_HUGEPAGE"}


def test_the_command_line_sets_the_job_environment_before_numpy_is_imported():
    """In a fresh process the command line's job environment reaches numpy: its arrays get no huge
    pages, and the processes it starts (calibration workers) inherit one BLAS thread."""
    code = ("import os, sys\n"
            "from rigenergy.cli import main\n"
            "assert 'numpy' not in sys.modules\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "from numpy._core import multiarray\n"
            "print(os.environ['OPENBLAS_NUM_THREADS'], multiarray._get_madvise_hugepage())\n")
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "NUMPY_MADVISE_HUGEPAGE")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert out.split()[-2:] == ["1", "False"]


def test_the_snakefile_sets_the_job_environment_before_its_rules():
    from conftest import REPO

    text = (REPO / "Snakefile").read_text(encoding="utf-8")
    assert "job_environment()" in text
    assert text.index("job_environment()") < text.index("include:")


# ----------------------------------------------------------------------------- the report's assembly
def test_write_report_from_the_duty_runs_alone(tmp_path, vehicles_dir, cycles_dir):
    """With no stage but the simulations configured, the report has the duty, runs and provenance
    sections in that order, and the duty energies of the summaries."""
    from rigenergy.report.build import write_report
    from rigenergy.simulation.run import simulate_stage

    files = []
    for mode in ("qss", "dynamic"):
        stem = tmp_path / f"test_vehicle__slope_route__{mode}"
        s = simulate_stage(vehicles_dir / "test_vehicle.yaml", cycles_dir / "slope_route.yaml", mode,
                           stem.with_suffix(".json"), stem.with_suffix(".parquet"))
        files.append(str(stem.with_suffix(".json")))
        assert s["mode"] == mode
    write_energy_breakdown({"qss": files[0], "dynamic": files[1]}, tmp_path / "energy_breakdown.png")
    config = {"duty": {"vehicle": "test_vehicle", "cycle": "slope_route"}, "report": {"title": "T"}}
    counts = write_report(tmp_path / "report.html", config, summaries=files,
                          energy_breakdown=str(tmp_path / "energy_breakdown.png"), benchmark_dir=tmp_path / "none")
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert counts == {"runs": 2, "figures": 1}
    order = [html.index(f'<section id="{a}">') for a in ("duty", "runs", "provenance")]
    assert order == sorted(order)
    for f in files:
        energy = json.loads(open(f).read())["battery_energy_kWh"]
        assert f"{energy:.3f}{NBSP}kWh" in html


def test_validate_blocks_checks_only_the_blocks_a_command_reads(repo_root):
    """The study schema is packaged: a command reading two blocks checks them (defaults filled),
    and a partial config file without them is fine."""
    from rigenergy.io.config import load_schema, read_yaml, validate_blocks

    assert load_schema("config")["properties"]["discrepancy"]["$ref"] == "discrepancy.schema.yaml"
    cfg = validate_blocks(read_yaml(repo_root / "config/config.yaml"), "config.yaml", ("ingest", "discrepancy"))
    assert cfg["discrepancy"]["margin"] > 0  # filled behind the $ref
    assert validate_blocks({"report": {"x": 1}}, "partial.yaml", ("ingest",)) == {"report": {"x": 1}}
    with pytest.raises(ConfigError, match="partial.yaml: key 'ingest.grid_hz': expected a finite number"):
        validate_blocks({"ingest": {"grid_hz": float("inf")}}, "partial.yaml", ("ingest",))
