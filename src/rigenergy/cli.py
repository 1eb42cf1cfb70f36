"""The ``rigenergy`` command line. Bad input: one line on stderr, exit status 2, no traceback."""

from __future__ import annotations

import argparse
import sys

from rigenergy import _alloc
from rigenergy.errors import RigenergyError, error_line


def _cmd_simulate(args) -> int:
    from rigenergy.io.files import write_table
    from rigenergy.simulation.run import simulate_files

    summary, frame = simulate_files(args.vehicle, args.cycle, args.mode, trace={"accept_miss": args.accept_trace_miss},
                                    series=bool(args.out), engine=args.engine)
    if "trace_miss" in summary:
        print(f"rigenergy: warning: trace miss accepted: {summary['trace_miss']['message']}", file=sys.stderr)
    if args.out:
        write_table(args.out, frame)
    _emit(summary, args)
    return 0


def _cmd_make_logs(args) -> int:
    from rigenergy.io.files import to_json
    from rigenergy.synthetic.rig import make_logs

    truth = make_logs(args.scenario, args.seed, args.out, truth_path=args.truth, scenarios_path=args.scenarios,
                      vehicles_dir=args.vehicles)
    sys.stdout.write(to_json({"scenario": truth["scenario"], "seed": truth["seed"], "out": args.out,
                              "logs": sorted(truth["logs"])}))
    return 0


def _cmd_ingest(args) -> int:
    from rigenergy.study.ingest.settings import IngestSettings
    from rigenergy.study.ingest.stage import ingest
    from rigenergy.io.files import to_json

    settings = IngestSettings(**{k: v for k, v in (("grid_hz", args.grid_hz), ("max_gap_s", args.max_gap_s))
                                 if v is not None})
    summary = ingest(args.raw, args.out, args.vehicles, settings, figures_dir=args.figures)
    sys.stdout.write(to_json(summary))
    return 0


def _cmd_estimate_transmission(args) -> int:
    from rigenergy.study.estimation.stage import estimate_from_raw

    out = estimate_from_raw(args.raw, args.log, args.method, args.out, config_path=args.config,
                            vehicles_dir=args.vehicles)
    from rigenergy.io.files import to_json

    sys.stdout.write(to_json(out))
    return 0


def _cmd_ddp(args) -> int:
    from pathlib import Path

    from rigenergy.study.ddp.options import DDPOptions
    from rigenergy.study.ddp.stage import optimise_files, write_outputs

    opts = {"max_trip_time_s": args.max_trip_time_s, "alpha_v": args.alpha_v, "alpha_a": args.alpha_a,
            "v_opt_kmh": args.v_opt_kmh, "ds_m": args.ds_m, "n_speeds": args.n_speeds}
    result = optimise_files(args.vehicle, args.route, DDPOptions(**opts))
    out = Path(args.out)
    write_outputs(result, out / "trajectory.csv", out / "summary.json")
    _emit(result.summary, args)
    return 0


def _cmd_discrepancy(args) -> int:
    from rigenergy.study.discrepancy.settings import Settings, settings_from_config
    from rigenergy.study.discrepancy.stage import run_raw
    from rigenergy.io.files import to_json

    # the config's `discrepancy` block is validated with the packaged schema the workflow uses
    settings = settings_from_config(args.config) if args.config else Settings()
    f = run_raw(args.raw, args.out, args.vehicles, settings, transmission_path=args.transmission,
                calibration_path=args.calibration)
    sys.stdout.write(to_json({"verdict": f["verdict"], "effects": [{k: e[k] for k in ("id", "value", "uncertainty")}
                                                                 for e in f["effects"]],
                              "logs": {i: lf["verdict"] for i, lf in f["logs"].items()}, "out": args.out}))
    return 0


