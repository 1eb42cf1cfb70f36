# Helpers shared by the rules: the config's checks when the DAG is built, target lists built
# from the validated config, and the library modules each rule really uses (rule inputs, so that
# an edit of the library reruns the rule).

import json
import re
from pathlib import Path

from snakemake.exceptions import WorkflowError

LIBRARY = Path("src/rigenergy")
MODES = ("qss", "dynamic")
CONFIG_FILE = "config/config.yaml"


def refuse(message):
    """End the DAG build with the one line `rigenergy` prints for the same fault, exit status 2
    (no Snakemake traceback; docs/reliability.md)."""
    import sys

    print(f"rigenergy: error: {message}", file=sys.stderr)
    sys.exit(2)


def _validate_config():
    """The config against its schema with the library's validator (defaults filled in place):
    an unknown key is one line naming it and the allowed keys; NaN and inf are refused."""
    from rigenergy.errors import RigenergyError
    from rigenergy.io.config import load_schema, validate

    try:
        validate(config, load_schema("config"), CONFIG_FILE)
    except RigenergyError as exc:
        refuse(exc)


#: What the DAG build learnt in earlier runs: each library file's imports (rigenergy.io.sources), the
#: vehicle, cycle and route files that loaded and the ingest manifest's entries (ingest.smk), by
#: modification time and size of the files (and of the library source that checked them).
DAG_CACHE = Path(".snakemake/rigenergy-dag-cache.json")


def _stamp(path):
    st = Path(path).stat()
    return [st.st_mtime_ns, st.st_size]


