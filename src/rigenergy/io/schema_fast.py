"""A fast path for validating a file against the packaged JSON schemas, for valid files only.

Importing ``jsonschema`` (with ``referencing``, ``rpds`` and ``attrs``) costs about 57 ms, which is
0.4-0.5x the whole of a textbook numpy road-load command line (measured 2026-12-18 with
``python -X importtime``, benchmarks/bench_cli.py); the cold ``rigenergy simulate`` validates its
vehicle and cycle files and paid it on every call. This module decides *valid or not* for the
subset of JSON Schema (draft 2020-12) the packaged schemas use, with jsonschema's semantics and in
its evaluation order, and fills the schema defaults in place as :mod:`rigenergy.io.config`'s
extended validator does. It never writes an error message: when it says "not valid",
:func:`rigenergy.io.config.validate` runs jsonschema on the same data for the message that names
the key, so the errors users see are jsonschema's as before.

A schema with a keyword outside the subset, or with a default inside a branch of ``oneOf``,
``anyOf``, ``not`` or ``if`` (jsonschema evaluates those branches partly, and the defaults it would
fill there depend on how far it got), is not handled here: :func:`compile_schema` returns ``None``
and the caller uses jsonschema. ``tests/unit/test_schema_fast.py`` checks that both agree on every
YAML file of the repository and on random mutations of them.
"""

from __future__ import annotations

import copy
import re
from urllib.parse import urljoin, urldefrag

#: keywords that only annotate (no effect on validity); ``default`` is applied by ``properties``
ANNOTATIONS = frozenset({"$schema", "$id", "$defs", "$comment", "title", "description", "default", "examples",
                         "deprecated", "readOnly", "writeOnly"})
#: the keywords this module evaluates
KEYWORDS = frozenset({"$ref", "type", "enum", "const", "minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum",
                      "minLength", "maxLength", "pattern", "items", "minItems", "maxItems", "uniqueItems",
                      "required", "properties", "additionalProperties", "propertyNames", "minProperties",
                      "maxProperties", "oneOf", "anyOf", "allOf", "not", "if", "then", "else"})
#: keywords whose subschemas jsonschema may evaluate only in part
_PARTIAL = ("oneOf", "anyOf", "not", "if")


class Unsupported(Exception):
    """The schema uses something this module does not evaluate like jsonschema."""


def _pointer(doc, fragment: str):
    node = doc
    for part in fragment.lstrip("/").split("/") if fragment.strip("/") else []:
        part = part.replace("~1", "/").replace("~0", "~")
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


class _Resolver:
    """``$ref`` by JSON pointer within the current resource, or to another schema file beside it."""

    def __init__(self, load):
        self.load = load
        self.docs: dict[str, dict] = {}

    def resolve(self, ref: str, base: str, root: dict):
        uri, fragment = urldefrag(urljoin(base, ref)) if base else ("", ref.lstrip("#"))
        if not uri or uri == urldefrag(base)[0]:
            doc, doc_base = root, base
        else:
            if uri not in self.docs:
                doc = dict(self.load(uri))
                doc["$id"] = uri
                self.docs[uri] = doc
            doc, doc_base = self.docs[uri], uri
        if fragment and not fragment.startswith("/"):
            raise Unsupported(f"anchor reference {ref!r}")
        return _pointer(doc, fragment), doc_base, doc


def _scan(schema, resolver: _Resolver, base: str, root: dict, in_partial: bool, seen: set) -> None:
    """Raise :class:`Unsupported` for what this module would not evaluate like jsonschema."""
    if isinstance(schema, bool):
        return
    if not isinstance(schema, dict):
        raise Unsupported(f"schema {schema!r}")
    if "$id" in schema and schema is not root:
        base, root = urljoin(base, schema["$id"]), schema
    key = (id(schema), base, in_partial)
    if key in seen:
        return
    seen.add(key)
    for k, v in schema.items():
        if k in ANNOTATIONS:
            continue
        if k not in KEYWORDS:
            raise Unsupported(k)
        partial = in_partial or k in _PARTIAL
        if k == "$ref":
            target, tbase, troot = resolver.resolve(v, base, root)
            _scan(target, resolver, tbase, troot, in_partial, seen)
        elif k == "properties":
            for sub in v.values():
                if in_partial and isinstance(sub, dict) and "default" in sub:
                    raise Unsupported("default inside a partly evaluated branch")
                _scan(sub, resolver, base, root, in_partial, seen)
        elif k in ("oneOf", "anyOf", "allOf"):
            for sub in v:
                _scan(sub, resolver, base, root, partial, seen)
        elif k in ("items", "additionalProperties", "propertyNames", "not", "if", "then", "else"):
            _scan(v, resolver, base, root, partial if k in ("not", "if") else in_partial, seen)


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _type_ok(x, t: str) -> bool:
    if t == "object":
        return isinstance(x, dict)
    if t == "array":
        return isinstance(x, list)
    if t == "string":
        return isinstance(x, str)
    if t == "number":
        return _is_number(x)
    if t == "integer":
        return _is_number(x) and (isinstance(x, int) or float(x).is_integer())
    if t == "boolean":
        return isinstance(x, bool)
    if t == "null":
        return x is None
    raise Unsupported(f"type {t!r}")


def _equal(a, b) -> bool:
    """jsonschema's equality: booleans are not numbers, containers compare element-wise."""
    if isinstance(a, bool) or isinstance(b, bool):
        return isinstance(a, bool) and isinstance(b, bool) and a == b
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    if isinstance(a, str) or isinstance(b, str):
        return type(a) is type(b) and a == b
    return a == b


