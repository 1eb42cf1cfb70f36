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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rigenergy", description="Energy study of battery-electric drill rigs.")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="simulate a vehicle over a drive cycle and print a JSON summary")
    s.add_argument("--vehicle", required=True, help="vehicle parameter file (config/vehicles/*.yaml)")
    s.add_argument("--cycle", required=True, help="drive cycle (YAML segments/route or CSV)")
    s.add_argument("--mode", choices=["qss", "dynamic"], default="qss", help="quasi-static (backward) or dynamic (forward)")
    s.add_argument("--out", help="write the time series to this CSV (or .parquet) file")
    s.set_defaults(func=_cmd_simulate)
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
