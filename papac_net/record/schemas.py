"""JSON schemas (draft 2020-12) for an MCAP file's channels.

:func:`payload_schema` turns one contract entry (:data:`papac_net.wire.contract.REGISTRY`)
into the JSON schema of its payload, as a pure function of the contract: the msgpack
payload decodes to exactly the JSON value the schema describes.  The Foxglove schemas
are the parts of Foxglove's published JSON schemas (``foxglove.SceneUpdate``,
``foxglove.Log``) that the recorder writes; a message that follows them opens in
Foxglove's 3D and Log panels.
"""

from __future__ import annotations

import json
from typing import Any

from papac_net.wire.contract import (
    HEADER,
    ID_RE,
    REGISTRY,
    Bool,
    Choice,
    Field,
    FieldType,
    Float,
    Ident,
    Int,
    Kind,
    MapOf,
    Open,
    Struct,
    Text,
    Vec,
)

DIALECT = "https://json-schema.org/draft/2020-12/schema"
_ID_PATTERN = "^" + ID_RE.pattern.replace(r"\Z", "$")


def type_schema(ft: FieldType) -> dict[str, Any]:
    """The JSON schema of one contract field type (bounds and units included)."""
    if isinstance(ft, Float):
        out: dict[str, Any] = {"type": "number", "minimum": ft.lo, "maximum": ft.hi}
        if ft.unit:
            out["description"] = f"unit: {ft.unit}"
        return out
    if isinstance(ft, Int):
        return {"type": "integer", "minimum": ft.lo, "maximum": ft.hi}
    if isinstance(ft, Bool):
        return {"type": "boolean"}
    if isinstance(ft, Choice):
        return {"type": "string", "enum": list(ft.options)}
    if isinstance(ft, Ident):
        return {"type": "string", "pattern": _ID_PATTERN}
    if isinstance(ft, Text):
        return {"type": "string", "maxLength": ft.max_len}
    if isinstance(ft, Vec):
        item = {"type": "number", "minimum": -ft.limit, "maximum": ft.limit}
        out = {"type": "array", "items": item, "minItems": ft.n, "maxItems": ft.n}
        if ft.unit:
            out["description"] = f"unit: {ft.unit}"
        return out
    if isinstance(ft, Struct):
        return _object(ft.fields)
    if isinstance(ft, MapOf):
        return {
            "type": "object",
            "propertyNames": type_schema(ft.key),
            "additionalProperties": type_schema(ft.value),
            "maxProperties": ft.max_items,
        }
    if isinstance(ft, Open):
        return {"description": f"any JSON value, nested at most {ft.max_depth} deep"}
    raise TypeError(f"no JSON schema for {ft!r}")


def _field_schema(f: Field) -> dict[str, Any]:
    s = type_schema(f.type)
    s = {**s, "description": f"{f.doc} ({s['description']})" if "description" in s else f.doc}
    if f.nullable:
        return {"anyOf": [s, {"type": "null"}], "description": s["description"]}
    return s


def _object(fields: tuple[Field, ...], open_fields: bool = False) -> dict[str, Any]:
    # A nullable field must be present (it may be nil); an optional one may be absent.
    return {
        "type": "object",
        "properties": {f.name: _field_schema(f) for f in fields},
        "required": [f.name for f in fields if f.required or f.nullable],
        # Within one schema version a newer sender may add fields (docs/keys.md).
        "additionalProperties": type_schema(Open()) if open_fields else True,
    }


def payload_schema(kind: Kind | str) -> dict[str, Any]:
    """The JSON schema of a ``kind`` payload (header v, t, seq and the kind's fields)."""
    spec = REGISTRY[Kind(kind)]
    if not spec.has_payload:
        raise ValueError(f"{spec.kind} has no payload")
    return {
        "$schema": DIALECT,
        "title": schema_name(spec.kind),
        "description": f"{spec.pattern}: {spec.description}",
        **_object(HEADER + spec.fields, spec.open_fields),
    }