def _cmd_calibrate(args) -> int:
    from rigenergy.io.config import read_yaml
    from rigenergy.io.files import to_json
    from rigenergy.study.discrepancy import calibration_record as cr
    from rigenergy.study.discrepancy.settings import WORKFLOW_KEYS, validated_block

    # the block as the workflow passes it: validated, defaults filled, the workflow's own keys apart
    block = validated_block(read_yaml(args.config), args.config)
    settings = {k: v for k, v in block.items() if k not in WORKFLOW_KEYS}
    if args.write:
        rec = cr.write_record(settings, block["calibration"], args.record, workers=args.workers)
        out = {"record": args.record, "fingerprint": rec["fingerprint"], "written": True,
               "seconds": rec["calibration"]["seconds"], "settings": rec["calibration"]["settings"]}
        sys.stdout.write(to_json(out))
        return 0
    st = cr.status(settings, block["calibration"], args.record)
    sys.stdout.write(to_json({"record": args.record, "fresh": st["fresh"], "fingerprint": st["fingerprint"],
                              "record_fingerprint": st["record_fingerprint"], "changed": st["changed"]}))
    if not st["fresh"]:
        print(f"rigenergy: the calibration record {args.record} is stale; refresh it: {cr.REFRESH}", file=sys.stderr)
    return 0 if st["fresh"] else 1


def _cmd_shift(args) -> int:
    from rigenergy.io.config import read_yaml
    from rigenergy.io.files import to_json
    from rigenergy.study.shift.stage import output_names, shift_stage

    cfg = read_yaml(args.config).get("shift", {}) if args.config else {}
    names = output_names(args.out)
    s = shift_stage(args.vehicle, args.shift, cfg, names["summary"], names["charging"], names["timeseries_full"],
                    names["timeseries_dp"])
    sys.stdout.write(to_json({k: s[k] for k in ("shift", "vehicle", "grid_kWh", "soc_start_pct", "soc_end_pct",
                                                "soc_min_pct", "battery_peak_C", "motor_peak_C")}
                             | {"ledger": s["ledger"], "years_to_end_of_life": s["ageing"]["years_to_end_of_life"],
                                "out": args.out}))
    return 0


# ----------------------------------------------------------------------------- version, output format

