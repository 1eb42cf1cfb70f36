"""The ``rigenergy`` command line. Bad input: one line on stderr, exit status 2, no traceback."""

from __future__ import annotations

import argparse
import sys

from .errors import RigenergyError


def _cmd_simulate(args) -> int:
    from .io import to_json, write_table
    from .simulate import simulate_files

    summary, frame = simulate_files(args.vehicle, args.cycle, args.mode)
    if args.out:
        write_table(args.out, frame)
    sys.stdout.write(to_json(summary))
    return 0


def _cmd_make_logs(args) -> int:
    from .io import to_json
    from .rig import make_logs

    truth = make_logs(args.scenario, args.seed, args.out, truth_path=args.truth, scenarios_path=args.scenarios,
                      vehicles_dir=args.vehicles)
    sys.stdout.write(to_json({"scenario": truth["scenario"], "seed": truth["seed"], "out": args.out,
                              "logs": sorted(truth["logs"])}))
    return 0


def _cmd_ingest(args) -> int:
    from .ingest import IngestSettings, ingest
    from .io import to_json

    settings = IngestSettings(**{k: v for k, v in (("grid_hz", args.grid_hz), ("max_gap_s", args.max_gap_s))
                                 if v is not None})
    summary = ingest(args.raw, args.out, args.vehicles, settings, figures_dir=args.figures)
    sys.stdout.write(to_json(summary))
    return 0


def _cmd_estimate_transmission(args) -> int:
    from .validation_stage import estimate_from_raw

    out = estimate_from_raw(args.raw, args.log, args.method, args.out, config_path=args.config,
                            vehicles_dir=args.vehicles)
    from .io import to_json

    sys.stdout.write(to_json(out))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rigenergy", description="Energy study of battery-electric drill rigs.")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="simulate a vehicle over a drive cycle and print a JSON summary")
    s.add_argument("--vehicle", required=True, help="vehicle parameter file (config/vehicles/*.yaml)")
    s.add_argument("--cycle", required=True, help="drive cycle (YAML segments/route or CSV)")
    s.add_argument("--mode", choices=["qss", "dynamic"], default="qss", help="quasi-static (backward) or dynamic (forward)")
    s.add_argument("--out", help="write the time series to this CSV (or .parquet) file")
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
    m = sub.add_parser("make-logs", help="make test logs with the virtual test rig (synthetic data)")
    m.add_argument("--scenario", required=True, help="scenario name in the scenarios file")
    m.add_argument("--seed", required=True, type=int, help="seed of every random choice")
    m.add_argument("--out", required=True, help="directory for manifest.yaml and the CSV logs")
    m.add_argument("--truth", help="where to write the truth file (default: OUT/truth.yaml)")
    m.add_argument("--scenarios", default="config/rig/scenarios.yaml", help="scenarios file")
    m.add_argument("--vehicles", default="config/vehicles", help="directory of vehicle files")
    m.set_defaults(func=_cmd_make_logs)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except RigenergyError as exc:
        print(f"rigenergy: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rigenergy: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
