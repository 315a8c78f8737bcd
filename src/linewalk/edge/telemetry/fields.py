"""The field machinery of the telemetry schema: a field's spec, strict checks of a JSON object
against a table of them, bounded JSON decoding and NaN-free encoding. The tables themselves (the
one mapping of the interface) are :mod:`linewalk.edge.telemetry.schema`'s, which re-exports these."""

from __future__ import annotations

import difflib
import itertools
import json
import math
import re
import unicodedata
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from linewalk.core.units import unit_of

MAX_TEXT_LENGTH = 200
#: the longest integer literal a payload may hold, sign included (the schema's largest integer,
#: 2**62, has 19 digits); a longer one is refused before Python converts it (CPython refuses
#: more than 4300 digits with a ValueError, and converting is quadratic below that)
MAX_INTEGER_DIGITS = 24
#: Unicode categories replaced by U+FFFD in the text of a message from a robot: control
#: characters (NUL, ESC, ...), format characters (the bidi overrides and isolates U+202A-U+202E,
#: U+2066-U+2069, zero-width ones), lone surrogates (not encodable as UTF-8), line/paragraph
#: separators
UNSAFE_TEXT_CATEGORIES = frozenset({"Cc", "Cf", "Cs", "Zl", "Zp"})
REPLACEMENT = "\ufffd"
#: the deepest nesting of arrays and objects a payload may have (the schema's messages need 4); a
#: deeper one is refused before it is parsed (3,000 nested ``[`` made the parser recurse)
MAX_JSON_DEPTH = 16
_JSON_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)
_NOT_BRACKETS = bytes(b for b in range(256) if b not in b"[]{}")


class SchemaError(ValueError):
    """A payload that does not match the schema; the message is the reason (logged)."""


@dataclass(frozen=True, slots=True)
class FieldSpec:
    """One payload field: JSON type, bounds, whether null (NaN/unknown) is allowed."""

    kind: type  # float, int, str or bool
    description: str
    minimum: float | None = None
    maximum: float | None = None
    nullable: bool = False
    choices: tuple[str, ...] | None = None
    required: bool = True

    @property
    def type_name(self) -> str:
        return {float: "number", int: "integer", str: "string", bool: "boolean", list: "array"}[
            self.kind
        ]


def float_field(
    description: str, lo: float | None = None, hi: float | None = None, nullable: bool = False
) -> FieldSpec:
    return FieldSpec(float, description, lo, hi, nullable)


def int_field(description: str, lo: int | None = 0, hi: int | None = None) -> FieldSpec:
    return FieldSpec(int, description, lo, hi)


def text_field(description: str, choices: tuple[str, ...] | None = None) -> FieldSpec:
    return FieldSpec(str, description, choices=choices)


def _check_value(name: str, spec: FieldSpec, value: Any) -> None:
    unit = unit_of(name)
    shown = f"{value!r} {unit}".rstrip() if unit else repr(value)
    if value is None:
        if not spec.nullable:
            raise SchemaError(f"{name} = null: not nullable (expected {spec.type_name})")
        return
    _check_type(name, spec, value, shown)
    if spec.kind in (float, int):
        if spec.minimum is not None and value < spec.minimum:
            raise SchemaError(f"{name} = {shown}: below the minimum {spec.minimum:g} {unit}")
        if spec.maximum is not None and value > spec.maximum:
            raise SchemaError(f"{name} = {shown}: above the maximum {spec.maximum:g} {unit}")
    if spec.kind is str:
        if len(value) > MAX_TEXT_LENGTH:
            raise SchemaError(f"{name}: text of {len(value)} characters, at most {MAX_TEXT_LENGTH}")
        if spec.choices is not None and value not in spec.choices:
            raise SchemaError(
                f"{name} = {value!r}: expected one of {', '.join(map(repr, spec.choices))}"
            )


def _check_type(name: str, spec: FieldSpec, value: Any, shown: str) -> None:
    """The value's JSON type is the field's (a bool is no number; a float must be finite)."""
    if spec.kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if ok and not math.isfinite(value):
            raise SchemaError(f"{name} = {shown}: not finite (send null for unknown)")
    elif spec.kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = isinstance(value, spec.kind)
    if not ok:
        raise SchemaError(
            f"{name} = {shown}: expected {spec.type_name}, got {type(value).__name__}"
        )


