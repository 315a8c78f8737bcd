"""Math namespaces: one model function for plain floats, numpy arrays and CasADi symbols.

Every equation of the models is written once, as plain arithmetic plus the few functions of a
namespace ``ops``: the plant and the estimators run it on floats (:data:`FLOAT`, ``math``),
vectorised code and tests on arrays (:data:`NUMPY`), the offline NLP on CasADi symbols
(:data:`CASADI`). :func:`namespace` picks the namespace from the arguments, once per call.

A branch that depends on a value is written ``ops.where(condition, if_true, if_false)``: for
symbols and arrays both sides are evaluated, so each must be finite for every input (guard the
division, do not rely on the branch).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True, slots=True)
class Ops:
    """The functions a model may call beyond arithmetic."""

    name: str
    exp: Callable[[Any], Any]
    expm1: Callable[[Any], Any]
    sqrt: Callable[[Any], Any]
    fabs: Callable[[Any], Any]
    sin: Callable[[Any], Any]
    cos: Callable[[Any], Any]
    fmax: Callable[[Any, Any], Any]
    fmin: Callable[[Any, Any], Any]
    where: Callable[[Any, Any, Any], Any]  # where(condition, if_true, if_false)


def _where_float(condition: Any, if_true: Any, if_false: Any) -> Any:
    return if_true if condition else if_false


def _casadi_where(condition: Any, if_true: Any, if_false: Any) -> Any:
    import casadi as ca

    return ca.if_else(condition, if_true, if_false)


def _casadi(name: str) -> Callable[..., Any]:
    def call(*args: Any) -> Any:
        import casadi as ca

        return getattr(ca, name)(*args)

    call.__name__ = name
    return call


FLOAT = Ops(
    "float", math.exp, math.expm1, math.sqrt, abs, math.sin, math.cos, max, min, _where_float
)
NUMPY = Ops(
    "numpy", np.exp, np.expm1, np.sqrt, np.abs, np.sin, np.cos, np.maximum, np.minimum, np.where
)
#: CasADi (imported on first use: it is needed by the offline planner only)
CASADI = Ops(
    "casadi",
    _casadi("exp"),
    _casadi("expm1"),
    _casadi("sqrt"),
    _casadi("fabs"),
    _casadi("sin"),
    _casadi("cos"),
    _casadi("fmax"),
    _casadi("fmin"),
    _casadi_where,
)


def namespace(*values: Any) -> Ops:
    """The namespace for these arguments: CasADi if any is a CasADi type, numpy if any is an
    array, else plain floats (numpy scalars included)."""
    found = FLOAT
    for v in values:
        t = type(v)
        if t is float or t is int:
            continue
        if t.__module__.startswith("casadi"):
            return CASADI
        if isinstance(v, np.ndarray):
            found = NUMPY
    return found