class FastValidator:
    """``FastValidator(schema)(instance)`` -> True when ``instance`` is valid (defaults filled in place)."""

    def __init__(self, schema: dict, load):
        self.schema = schema
        self.base = schema.get("$id", "")
        self.resolver = _Resolver(load)
        self.patterns: dict[str, re.Pattern] = {}
        _scan(schema, self.resolver, self.base, schema, False, set())

    def __call__(self, instance) -> bool:
        self.fill = True
        return self._ok(instance, self.schema, self.base, self.schema, top=True)

    def valid(self, instance) -> bool:
        """``self(instance)``, False where the fast path fails (jsonschema then decides)."""
        try:
            return self(instance)
        except Exception:  # noqa: BLE001 - e.g. an unhashable enum value; never a verdict of its own
            return False

    def _ok(self, x, schema, base, root, top=False) -> bool:
        if schema is True or schema is False:
            return schema
        if "$schema" in schema and not top and self.fill:
            # jsonschema evaluates a subschema that names its own "$schema" (e.g. a $ref to another
            # packaged file) with that dialect's plain validator: no defaults filled below it
            self.fill = False
            try:
                return self._keywords(x, schema, base, root)
            finally:
                self.fill = True
        return self._keywords(x, schema, base, root)

    def _keywords(self, x, schema, base, root) -> bool:  # noqa: C901 - one branch per keyword, in jsonschema's order
        if "$id" in schema and schema is not root:
            base, root = urljoin(base, schema["$id"]), schema
        ok = True
        for k, v in schema.items():   # jsonschema 2020-12 evaluates the keywords in the schema's order
            if k in ANNOTATIONS:
                continue
            if k == "$ref":
                target, tbase, troot = self.resolver.resolve(v, base, root)
                ok &= self._ok(x, target, tbase, troot)
            elif k == "type":
                ok &= any(_type_ok(x, t) for t in v) if isinstance(v, list) else _type_ok(x, v)
            elif k == "enum":
                ok &= any(_equal(x, e) for e in v)
            elif k == "const":
                ok &= _equal(x, v)
            elif k in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
                if _is_number(x):
                    ok &= {"minimum": x >= v, "maximum": x <= v, "exclusiveMinimum": x > v,
                           "exclusiveMaximum": x < v}[k]
            elif k in ("minLength", "maxLength"):
                if isinstance(x, str):
                    ok &= len(x) >= v if k == "minLength" else len(x) <= v
            elif k == "pattern":
                if isinstance(x, str):
                    if v not in self.patterns:
                        self.patterns[v] = re.compile(v)
                    ok &= self.patterns[v].search(x) is not None
            elif k in ("minItems", "maxItems", "minProperties", "maxProperties"):
                if isinstance(x, list if k.endswith("Items") else dict):
                    ok &= len(x) >= v if k.startswith("min") else len(x) <= v
            elif k == "uniqueItems":
                if v and isinstance(x, list):
                    ok &= not any(_equal(x[i], x[j]) for i in range(len(x)) for j in range(i + 1, len(x)))
            elif k == "items":
                if isinstance(x, list):
                    ok &= all([self._ok(e, v, base, root) for e in x])
            elif k == "required":
                if isinstance(x, dict):
                    ok &= all(r in x for r in v)
            elif k == "properties":
                if isinstance(x, dict) and self.fill:
                    for prop, sub in v.items():
                        if isinstance(sub, dict) and "default" in sub and prop not in x:
                            x[prop] = copy.deepcopy(sub["default"])
                if isinstance(x, dict):
                    ok &= all([self._ok(x[p], sub, base, root) for p, sub in v.items() if p in x])
            elif k == "additionalProperties":
                if isinstance(x, dict):
                    extra = [p for p in x if p not in schema.get("properties", {})]
                    ok &= all([self._ok(x[p], v, base, root) for p in extra])
            elif k == "propertyNames":
                if isinstance(x, dict):
                    ok &= all([self._ok(p, v, base, root) for p in x])
            elif k == "allOf":
                ok &= all([self._ok(x, sub, base, root) for sub in v])
            elif k == "anyOf":
                ok &= any(self._ok(x, sub, base, root) for sub in v)
            elif k == "oneOf":
                ok &= sum(self._ok(x, sub, base, root) for sub in v) == 1
            elif k == "not":
                ok &= not self._ok(x, v, base, root)
            elif k == "if":
                if self._ok(x, v, base, root):
                    ok &= self._ok(x, schema["then"], base, root) if "then" in schema else True
                elif "else" in schema:
                    ok &= self._ok(x, schema["else"], base, root)
            elif k in ("then", "else"):
                continue  # evaluated with "if"
            else:
                raise Unsupported(k)
        return bool(ok)


_CACHE: dict = {}


def compile_schema(schema: dict, load) -> FastValidator | None:
    """The fast validator of ``schema``, or ``None`` when the schema is outside the subset.
    ``load(uri)`` reads a schema file another one refers to (``file:`` URIs). Cached by the
    schema's ``$id`` and content (the packaged schemas are handed out as fresh copies)."""
    key = (schema.get("$id"), repr(schema))
    if key not in _CACHE:
        try:
            _CACHE[key] = FastValidator(schema, load)
        except Exception:  # noqa: BLE001 - whatever the fast path cannot set up, jsonschema decides and explains
            _CACHE[key] = None
    return _CACHE[key]
