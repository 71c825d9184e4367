"""Checking a JSON message against its JSON schema: with `jsonschema` when it is installed,
else a structural check of what these schemas say (types, required fields, enum values,
bounds, nested objects and array items)."""

from __future__ import annotations

from typing import Any

_TYPES = {
    "object": lambda v: isinstance(v, dict),
    "array": lambda v: isinstance(v, list),
    "string": lambda v: isinstance(v, str),
    "boolean": lambda v: isinstance(v, bool),
    "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "number": lambda v: isinstance(v, int | float) and not isinstance(v, bool),
}


def schema_problems(schema: dict, value: Any) -> list[str]:
    try:
        import jsonschema
    except ImportError:
        return structural_problems(schema, value)
    validator = jsonschema.Draft202012Validator(schema)
    return [f"{list(e.absolute_path)}: {e.message}" for e in validator.iter_errors(value)]


def structural_problems(schema: dict, value: Any, path: str = "$") -> list[str]:
    kind = schema.get("type")
    if kind is not None and not _TYPES[kind](value):
        return [f"{path}: expected {kind}, got {type(value).__name__}"]
    problems = []
    if "oneOf" in schema and value not in [c["const"] for c in schema["oneOf"]]:
        problems.append(f"{path}: {value!r} is none of the enum's values")
    if "minimum" in schema and value < schema["minimum"]:
        problems.append(f"{path}: {value} < {schema['minimum']}")
    if "maximum" in schema and value > schema["maximum"]:
        problems.append(f"{path}: {value} > {schema['maximum']}")
    if kind == "object":
        problems += [f"{path}.{k}: missing" for k in schema.get("required", ()) if k not in value]
        for name, sub in schema.get("properties", {}).items():
            if name in value:
                problems += structural_problems(sub, value[name], f"{path}.{name}")
    elif kind == "array":
        for i, item in enumerate(value):
            problems += structural_problems(schema["items"], item, f"{path}[{i}]")
    return problems
