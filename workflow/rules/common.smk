# Helpers shared by the rules: target lists built from the validated config, and the library
# modules each rule really uses (rule inputs, so that an edit of the library reruns the rule).

import ast
import re
from pathlib import Path

from snakemake.exceptions import WorkflowError

LIBRARY = Path("src/rigenergy")
MODES = ("qss", "dynamic")
#: Package data read by a library module: module -> glob under src/rigenergy.
PACKAGE_DATA = {"config": "schemas/*.yaml", "report": "templates/*.j2"}


def _check_config():
    """Cross-references the JSON schema cannot express; the error names the bad entry."""
    for i, run in enumerate(config["simulate"]):
        for kind in ("vehicle", "cycle"):
            names = sorted(config[f"{kind}s"])
            if run[kind] not in names:
                raise WorkflowError(
                    f"config: simulate[{i}].{kind} = {run[kind]!r} is not a key of {kind}s "
                    f"(expected one of {names})"
                )
    duty = config["duty"]
    for kind in ("vehicle", "cycle"):
        if duty[kind] not in config[f"{kind}s"]:
            raise WorkflowError(f"config: duty.{kind} = {duty[kind]!r} is not a key of {kind}s")
    listed = {(r["vehicle"], r["cycle"], r["mode"]) for r in config["simulate"]}
    missing = [m for m in MODES if (duty["vehicle"], duty["cycle"], m) not in listed]
    if missing:
        raise WorkflowError(
            f"config: the duty {duty['vehicle']}/{duty['cycle']} must be listed under simulate "
            f"in every mode; missing: {', '.join(missing)}"
        )


_check_config()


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
    """The files of ``rigenergy.<module>`` and of every rigenergy module they import (also
    imports inside functions), plus the package __init__ and the package data they read.

    Read from the sources' import statements, so the list stays right as the library grows; a
    module that does not exist yet (e.g. a lazily imported mode still being written) is left
    out rather than failing the DAG.
    """
    seen, todo = set(), ["__init__", *modules]
    while todo:
        name = todo.pop()
        path = LIBRARY / f"{name}.py"
        if name in seen or not path.is_file():
            continue
        seen.add(name)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                if node.module:
                    todo.append(node.module.split(".")[0])
                else:
                    todo.extend(a.name for a in node.names)
    files = [str(LIBRARY / f"{n}.py") for n in sorted(seen)]
    for name, pattern in PACKAGE_DATA.items():
        if name in seen:
            files += sorted(str(p) for p in LIBRARY.glob(pattern))
    return files
