"""Reading YAML files and validating them against JSON schemas with errors that name the key."""

from __future__ import annotations

import copy
import functools
import math
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from rigenergy.errors import ConfigError
from rigenergy.io import schema_fast

if TYPE_CHECKING:
    import jsonschema


#: PyYAML's libyaml (C) safe loader where PyYAML has it: the same objects as ``yaml.safe_load``
#: (checked on every YAML file of the repository), about 5x faster; errors carry the same line
LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_yaml_text(text: str) -> Any:
    """``yaml.safe_load`` of ``text`` with :data:`LOADER`."""
    return yaml.load(text, Loader=LOADER)


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file; a missing or malformed file raises :class:`ConfigError`."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(path, "file not found")
    try:
        with path.open("r", encoding="utf-8-sig") as fh:
            data = yaml.load(fh, Loader=LOADER)
    except UnicodeDecodeError as exc:
        raise ConfigError(path, f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); "
                                "save the file as UTF-8") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" (line {mark.line + 1})" if mark is not None else ""
        raise ConfigError(path, f"not valid YAML{line}: {getattr(exc, 'problem', exc)}") from None
    if data is None:
        raise ConfigError(path, "file is empty")
    return data


# the packaged schemas: parsed once per process
_SCHEMAS: dict = {}


def load_schema(name: str) -> dict:
    """A schema shipped inside the package (``rigenergy/io/schemas/<name>.schema.yaml``); its
    ``$ref`` to the other packaged schemas resolve beside it. A fresh copy per call (callers may
    change it)."""
    if name not in _SCHEMAS:
        path = resources.files("rigenergy.io").joinpath("schemas", f"{name}.schema.yaml")
        schema = yaml.load(path.read_text("utf-8"), Loader=LOADER)
        schema["$id"] = Path(str(path)).resolve().as_uri()
        _SCHEMAS[name] = schema
    return copy.deepcopy(_SCHEMAS[name])


def _with_defaults(validator_class):
    validate_props = validator_class.VALIDATORS["properties"]

    def set_defaults(validator, properties, instance, schema):
        if isinstance(instance, dict):
            for prop, sub in properties.items():
                if isinstance(sub, dict) and "default" in sub and prop not in instance:
                    instance[prop] = copy.deepcopy(sub["default"])
        yield from validate_props(validator, properties, instance, schema)

    import jsonschema

    return jsonschema.validators.extend(validator_class, {"properties": set_defaults})


@functools.cache
def _validator_class():
    """jsonschema's draft 2020-12 validator that fills defaults; jsonschema is imported on first use
    (valid files of the packaged schemas never need it: :mod:`rigenergy.io.schema_fast`)."""
    import jsonschema

    return _with_defaults(jsonschema.Draft202012Validator)


def schema_file(uri: str) -> dict:
    """A schema file a ``$ref`` names (a ``file:`` URI, relative refs resolved by the caller)."""
    from urllib.parse import urlparse
    from urllib.request import url2pathname

    parsed = urlparse(uri)
    if parsed.scheme != "file":
        raise ConfigError(uri, "only schema files can be referenced")
    with open(url2pathname(parsed.path), encoding="utf-8") as fh:
        return yaml.load(fh, Loader=LOADER)


def _retrieve(uri: str):
    """A schema a ``$ref`` names by file (relative to the referring schema's ``$id``), for jsonschema."""
    from referencing import Resource

    return Resource.from_contents(schema_file(uri))


def read_schema(path: str | Path) -> dict:
    """A schema file outside the package whose ``$ref`` to other schema
    files resolve relative to it (its ``$id`` is set to its file URI)."""
    schema = read_yaml(path)
    schema["$id"] = Path(path).resolve().as_uri()
    return schema


