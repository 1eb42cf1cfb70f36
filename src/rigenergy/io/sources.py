"""The library source files a module reaches through its imports, and a fingerprint of files.

:func:`library_files` follows the ``import`` statements of ``rigenergy.<module>`` transitively
(absolute and relative, also inside functions), adds the package ``__init__`` files on the way and
the package data a module reads. The workflow lists these files as each rule's inputs
(``workflow/rules/common.smk``: ``library_modules``), and the discrepancy calibration's record
fingerprints them (``rigenergy.study.discrepancy.calibration_record``). The walk only parses
sources (nothing is imported) and remembers each file's imports, keyed by its modification time
and size, for the life of the process and, with :func:`load_cache` / :func:`save_cache`, between
runs (the workflow keeps them in ``.snakemake/``).
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
from pathlib import Path

#: The package's source root.
PACKAGE = Path(__file__).resolve().parents[1]
#: Package data read by a library module: module -> glob under the package.
PACKAGE_DATA = {"io.config": "io/schemas/*.yaml", "report.html": "report/templates/*.j2"}


def _module_file(root: Path, name: str) -> Path | None:
    """The source file of ``rigenergy.<name>`` (a module or a package's __init__), or None."""
    if name == "__init__":
        return root / "__init__.py"
    base = root.joinpath(*name.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


#: (name, path) -> (mtime_ns, size, imported modules) of the files parsed (or loaded from a cache).
_KNOWN: dict[str, list] = {}
#: Whether a file was parsed since the cache was loaded (else :func:`save_cache` has nothing new).
_PARSED = [False]


def _imports(name: str, path: Path) -> list[str]:
    """The rigenergy modules one source file imports (also imports inside functions)."""
    st = path.stat()
    key = f"{name}|{path}"
    known = _KNOWN.get(key)
    if known is not None and known[0] == st.st_mtime_ns and known[1] == st.st_size:
        return known[2]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names if a.name.startswith("rigenergy.")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".") if package else []
                parts = parts[: len(parts) - (node.level - 1)]
                base = ".".join(parts + ([node.module] if node.module else []))
                base = "rigenergy." + base if base else "rigenergy"
            else:
                base = node.module or ""
            if base == "rigenergy" or base.startswith("rigenergy."):
                found.append(base)
                found += [f"{base}.{a.name}" for a in node.names]
    out = [m[len("rigenergy."):] for m in found if m.startswith("rigenergy.")]
    _KNOWN[key] = [st.st_mtime_ns, st.st_size, out]
    _PARSED[0] = True
    return out


def load_cache(path: str | Path) -> None:
    """Remember the imports recorded in ``path`` by :func:`save_cache` (a missing or bad file is ignored;
    an entry counts only while its file's modification time and size are unchanged)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    if isinstance(data, dict) and data.get("format_version") == 1 and isinstance(data.get("files"), dict):
        for key, entry in data["files"].items():
            _KNOWN.setdefault(key, entry)


def save_cache(path: str | Path) -> None:
    """Write the remembered imports to ``path`` (atomically: a temporary file, then a rename), when
    a file was parsed since they were loaded or ``path`` is missing."""
    path = Path(path)
    if not _PARSED[0] and path.is_file():
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps({"format_version": 1, "files": _KNOWN}, sort_keys=True), encoding="utf-8")
    os.replace(tmp, path)


def library_files(*modules: str, root: str | Path = PACKAGE) -> list[Path]:
    """The files of ``rigenergy.<module>`` (dotted, e.g. ``study.ddp.figures``) and of every
    rigenergy module they import, the package __init__ files on the way and the package data they
    read (sorted; paths under ``root``). A name that is not a module (an imported function) is left out."""
    root = Path(root)
    seen, todo = {}, ["__init__", *modules]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path = _module_file(root, name)
        if path is None:
            continue
        seen[name] = path
        parts = name.split(".")
        todo += [".".join(parts[:i]) for i in range(1, len(parts))]
        todo += _imports("" if name == "__init__" else name, path)
    files = sorted(seen.values(), key=str)
    for name, pattern in PACKAGE_DATA.items():
        if name in seen:
            files += sorted(root.glob(pattern), key=str)
    return files


def file_digest(path: str | Path) -> str:
    """sha256 of a text file's bytes with line endings made LF (the same on every checkout)."""
    return hashlib.sha256(Path(path).read_bytes().replace(b"\r\n", b"\n")).hexdigest()
