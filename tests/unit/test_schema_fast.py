"""The fast validity check (rigenergy.io.schema_fast) against jsonschema itself.

For every YAML file of the repository and for random one-point mutations of them (hypothesis):
both say valid or both say invalid, and when valid both fill in the same defaults. jsonschema is
the oracle; the fast path is what valid files go through.
"""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from referencing import Registry

from rigenergy.io import config as cfg
from rigenergy.io import schema_fast
from rigenergy.io.config import load_schema, read_yaml

ROOT = Path(__file__).resolve().parents[2]
FILES = {
    "config/vehicles/boomer.yaml": "vehicle",
    "config/vehicles/test_vehicle.yaml": "vehicle",
    "config/vehicles/arbitrary_vehicle.yaml": "vehicle",
    "config/cycles/boomer_ramp.yaml": "cycle",
    "config/cycles/slope_route.yaml": "cycle",
    "config/shifts/cycles/ramp_down.yaml": "cycle",
    "config/shifts/boomer_8h.yaml": "shift",
    "config/rig/scenarios.yaml": "rig",
    "config/config.yaml": "config",
}


def oracle(data, schema) -> bool:
    """jsonschema's verdict the way io.config.validate asks for it (every error, defaults filled)."""
    validator = cfg._validator_class()(schema, registry=Registry(retrieve=cfg._retrieve))
    return not list(validator.iter_errors(data))


def both(data, schema_name):
    schema = load_schema(schema_name)
    fast = schema_fast.compile_schema(schema, cfg.schema_file)
    assert fast is not None, f"{schema_name}: the packaged schema should be inside the fast subset"
    a, b = copy.deepcopy(data), copy.deepcopy(data)
    return fast(a), a, oracle(b, load_schema(schema_name)), b


@pytest.mark.parametrize("rel", sorted(FILES))
def test_repository_files_agree_and_get_the_same_defaults(rel):
    fast_ok, a, slow_ok, b = both(read_yaml(ROOT / rel), FILES[rel])
    assert fast_ok and slow_ok, rel
    assert a == b


def test_a_schema_outside_the_subset_is_left_to_jsonschema():
    assert schema_fast.compile_schema({"type": "object", "patternProperties": {"^x": {"type": "number"}}},
                                      cfg.schema_file) is None
    partial_default = {"oneOf": [{"type": "object", "properties": {"a": {"type": "number", "default": 1}}},
                                 {"type": "string"}]}
    assert schema_fast.compile_schema(partial_default, cfg.schema_file) is None


def test_small_schemas_by_hand():
    s = {"type": "object", "additionalProperties": False, "required": ["n"],
         "properties": {"n": {"type": "integer", "minimum": 1}, "k": {"enum": ["a", "b"], "default": "a"}}}
    v = schema_fast.compile_schema(s, cfg.schema_file)
    d = {"n": 2}
    assert v(d) and d == {"n": 2, "k": "a"}
    assert not v({"n": 0})
    assert not v({"n": True})          # a boolean is not a number
    assert v({"n": 3.0})               # 3.0 is an integer in JSON Schema
    assert not v({"n": 2, "x": 1})     # unknown key
    assert not v({"k": "a"})           # required key missing
    assert not v({"n": 2, "k": "c"})


# ------------------------------------------------------------------------ random one-point mutations
REPLACEMENTS = [None, True, False, 0, -1, 1, 2.5, -1e9, 1e9, "", "x", "all", [], [1, 2], {}, {"zz": 1}]


def paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node[:3]):
            yield from paths(v, prefix + (i,))


def mutate(data, path, how, value):
    data = copy.deepcopy(data)
    if not path:
        return value if how == "replace" else data
    parent = data
    for p in path[:-1]:
        parent = parent[p]
    last = path[-1]
    if how == "delete" and isinstance(parent, dict):
        del parent[last]
    elif how == "add" and isinstance(parent[last], dict):
        parent[last]["zz_unknown"] = value
    else:
        parent[last] = value
    return data


DOCS = {rel: read_yaml(ROOT / rel) for rel in FILES}


@settings(max_examples=400, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_random_mutations_agree(data):
    rel = data.draw(st.sampled_from(sorted(FILES)))
    doc = DOCS[rel]
    path = data.draw(st.sampled_from(list(paths(doc))))
    how = data.draw(st.sampled_from(["replace", "delete", "add"]))
    value = data.draw(st.sampled_from(REPLACEMENTS))
    bad = mutate(doc, path, how, value)
    fast_ok, a, slow_ok, b = both(bad, FILES[rel])
    assert fast_ok == slow_ok, f"{rel} {how} {path} -> {value!r}: fast {fast_ok}, jsonschema {slow_ok}"
    if fast_ok:
        assert a == b


def test_errors_still_name_the_key(tmp_path):
    text = (ROOT / "config/vehicles/boomer.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("mass_kg: 12600", "mass_kg: -5", 1))
    from rigenergy.errors import ConfigError
    from rigenergy.parameters.vehicle import load_vehicle

    with pytest.raises(ConfigError, match=r"mass_kg.*expected a number > 0"):
        load_vehicle(bad)


def test_the_discrepancy_block_as_its_settings_reader_validates_it():
    """settings_from_config embeds the discrepancy schema (with its $id, without $schema): defaults filled."""
    sub = {k: v for k, v in load_schema("discrepancy").items() if k != "$schema"}
    schema = {"type": "object", "properties": {"discrepancy": sub}}
    for block in ({}, {"margin": 0.1}, {"margin": -1}, {"grid_points": 3}, {"nope": 1}):
        a, b = {"discrepancy": dict(block)}, {"discrepancy": dict(block)}
        fast = schema_fast.compile_schema(copy.deepcopy(schema), cfg.schema_file)
        assert fast(a) == oracle(b, copy.deepcopy(schema)), block
        assert a == b
    filled = {"discrepancy": {}}
    assert schema_fast.compile_schema(copy.deepcopy(schema), cfg.schema_file)(filled) and filled["discrepancy"]["grid_points"] == 31