def _load_dag_cache():

    from rigenergy.io import sources

    sources.load_cache(DAG_CACHE.with_suffix(".imports.json"))
    try:
        data = json.loads(DAG_CACHE.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


DAG_STATE = _load_dag_cache()
_STATE_BEFORE = json.loads(json.dumps(DAG_STATE))  # a deep copy: save only what changed


def save_dag_cache():
    """Keep what this DAG build learnt for the next one (the Snakefile calls this last); a directory
    that cannot be written only means the next build learns it again."""
    import os

    from rigenergy.io import sources

    try:
        sources.save_cache(DAG_CACHE.with_suffix(".imports.json"))
        if DAG_STATE != _STATE_BEFORE or not DAG_CACHE.is_file():
            tmp = DAG_CACHE.with_name(f".{DAG_CACHE.name}.{os.getpid()}.tmp")
            tmp.write_text(json.dumps(DAG_STATE, sort_keys=True), encoding="utf-8")
            os.replace(tmp, DAG_CACHE)
    except OSError:
        pass


def _check_files():
    """Every vehicle and cycle file of the config (and a ddp case's route file) loads with the
    library's loaders: a bad file fails the DAG build, as it fails `rigenergy simulate`. A file that
    loaded in an earlier run is not loaded again while it, and the loaders' source, are unchanged."""
    from rigenergy.errors import RigenergyError
    from rigenergy.io.sources import library_files

    loaders = {str(p): _stamp(p) for p in library_files("parameters.vehicle", "simulation.cycle", root=LIBRARY)}
    if DAG_STATE.get("loaders") != loaders:
        DAG_STATE.update(loaders=loaders, checked={})
    checked = DAG_STATE.setdefault("checked", {})
    routes = {c["route"] for c in config.get("ddp", {}).get("cases", {}).values()} - set(config["cycles"])
    todo = [("vehicle", p) for p in config["vehicles"].values()] + [("cycle", p) for p in config["cycles"].values()]
    todo += [("route", p) for p in sorted(routes) if Path(p).is_file()]
    try:
        for kind, path in todo:
            key = f"{kind}|{path}"
            stamp = _stamp(path) if Path(path).is_file() else None
            if stamp is not None and checked.get(key) == stamp:
                continue
            if kind == "vehicle":
                from rigenergy.parameters.vehicle import load_vehicle

                load_vehicle(path)
            else:
                from rigenergy.simulation.cycle import load_cycle, load_route

                (load_cycle if kind == "cycle" else load_route)(path)
            checked[key] = _stamp(path)
    except RigenergyError as exc:
        refuse(exc)


def _check_config():
    """Cross-references the JSON schema cannot express; the error names the bad entry."""
    for i, run in enumerate(config["simulate"]):
        for kind in ("vehicle", "cycle"):
            names = sorted(config[f"{kind}s"])
            if run[kind] not in names:
                refuse(f"{CONFIG_FILE}: key 'simulate.{i}.{kind}': {run[kind]!r} is not a key of {kind}s "
                       f"(expected one of {names})")
    duty = config["duty"]
    for kind in ("vehicle", "cycle"):
        if duty[kind] not in config[f"{kind}s"]:
            refuse(f"{CONFIG_FILE}: key 'duty.{kind}': {duty[kind]!r} is not a key of {kind}s "
                   f"(expected one of {sorted(config[f'{kind}s'])})")
    listed = {(r["vehicle"], r["cycle"], r["mode"]) for r in config["simulate"]}
    missing = [m for m in MODES if (duty["vehicle"], duty["cycle"], m) not in listed]
    if missing:
        refuse(f"{CONFIG_FILE}: key 'simulate': the duty {duty['vehicle']}/{duty['cycle']} must be listed "
               f"in every mode; missing: {', '.join(missing)}")


_validate_config()
_check_config()
_check_files()


def run_id(vehicle, cycle, mode):
    """The stem of a run's result files, e.g. 'boomer__boomer_ramp__qss'."""
    return f"{vehicle}__{cycle}__{mode}"


def simulate_targets(ext="json", runs=None):
    """Result files of the simulation runs (default: every run listed in the config)."""
    runs = config["simulate"] if runs is None else runs
    return [f"results/simulate/{run_id(r['vehicle'], r['cycle'], r['mode'])}.{ext}" for r in runs]


def one_of(names):
    """A wildcard constraint matching exactly one of ``names``."""
    return "|".join(re.escape(n) for n in sorted(names))


def duty_runs():
    """The duty cycle's runs, one per mode."""
    d = config["duty"]
    return [{"vehicle": d["vehicle"], "cycle": d["cycle"], "mode": m} for m in MODES]


def duty_summaries():
    """Mode -> the duty summary JSON (named inputs of the figure rule)."""
    return dict(zip(MODES, simulate_targets("json", duty_runs())))


def library_modules(*modules):
    """The files of ``rigenergy.<module>`` (dotted, e.g. ``study.ddp.figures``) and of every
    rigenergy module they import (also imports inside functions), plus the package __init__
    files on the way and the package data they read (rigenergy.io.sources.library_files, which
    parses each source file once per run).

    Read from the sources' import statements, so the list stays right as the library grows;
    a name that is not a module (an imported function) is left out.
    """
    from rigenergy.io.sources import library_files

    return [str(p) for p in library_files(*modules, root=LIBRARY)]


def failed_job_logs(main_log):
    """The rule logs of the failed jobs named in Snakemake's log(s) of this run."""
    found = []
    paths = [main_log] if isinstance(main_log, (str, Path)) else list(main_log or [])
    text = "".join(Path(p).read_text(encoding="utf-8", errors="replace") for p in paths if p and Path(p).is_file())
    for m in re.finditer(r"^\s*log: (.+?) \(check log file\(s\) for error details\)$", text, re.MULTILINE):
        for path in m.group(1).split(", "):
            if path not in found:
                found.append(path)
    # the jobs that ended in a rigenergy error record their log themselves (rigenergy.io.rule), so
    # the list is complete also when the profile keeps Snakemake quiet
    from rigenergy.io.rule import FAILED_LOGS

    recorded = Path(FAILED_LOGS)
    if recorded.is_file():
        for path in recorded.read_text(encoding="utf-8").split():
            if path not in found:
                found.append(path)
        recorded.unlink(missing_ok=True)
    return found


def print_failed_logs(main_log):
    """onerror: the last line of each failed job's log, one line per job, on stderr."""
    import sys

    for path in failed_job_logs(main_log):
        lines = Path(path).read_text(encoding="utf-8", errors="replace").splitlines() if Path(path).is_file() else []
        last = next((ln for ln in reversed(lines) if ln.strip()), "(empty log)")
        print(f"failed: {path}: {last}", file=sys.stderr)