def schema_name(kind: Kind | str) -> str:
    """The MCAP schema name of a payload kind, e.g. ``papac.tracker_hand``."""
    return f"papac.{Kind(kind).value}"


def encoded(schema: dict[str, Any]) -> bytes:
    """A schema as the bytes an MCAP Schema record carries (encoding ``jsonschema``)."""
    return json.dumps(schema, separators=(",", ":"), sort_keys=True).encode()


# ---------------------------------------------------------------------------
# Foxglove (the fields the recorder fills, as in Foxglove's published schemas).

_NUM = {"type": "number"}
_TIME = {
    "type": "object",
    "title": "time",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}},
}
_VEC3 = {"type": "object", "title": "foxglove.Vector3", "properties": {k: _NUM for k in "xyz"}}
_POSE = {
    "type": "object",
    "title": "foxglove.Pose",
    "properties": {
        "position": {**_VEC3, "title": "foxglove.Vector3"},
        "orientation": {"type": "object", "title": "foxglove.Quaternion", "properties": {k: _NUM for k in "xyzw"}},
    },
}
_COLOR = {"type": "object", "title": "foxglove.Color", "properties": {k: _NUM for k in "rgba"}}
_CUBE = {
    "type": "object",
    "title": "foxglove.CubePrimitive",
    "properties": {"pose": _POSE, "size": _VEC3, "color": _COLOR},
}
_SPHERE = {**_CUBE, "title": "foxglove.SpherePrimitive"}
_CYLINDER = {
    "type": "object",
    "title": "foxglove.CylinderPrimitive",
    "properties": {"pose": _POSE, "size": _VEC3, "bottom_scale": _NUM, "top_scale": _NUM, "color": _COLOR},
}
_TEXT = {
    "type": "object",
    "title": "foxglove.TextPrimitive",
    "properties": {
        "pose": _POSE,
        "billboard": {"type": "boolean"},
        "font_size": _NUM,
        "scale_invariant": {"type": "boolean"},
        "color": _COLOR,
        "text": {"type": "string"},
    },
}
_ENTITY = {
    "type": "object",
    "title": "foxglove.SceneEntity",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": {**_TIME, "title": "duration"},
        "frame_locked": {"type": "boolean"},
        "metadata": {"type": "array", "items": {"type": "object", "title": "foxglove.KeyValuePair"}},
        **{k: {"type": "array", "items": {"type": "object"}} for k in ("arrows", "lines", "triangles", "models")},
        "cubes": {"type": "array", "items": _CUBE},
        "spheres": {"type": "array", "items": _SPHERE},
        "cylinders": {"type": "array", "items": _CYLINDER},
        "texts": {"type": "array", "items": _TEXT},
    },
}

FOXGLOVE_SCENE_UPDATE: dict[str, Any] = {
    "$schema": DIALECT,
    "title": "foxglove.SceneUpdate",
    "description": "An update to the entities displayed in a 3D scene",
    "type": "object",
    "properties": {
        "deletions": {"type": "array", "items": {"type": "object", "title": "foxglove.SceneEntityDeletion"}},
        "entities": {"type": "array", "items": _ENTITY},
    },
}

FOXGLOVE_LOG: dict[str, Any] = {
    "$schema": DIALECT,
    "title": "foxglove.Log",
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "level": {"type": "integer", "enum": [0, 1, 2, 3, 4, 5], "description": "0 unknown .. 5 fatal"},
        "message": {"type": "string"},
        "name": {"type": "string"},
        "file": {"type": "string"},
        "line": {"type": "integer", "minimum": 0},
    },
}

LIVELINESS: dict[str, Any] = {
    "$schema": DIALECT,
    "title": "papac.liveliness",
    "description": "A liveliness token appeared (alive true) or vanished (alive false)",
    "type": "object",
    "properties": {"key": {"type": "string"}, "alive": {"type": "boolean"}},
    "required": ["key", "alive"],
}
