"""The schema of report.json (format version 1), in a small JSON Schema subset, and its check.

The subset: ``type`` (a name or a list of names), ``const``, ``properties`` with ``required``
(every key listed there, no others unless ``additionalProperties`` is true) and ``items``.
``docs/formats.md`` describes the same keys in prose; a test keeps the two in step.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from armcal.report.content import FORMAT, FORMAT_VERSION

_NUM: dict[str, Any] = {"type": "number"}
_NUM_OR_NULL: dict[str, Any] = {"type": ["number", "null"]}
_STR: dict[str, Any] = {"type": "string"}
_BOOL: dict[str, Any] = {"type": "boolean"}
_NUMBERS: dict[str, Any] = {"type": "array", "items": _NUM}
_FREE: dict[str, Any] = {"type": "object", "additionalProperties": True}


def _object(properties: Mapping[str, Any], *, optional: tuple[str, ...] = ()) -> dict[str, Any]:
    return {
        "type": "object",
        "properties": dict(properties),
        "required": [k for k in properties if k not in optional],
    }


HEADER = _object(
    {
        "arm": _STR,
        "profile": _STR,
        "encoder_serials": {
            "type": ["array", "null"],
            "items": {"type": ["integer", "null"]},
        },
        "date_utc": _STR,
        "operator": {"type": ["string", "null"]},
        "software_version": _STR,
        "data_sha256": _STR,
        "verdict": _STR,
        "certificate": {"type": ["string", "null"]},
        "simulated": _BOOL,
        "temperature_c": _NUM_OR_NULL,
    }
)

PARAMETER = _object(
    {
        "name": _STR,
        "unit": {"type": "string"},
        "nominal": _NUM,
        "identified": _NUM,
        "change": _NUM,
        "std": _NUM_OR_NULL,
        "held": {"type": "boolean"},
    }
)

SEAT = _object({"seat": _STR, "poses": {"type": "integer"}, "before": _FREE, "after": _FREE})

POSES = _object(
    {
        "seat": {"type": "array", "items": _STR},
        "error_before_mm": _NUMBERS,
        "error_after_mm": _NUMBERS,
        "deviation_before_mm": {"type": "array", "items": _NUMBERS},
        "deviation_after_mm": {"type": "array", "items": _NUMBERS},
    }
)

CHANGE = _object(
    {
        "changed": {"type": "boolean"},
        "since_utc": _STR,
        "previous_record": {"type": "integer"},
        "moved": {
            "type": "array",
            "items": _object({"name": _STR, "change": _NUM, "limit": _NUM, "unit": _STR}),
        },
        "f_previous_on_new_mm": _NUM_OR_NULL,
        "floor_mm": _NUM_OR_NULL,
        "message": _STR,
    }
)

VERIFICATION = {
    **_object(
        {
            "passed": {"type": "boolean"},
            "checks": {
                "type": "array",
                "items": {
                    **_object({"name": _STR, "error_um": _NUM, "limit_um": _NUM, "passed": _BOOL}),
                    "additionalProperties": True,
                },
            },
        }
    ),
    "additionalProperties": True,
}

SCHEMA = _object(
    {
        "format": {"const": FORMAT},
        "format_version": {"const": FORMAT_VERSION},
        "kind": {"type": "string"},
        "header": HEADER,
        "identification": {"type": ["object", "null"], "additionalProperties": True},
        "seats": {"type": "array", "items": SEAT},
        "poses": {**POSES, "type": ["object", "null"]},
        "parameters": {"type": "array", "items": PARAMETER},
        "accuracy": {"type": ["object", "null"], "additionalProperties": True},
        "verification": {**VERIFICATION, "type": ["object", "null"]},
        "change": {**CHANGE, "type": ["object", "null"]},
        "files": {"type": "object", "additionalProperties": True},
        "length_standards": {
            "type": "array",
            "items": _object(
                {
                    "name": _STR,
                    "certified_mm": _NUM,
                    "identity": {"type": ["string", "null"]},
                    "certificate": {"type": ["string", "null"]},
                    "uncertainty_um": _NUM_OR_NULL,
                }
            ),
        },
        "plots": {
            "type": "array",
            "items": _object({"file": _STR, "title": _STR, "points": {"type": "integer"}}),
        },
    }
)

_TYPES: dict[str, Any] = {
    "string": str,
    "number": (int, float),
    "integer": int,
    "boolean": bool,
    "null": type(None),
    "array": list,
    "object": dict,
}


def _is(value: Any, name: str) -> bool:
    if isinstance(value, bool) and name in ("number", "integer"):
        return False
    return isinstance(value, _TYPES[name])


def problems(doc: Any, schema: Mapping[str, Any] = SCHEMA, where: str = "report") -> list[str]:
    """Everything in ``doc`` that does not fit ``schema``, one message each (empty: valid)."""
    if "const" in schema:
        return [] if doc == schema["const"] else [f"{where}: {doc!r}, expected {schema['const']!r}"]
    types = schema.get("type", [])
    types = [types] if isinstance(types, str) else types
    if types and not any(_is(doc, t) for t in types):
        return [f"{where}: {type(doc).__name__}, expected {' or '.join(types)}"]
    found: list[str] = []
    if isinstance(doc, dict) and "properties" in schema:
        properties = schema["properties"]
        found += [f"{where}: no {k!r}" for k in schema["required"] if k not in doc]
        if not schema.get("additionalProperties"):
            found += [f"{where}: unexpected {k!r}" for k in doc if k not in properties]
        for key, sub in properties.items():
            if key in doc:
                found += problems(doc[key], sub, f"{where}.{key}")
    if isinstance(doc, list) and "items" in schema:
        for i, item in enumerate(doc):
            found += problems(item, schema["items"], f"{where}[{i}]")
    return found