def _describe(error: jsonschema.ValidationError) -> tuple[str, str]:
    key = ".".join(str(p) for p in error.absolute_path) or None
    if error.validator == "additionalProperties":
        extra = sorted(set(error.instance) - set(error.schema.get("properties", {})))
        allowed = ", ".join(sorted(error.schema.get("properties", {})))
        where = f"{key}." if key else ""
        return f"{where}{extra[0]}" if extra else (key or ""), f"unknown key; allowed here: {allowed}"
    if error.validator == "required":
        missing = error.message.split("'")[1] if "'" in error.message else error.message
        where = f"{key}." if key else ""
        return f"{where}{missing}", "required key is missing"
    if error.validator == "type":
        return key or "", f"expected {error.validator_value}, got {error.instance!r}"
    if error.validator == "enum":
        return key or "", f"expected one of {error.validator_value}, got {error.instance!r}"
    if error.validator in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"):
        words = {"minimum": ">=", "exclusiveMinimum": ">", "maximum": "<=", "exclusiveMaximum": "<"}
        return key or "", f"expected a number {words[error.validator]} {error.validator_value}, got {error.instance!r}"
    return key or "", error.message


def validate(data: Any, schema: dict, path: str | Path) -> Any:
    """Validate ``data`` (filling schema defaults in place); raise one clear :class:`ConfigError`.
    A valid file is decided by :mod:`rigenergy.io.schema_fast` where the schema allows; anything
    else (and every error message) goes through jsonschema."""
    fast = schema_fast.compile_schema(schema, schema_file)
    if fast is not None and fast.valid(data):
        _check_finite(data, path, "")
        return data
    from referencing import Registry

    validator = _validator_class()(schema, registry=Registry(retrieve=_retrieve))
    errors = sorted(validator.iter_errors(data), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if errors:
        # the deepest, most specific message of the first error branch
        err = errors[0]
        if err.context:
            err = sorted(err.context, key=lambda e: -len(e.absolute_path))[0]
        key, msg = _describe(err)
        raise ConfigError(path, msg, key=key or None)
    _check_finite(data, path, "")
    return data


def _check_finite(node, path, where: str) -> None:
    """NaN and infinity pass JSON-schema number checks; refuse them with the key's name."""
    if isinstance(node, dict):
        for k, v in node.items():
            _check_finite(v, path, f"{where}.{k}" if where else str(k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _check_finite(v, path, f"{where}.{i}")
    elif isinstance(node, float) and not math.isfinite(node):
        raise ConfigError(path, f"expected a finite number, got {node}", key=where or None)


def load_validated(path: str | Path, schema_name: str) -> dict:
    """Read a YAML file and validate it against a packaged schema."""
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(path, f"expected a mapping at the top level, got {type(data).__name__}")
    return validate(data, load_schema(schema_name), path)


def validate_blocks(config: dict, path: str | Path, blocks) -> dict:
    """The named top-level blocks of a study config (e.g. ``("ingest", "estimation")`` for a
    command that reads only those) checked against the study schema ``config.schema.yaml``, their
    defaults filled in place; a block the file does not have and the other blocks are left alone
    (the reader's own defaults apply), so a partial config file is fine. A bad entry raises
    :class:`ConfigError` naming ``<block>.<key>``."""
    schema = load_schema("config")
    present = [b for b in blocks if b in config]
    sub = {"$id": schema["$id"], "$defs": schema.get("$defs", {}), "type": "object",
           "properties": {b: schema["properties"][b] for b in present}}
    validate({b: config[b] for b in present}, sub, path)
    return config


def check_keys(mapping, allowed, where: str, prefix: str = "") -> None:
    """The one check of the settings idiom (each stage's ``Settings.from_mapping``): a
    :class:`ConfigError` naming the first key of ``mapping`` that is not ``allowed``, and the allowed
    keys; ``prefix`` (e.g. ``"ga."``) names a nested block."""
    for k in mapping:
        if k not in allowed:
            raise ConfigError(where, f"unknown key; allowed: {', '.join(sorted(allowed))}", key=f"{prefix}{k}")
