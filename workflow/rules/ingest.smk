# Stage 0: ingest the raw test logs listed in <raw_dir>/manifest.yaml (docs/ingest.md).
#
# One job checks every log FIRST and writes nothing if any is bad, so a single rule makes all the
# outputs. The log ids come from the manifest, read (and checked) while the DAG is built; with no
# manifest there are no logs and `snakemake ingest` has nothing to do.

from types import SimpleNamespace

from rigenergy.io.logformat import MANIFEST_NAME
from rigenergy.study.ingest.settings import LOCATION_KEYS

INGEST = config["ingest"]
#: The cleaning settings (rigenergy.study.ingest.settings.IngestSettings), passed as params so that an edit reruns.
INGEST_SETTINGS = {k: v for k, v in INGEST.items() if k not in LOCATION_KEYS}
INGEST_OUT = "results/logs"
INGEST_FIGURES = "results/figures"


def manifest_path(raw_dir):
    """<raw_dir>/manifest.yaml (rigenergy.study.ingest.manifest.manifest_path, without importing the
    ingest modules and with them pandas when the DAG cache answers)."""
    return Path(raw_dir) / MANIFEST_NAME


#: the fields of a manifest entry the rules read
_ENTRY_FIELDS = ("id", "file", "vehicle_name", "vehicle_path", "source")


def _ingest_logs():
    """The manifest's logs (checked: files exist, vehicles load); [] without a manifest. A manifest
    that was read in an earlier run is not read again while it, the files it names and the ingest
    modules' source are unchanged (DAG_STATE, common.smk)."""
    from rigenergy.io.sources import library_files

    path = manifest_path(INGEST["raw_dir"])
    if not path.is_file():
        return []
    code = {str(p): _stamp(p) for p in library_files("study.ingest.manifest", root=LIBRARY)}
    where = [INGEST["raw_dir"], INGEST["vehicles_dir"]]
    cached = DAG_STATE.get("ingest") or {}
    if (cached.get("where") == where and cached.get("code") == code
            and all(Path(f).is_file() and _stamp(f) == st for f, st in cached.get("files", {}).items())):
        return [SimpleNamespace(**e) for e in cached["logs"]]
    from rigenergy.study.ingest.logfile import IngestError
    from rigenergy.study.ingest.manifest import read_manifest

    try:
        logs = read_manifest(INGEST["raw_dir"], INGEST["vehicles_dir"])
    except IngestError as exc:
        refuse(exc)
    entries = [{k: str(getattr(e, k)) if k in ("file", "vehicle_path") else getattr(e, k) for k in _ENTRY_FIELDS}
               for e in logs]
    files = sorted({str(path), *(e["file"] for e in entries), *(e["vehicle_path"] for e in entries)})
    DAG_STATE["ingest"] = {"where": where, "code": code, "files": {f: _stamp(f) for f in files}, "logs": entries}
    return [SimpleNamespace(**e) for e in entries]


INGEST_LOGS = _ingest_logs()
INGEST_IDS = [e.id for e in INGEST_LOGS]


def ingest_targets(kind=None):
    """The ingest outputs of every log ('table', 'quality', 'figure'; default all three)."""
    files = {
        "table": [f"{INGEST_OUT}/{i}.parquet" for i in INGEST_IDS],
        "quality": [f"{INGEST_OUT}/{i}.quality.json" for i in INGEST_IDS],
        "figure": [f"{INGEST_FIGURES}/{i}_quality.png" for i in INGEST_IDS],
    }
    return files[kind] if kind else [f for k in ("table", "quality", "figure") for f in files[k]]


if INGEST_IDS:

    rule ingest:
        """Every log of the manifest: the cleaned table on a uniform grid, its quality record
        and its data-quality figure (nothing is written if any log is bad)."""
        # the critical path of the study (ingest -> estimation -> discrepancy): scheduled first
        priority: 30
        input:
            manifest=str(manifest_path(INGEST["raw_dir"])),
            logs=[str(e.file) for e in INGEST_LOGS],
            vehicles=sorted({str(e.vehicle_path) for e in INGEST_LOGS}),
            code=library_modules("study.ingest.stage", "io.rule"),
        output:
            tables=ingest_targets("table"),
            quality=ingest_targets("quality"),
            figures=ingest_targets("figure"),
        params:
            raw_dir=INGEST["raw_dir"],
            vehicles_dir=INGEST["vehicles_dir"],
            settings=INGEST_SETTINGS,
            out_dir=INGEST_OUT,
            figures_dir=INGEST_FIGURES,
        log:
            "results/logs/ingest.log",
        benchmark:
            "results/benchmarks/ingest.tsv"
        script:
            "../scripts/ingest.py"

else:

    localrules:
        ingest,

    rule ingest:
        """No manifest in the raw directory (config ingest.raw_dir): nothing to ingest."""