def check_fields(obj: Any, specs: Mapping[str, FieldSpec], what: str) -> dict[str, Any]:
    """Check a JSON object against a field table: no unknown, no missing, right types."""
    if not isinstance(obj, dict):
        raise SchemaError(f"{what}: expected a JSON object, got {type(obj).__name__}")
    for key in obj:
        if key not in specs:
            close = difflib.get_close_matches(str(key), list(specs), n=1, cutoff=0.6)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise SchemaError(f"{what}: unknown field {str(key)[:60]!r}{hint}")
    for key, spec in specs.items():
        if key not in obj:
            if spec.required:
                raise SchemaError(f"{what}: missing field '{key}' [{unit_of(key) or '-'}]")
            continue
        _check_value(key, spec, obj[key])
    return obj


def decode_json(payload: bytes, limit: int, what: str, *, clean: bool = False) -> Any:
    """The JSON of a payload, or SchemaError with the reason: every failure to decode (bad UTF-8,
    bad JSON, too deep, an integer of more than :data:`MAX_INTEGER_DIGITS` digits, a number that
    is not a finite float, NaN/Infinity) is a SchemaError, nothing else escapes.

    ``clean``: every string (keys too) has its unsafe characters replaced
    (:func:`clean_text`); the ground station decodes what robots send this way."""
    if len(payload) > limit:
        raise SchemaError(f"{what}: payload of {len(payload)} bytes, at most {limit}")
    check_json_depth(payload, what)
    try:
        obj = json.loads(
            payload.decode("utf-8"),
            parse_constant=_reject_constant,
            parse_int=_parse_int,
            parse_float=_parse_float,
        )
        return _clean(obj) if clean else obj
    except SchemaError as error:
        raise SchemaError(f"{what}: {error}") from None
    except (ValueError, RecursionError, MemoryError) as error:  # JSONDecodeError, UTF-8 included
        raise SchemaError(f"{what}: not JSON ({str(error)[:200]})") from None


def check_json_depth(payload: bytes, what: str) -> None:
    """SchemaError if arrays and objects nest deeper than :data:`MAX_JSON_DEPTH` in
    ``payload`` (found without parsing it)."""
    depth = json_depth(payload)
    if depth > MAX_JSON_DEPTH:
        raise SchemaError(
            f"{what}: arrays and objects nested {depth} deep, at most {MAX_JSON_DEPTH} (not parsed)"
        )


def json_depth(payload: bytes) -> int:
    """How deep arrays and objects nest in ``payload`` (JSON text or not: the brackets outside
    strings are counted, without parsing). Linear in the payload, in C but for the brackets."""
    brackets = _JSON_STRING.sub(b"", payload).translate(None, _NOT_BRACKETS)
    if not brackets:
        return 0
    steps = (1 if b in b"[{" else -1 for b in brackets)
    return max(itertools.accumulate(steps))


def _parse_int(text: str) -> int:
    if len(text) > MAX_INTEGER_DIGITS:
        raise SchemaError(f"an integer of {len(text)} characters, at most {MAX_INTEGER_DIGITS}")
    return int(text)


def _parse_float(text: str) -> float:
    if len(text) > 64:
        raise SchemaError(f"a number of {len(text)} characters, at most 64")
    value = float(text)
    if not math.isfinite(value):
        raise SchemaError(f"number {text[:40]} is out of range (not a finite float)")
    return value


def _reject_constant(name: str) -> Any:
    raise SchemaError(f"JSON constant {name} is not allowed (send null for unknown)")


def clean_text(text: str) -> str:
    """``text`` with every character of :data:`UNSAFE_TEXT_CATEGORIES` replaced by U+FFFD (one
    for one: the length is kept)."""
    if text.isprintable():  # fast path: no Cc, Cf, Cs, Zl, Zp (nor others) in it
        return text
    return "".join(
        REPLACEMENT if unicodedata.category(c) in UNSAFE_TEXT_CATEGORIES else c for c in text
    )


def _clean(obj: Any) -> Any:
    if isinstance(obj, str):
        return clean_text(obj)
    if isinstance(obj, dict):
        return {clean_text(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_clean(v) for v in obj]
    return obj


def finite_float(value: Any) -> float | None:
    """``value`` as a float if it is a finite number (not a bool), else None (an int too large
    for a float included)."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def dumps(obj: Any) -> bytes:
    """Compact JSON; NaN/inf are sent as null (the schema marks which fields may be null)."""
    return json.dumps(_nan_to_none(obj), separators=(",", ":"), allow_nan=False).encode()


def _nan_to_none(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_nan_to_none(v) for v in obj]
    return obj
