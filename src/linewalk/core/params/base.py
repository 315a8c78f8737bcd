"""Validated, frozen parameter records and the error messages users see when input is wrong.

Every parameter record is a frozen pydantic model that rejects unknown keys. Loading goes
through :func:`build`, which turns pydantic's errors into one message per problem naming the
field (with its dotted path), the value with its unit, what was expected and, for a misspelt
key, the closest valid name. pydantic is used because it already does type coercion, bounds and
cross-field checks well; we only rewrite its messages.
"""

from __future__ import annotations

import difflib
import functools
from collections.abc import Sequence
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError, create_model
from pydantic_core import PydanticCustomError

from linewalk.core.units import unit_of


class ParameterError(ValueError):
    """Raised when a configuration or preset is invalid. The message lists every problem."""


class Record(BaseModel):
    """Base of every parameter record: frozen, strict about unknown keys."""

    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True, strict=True)


R = TypeVar("R", bound=Record)


def _model_at(cls: type[BaseModel], path: tuple[Any, ...]) -> type[BaseModel] | None:
    """The nested model class that owns the last element of ``path`` (None if unknown)."""
    model: type[BaseModel] = cls
    for part in path[:-1]:
        field = model.model_fields.get(str(part))
        if field is None:
            return None
        annotation = field.annotation
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            model = annotation
        else:
            return None
    return model


def describe_value(name: str, value: Any) -> str:
    unit = unit_of(name)
    return f"{value!r} {unit}".rstrip() if unit else repr(value)


def format_errors(cls: type[BaseModel], error: ValidationError, source: str) -> str:
    lines = [f"invalid {cls.__name__} in {source}:"]
    for item in error.errors():
        loc = tuple(item["loc"])
        dotted = ".".join(str(p) for p in loc) or "<record>"
        name = str(loc[-1]) if loc else ""
        if item["type"] == "extra_forbidden":
            owner = _model_at(cls, loc)
            valid = list(owner.model_fields) if owner is not None else []
            hint = suggestion(name, valid, cutoff=0.5)
            lines.append(
                f"  - unknown key '{dotted}'{hint} (valid keys here: {', '.join(sorted(valid))})"
            )
        elif item["type"] == "missing":
            lines.append(f"  - missing required key '{dotted}' [{unit_of(name) or '-'}]")
        elif item["type"] == "cross_field":
            ctx = item.get("ctx", {})
            path = ".".join([*(str(p) for p in loc), str(ctx.get("field", ""))])
            lines.append(f"  - {path} = {ctx.get('shown', '')}: expected {ctx.get('expected', '')}")
        else:
            shown = describe_value(name, item.get("input"))
            message = item["msg"]
            if item["type"] == "value_error":
                message = message.removeprefix("Value error, ")
            if isinstance(item.get("input"), str) and item["type"] in ("float_type", "int_type"):
                message += " (a quoted value is text: write the number without quotes)"
            lines.append(f"  - {dotted} = {shown}: {message}")
    return "\n".join(lines)


def build(cls: type[R], data: dict[str, Any], source: str = "<input>") -> R:
    """Validate ``data`` into ``cls``; raise :class:`ParameterError` with readable messages."""
    try:
        return cls.model_validate(data)
    except ValidationError as error:
        raise ParameterError(format_errors(cls, error, source)) from None


@functools.cache
def _one_field(cls: type[BaseModel], name: str) -> type[Record]:
    field = cls.model_fields[name]
    definitions: dict[str, Any] = {name: (field.annotation, field)}
    # the field with its bounds, alone, under cls's name
    model: type[Record] = create_model(cls.__name__, __base__=Record, **definitions)
    return model


def validate_field(cls: type[BaseModel], name: str, value: Any, source: str = "<input>") -> Any:
    """``value`` validated as the field ``name`` of ``cls`` is in a file (its type and bounds):
    for a value given apart from its record (a command-line or keyword override); raises
    :class:`ParameterError` as :func:`build` does."""
    return getattr(build(_one_field(cls, name), {name: value}, source), name)


def suggestion(value: str, valid: Sequence[str], cutoff: float = 0.6) -> str:
    """ "; did you mean 'x'?" for the closest valid name, or '' if none is close."""
    close = difflib.get_close_matches(value, list(valid), n=1, cutoff=cutoff)
    return f"; did you mean '{close[0]}'?" if close else ""


def unknown_name(field: str, value: str, valid: Sequence[str]) -> str:
    """'field = 'value': unknown; did you mean 'x'? (expected one of ...)' for a name lookup."""
    return f"{field} = {value!r}: unknown{suggestion(value, valid)} (expected one of {', '.join(valid)})"


def check(condition: bool, field: str, value: object, expected: str) -> None:
    """Cross-field check helper for model validators: raise a message naming field and unit."""
    if not condition:
        raise PydanticCustomError(
            "cross_field",
            "{field} = {shown}; expected {expected}",
            {"field": field, "shown": describe_value(field, value), "expected": expected},
        )