class _VersionAction(argparse.Action):
    """``--version``: the installed distribution's version, looked up only when asked for
    (importlib.metadata costs about 60 ms, which every other command would pay at start)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0,
                         help=help or "show the installed version and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib import metadata

        try:
            version = metadata.version("rigenergy")
        except metadata.PackageNotFoundError:  # pragma: no cover - running from a source tree without install
            version = "unknown (not installed)"
        sys.stdout.write(f"rigenergy {version}\n")  # where argparse's own version action prints it
        parser.exit()


def _add_version(p: argparse.ArgumentParser) -> None:
    p.add_argument("--version", action=_VersionAction)


def _add_format(p: argparse.ArgumentParser) -> None:
    p.add_argument("--format", choices=["json", "table"], default="json",
                   help="json: the summary as JSON (keys in docs/outputs.md, the default); table: the same "
                        "numbers as aligned 'key  value' lines for reading")


def _flat(obj, prefix: str = ""):
    """(dotted key, value) of every leaf of a JSON-like summary, in key order."""
    if isinstance(obj, dict):
        for k in sorted(obj):
            yield from _flat(obj[k], f"{prefix}{k}." if not isinstance(obj[k], dict) or obj[k] else f"{prefix}{k}")
    elif isinstance(obj, list) and obj and all(isinstance(v, dict) for v in obj):
        for i, v in enumerate(obj):
            yield from _flat(v, f"{prefix.rstrip('.')}[{i}].")
    else:
        yield prefix.rstrip("."), obj


def summary_table(summary) -> str:
    """A summary as aligned lines: the dotted key (its unit is in its name) and the value."""
    from rigenergy.report.numbers import num

    rows = []
    for key, v in _flat(summary):
        if isinstance(v, list):
            text = ", ".join(num(x, "value") if isinstance(x, (int, float)) and not isinstance(x, bool) else str(x)
                             for x in v)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            text = num(v, "value").replace("\u00a0", " ").replace("\u2212", "-")
        else:
            text = str(v)
        rows.append((key, text))
    width = max((len(k) for k, _ in rows), default=0)
    return "".join(f"{k.ljust(width)}  {t}\n" for k, t in rows)


def _emit(summary, args) -> None:
    from rigenergy.io.files import to_json

    sys.stdout.write(summary_table(summary) if getattr(args, "format", "json") == "table" else to_json(summary))


# ----------------------------------------------------------------------------- run STAGE, tables

def _cmd_run(args) -> int:
    from rigenergy.stages import run_stage

    return run_stage(args.stage, args.cores, directory=args.directory, force=args.force, dry_run=args.dry_run,
                     extra=tuple(args.snakemake_args))


def _cmd_tables(args) -> int:
    from pathlib import Path

    from rigenergy.io.config import read_yaml
    from rigenergy.report.build import discover_inputs, write_tables

    config = read_yaml(args.config) if Path(args.config).is_file() else {}
    duty = config.get("duty") or {"vehicle": "boomer", "cycle": "boomer_ramp"}
    xlsx = Path(args.out) / "tables.xlsx" if args.xlsx else None
    paths = write_tables(args.out, duty, **discover_inputs(args.results, config), xlsx=xlsx)
    if args.xlsx and not any(str(p).endswith(".xlsx") for p in paths):
        print("rigenergy: openpyxl is not installed: wrote the CSV files only (pip install openpyxl)", file=sys.stderr)
    for p in paths:
        print(p)
    return 0


def _add_stage_commands(sub, stages: bool = True) -> None:
    """``rigenergy run STAGE`` (one sub-command per workflow stage; with ``stages`` False only the
    ``run`` entry itself, for a command line that is not ``run``) and ``rigenergy tables``."""
    r = sub.add_parser("run", help="run one workflow stage (and what it needs) through Snakemake",
                       description="Bring one stage's outputs up to date: snakemake --cores N --until RULE, which "
                                   "runs the rule's script (it calls the stage's library function with the inputs "
                                   "and settings the workflow computes from config/config.yaml) and, first, any "
                                   "upstream stage whose outputs are missing or stale.")
    if stages:
        _add_stages(r)
    t = sub.add_parser("tables", help="write every table of the report as CSV (optionally one .xlsx)",
                       description="Write OUT/<name>.csv for every table of the report from the results in RESULTS "
                                   "(raw values, units in the headers; docs/report.md); with --xlsx also "
                                   "OUT/tables.xlsx when openpyxl is installed.")
    t.add_argument("--out", required=True, metavar="DIR", help="output directory")
    t.add_argument("--results", default="results", help="the results directory (default results)")
    t.add_argument("--config", default="config/config.yaml", help="study config (its duty block and run order)")
    t.add_argument("--xlsx", action="store_true", help="also write OUT/tables.xlsx (needs openpyxl)")
    t.set_defaults(func=_cmd_tables)


def _add_stages(r) -> None:
    """One sub-command of ``rigenergy run`` per workflow stage (rigenergy.stages)."""
    from rigenergy.stages import STAGES

    stages = r.add_subparsers(dest="stage", required=True, metavar="STAGE")
    for st in STAGES:
        summary = st.summary.replace("%", "%%")  # argparse expands %-formats in help texts
        q = stages.add_parser(st.name, help=summary,
                              description=f"{summary}. Rule {st.rule}; its script calls {st.function}"
                                          + (f"; see {st.docs}." if st.docs else "."))
        q.add_argument("--cores", type=int, default=2, help="cores for Snakemake (default 2)")
        q.add_argument("--force", action="store_true", help="rerun this stage's jobs even if up to date")
        q.add_argument("--dry-run", action="store_true", help="only list the jobs that would run")
        q.add_argument("--directory", default=".", help="the repository (where the Snakefile is; default .)")
        q.add_argument("snakemake_args", nargs="*", metavar="-- SNAKEMAKE_ARG",
                       help="further Snakemake arguments after --, e.g. -- --quiet reason")
        q.set_defaults(func=_cmd_run)


def build_parser(stage_commands: bool = True) -> argparse.ArgumentParser:
    """The command line; ``stage_commands`` False leaves out the sub-commands of ``run`` (the stage
    registry), which only ``rigenergy run ...`` needs."""
    p = argparse.ArgumentParser(prog="rigenergy", description="Energy study of battery-electric drill rigs.")
    _add_version(p)
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="simulate a vehicle over a drive cycle and print a JSON summary")
    s.add_argument("--vehicle", required=True, help="vehicle parameter file (config/vehicles/*.yaml)")
    s.add_argument("--cycle", required=True, help="drive cycle (YAML segments/route or CSV)")
    s.add_argument("--mode", choices=["qss", "dynamic"], default="qss", help="quasi-static (backward) or dynamic (forward)")
    s.add_argument("--out", help="write the time series to this CSV (or .parquet) file")
    s.add_argument("--engine", choices=["numpy", "compiled"], default="numpy",
                   help="QSS engine: numpy (default; numba is not loaded) or compiled (numba, one exact SOC pass; "
                        "pays off when iterating in one process; docs/model.md)")
    s.add_argument("--accept-trace-miss", action="store_true",
                   help="accept a drive the powertrain cannot follow and report the shortfall under `trace_miss` "
                        "(default: refuse it, exit 2; tolerances in docs/reliability.md)")
    _add_format(s)
    s.set_defaults(func=_cmd_simulate)
    g = sub.add_parser("ingest", help="check raw test logs (manifest.yaml + CSV/MF4) and clean them onto a uniform grid",
                       description="Check every log of RAW/manifest.yaml and write OUT/<id>.parquet, "
                                   "OUT/<id>.quality.json and FIGURES/<id>_quality.png; nothing is written if "
                                   "any log is bad (docs/ingest.md).")
    g.add_argument("--raw", required=True, help="raw-log directory holding manifest.yaml (e.g. data/raw)")
    g.add_argument("--out", required=True, help="output directory of the cleaned tables and quality records")
    g.add_argument("--vehicles", default="config/vehicles", help="directory of the vehicle files the manifest names")
    g.add_argument("--figures", help="output directory of the data-quality figures (default: --out)")
    g.add_argument("--grid-hz", type=float, help="rate of the output grid (default 10)")
    g.add_argument("--max-gap-s", type=float, help="longest gap that is interpolated (default 1.0 s)")
    g.set_defaults(func=_cmd_ingest)
    e = sub.add_parser("estimate-transmission",
                       help="estimate transmission inertia and friction from one raw log (open-clutch intervals)")
    e.add_argument("--raw", required=True, help="raw-log directory with manifest.yaml")
    e.add_argument("--log", required=True, help="log id in the manifest")
    e.add_argument("--method", choices=["ga", "slsqp", "hybrid"], default="hybrid",
                   help="pymoo GA, SLSQP from the configured starts, or a small GA then SLSQP (default)")
    e.add_argument("--out", required=True, help="directory for estimate.json")
    e.add_argument("--config", default="config/config.yaml", help="study config (its ingest and estimation blocks)")
    e.add_argument("--vehicles", default="config/vehicles", help="directory of vehicle files")
    e.set_defaults(func=_cmd_estimate_transmission)
    d = sub.add_parser(
        "ddp", help="optimise the speed over a route by deterministic dynamic programming (docs/ddp.md)",
        description="Optimise the speed profile of a vehicle over a route (distance-staged deterministic dynamic "
                    "programming, thesis 3.10) and write OUT/trajectory.csv and OUT/summary.json; the summary is "
                    "also printed. Cost: battery energy [J] + A * int 1/(3.6 v) dt + B * int (v - v_opt)^2 dt "
                    "(v in m/s, t in s); with --max-trip-time-s, a Lagrange multiplier on the trip time is found "
                    "by bisection. Start and end at standstill.")
    d.add_argument("--vehicle", required=True, metavar="FILE", help="vehicle parameter file (config/vehicles/*.yaml)")
    d.add_argument("--route", required=True, metavar="FILE",
                   help="route: YAML with a `route` list (length_m, grade_pct, max_speed_kmh) or CSV with columns "
                        "distance_m, grade_pct[, max_speed_kmh], each row a section ending at distance_m")
    d.add_argument("--max-trip-time-s", type=float, metavar="T",
                   help="longest allowed trip time in s (default: none, no time limit)")
    d.add_argument("--alpha-v", type=float, default=0.0, metavar="A",
                   help="weight of the slow-driving penalty int 1/(3.6 v) dt, in J m/s^2 (default 0)")
    d.add_argument("--alpha-a", type=float, default=0.0, metavar="B",
                   help="weight of the speed-deviation penalty int (v - v_opt)^2 dt, in J s/m^2 (default 0)")
    d.add_argument("--v-opt-kmh", type=float, metavar="V",
                   help="v_opt of the deviation penalty in km/h (required when --alpha-a > 0)")
    d.add_argument("--ds-m", type=float, default=2.0, metavar="D", help="distance step of the stages in m (default 2)")
    d.add_argument("--n-speeds", type=int, default=200, metavar="N",
                   help="points of the speed grid from 0 to the highest allowed speed (default 200)")
    d.add_argument("--out", required=True, metavar="DIR", help="output directory for trajectory.csv and summary.json")
    _add_format(d)
    d.set_defaults(func=_cmd_ddp)
    q = sub.add_parser("discrepancy", help="name the effects the model misses in raw logs (docs/discrepancy.md)",
                       description="Replay the logs of RAW/manifest.yaml through the model, name the missing effects "
                                   "and write OUT/findings.json, OUT/model_patch.yaml and OUT/figures/.")
    q.add_argument("--raw", required=True, help="raw-log directory holding manifest.yaml")
    q.add_argument("--out", required=True, help="output directory")
    q.add_argument("--vehicles", default="config/vehicles", help="directory of the vehicle files the manifest names")
    q.add_argument("--transmission", help="transmission.json of the estimation stage (default: the vehicle file's values)")
    q.add_argument("--config", help="study config whose `discrepancy` block sets the search (default: built-in)")
    q.add_argument("--calibration", help="calibration.json of rule discrepancy_calibration: margin, thresholds and "
                                         "gap floors from effect-free logs (default: the built-in calibrated values)")
    q.set_defaults(func=_cmd_discrepancy)
    c = sub.add_parser("calibrate", help="check (or, with --write, recompute) the committed discrepancy calibration "
                                         "record (docs/discrepancy.md)",
                       description="Compare the fingerprint of the discrepancy calibration's inputs (the config's "
                                   "`discrepancy` block, config/rig/scenarios.yaml, the rig's vehicle file, the "
                                   "library source it runs) with the committed record's: exit 0 when it is fresh, "
                                   "1 when stale (naming what changed). --write computes the calibration (about a "
                                   "minute of CPU) and writes the record.")
    c.add_argument("--config", default="config/config.yaml", help="study config (default config/config.yaml)")
    c.add_argument("--record", default="data/calibration/discrepancy_calibration.json",
                   help="the committed record (default data/calibration/discrepancy_calibration.json)")
    c.add_argument("--write", action="store_true", help="compute the calibration and write the record")
    c.add_argument("--workers", type=int, default=1, help="processes for the computation (default 1)")
    c.set_defaults(func=_cmd_calibrate)
    h = sub.add_parser("shift", help="simulate a whole shift (tram, drilling, charging, heat, ageing; docs/shift.md)",
                       description="Simulate the shift at full charging power and with the charging chosen by "
                                   "dynamic programming; write OUT/summary.json, OUT/charging.json and the time series "
                                   "OUT/timeseries_full.parquet, OUT/timeseries_dp.parquet. An infeasible shift names "
                                   "the period, the time and the limit.")
    h.add_argument("--vehicle", required=True, metavar="FILE", help="vehicle parameter file (config/vehicles/*.yaml)")
    h.add_argument("--shift", required=True, metavar="FILE", help="shift description (config/shifts/*.yaml)")
    h.add_argument("--out", required=True, metavar="DIR", help="output directory")
    h.add_argument("--config", metavar="FILE", help="study config whose `shift` block sets the thermal, ageing and "
                                                    "DP settings (default: the built-in [A] values)")
    h.set_defaults(func=_cmd_shift)
    m = sub.add_parser("make-logs", help="make test logs with the virtual test rig (synthetic data)")
    m.add_argument("--scenario", required=True, help="scenario name in the scenarios file")
    m.add_argument("--seed", required=True, type=int, help="seed of every random choice")
    m.add_argument("--out", required=True, help="directory for manifest.yaml and the CSV logs")
    m.add_argument("--truth", help="where to write the truth file (default: OUT/truth.yaml)")
    m.add_argument("--scenarios", default="config/rig/scenarios.yaml", help="scenarios file")
    m.add_argument("--vehicles", default="config/vehicles", help="directory of vehicle files")
    m.set_defaults(func=_cmd_make_logs)
    _add_stage_commands(sub, stage_commands)
    return p


def main(argv=None) -> int:
    _alloc.job_environment()  # before numpy is imported (the commands import it lazily)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(stage_commands=argv[:1] == ["run"]).parse_args(argv)
    _alloc.tune()  # the command line asks for the allocator tuning; importing rigenergy never does
    try:
        return args.func(args)
    except RigenergyError as exc:
        print(f"rigenergy: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # permissions, a full disk, a missing directory: the path and the reason
        print(f"rigenergy: error: {error_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rigenergy: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
