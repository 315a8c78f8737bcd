"""A griffe extension for the API reference: the docstrings' Sphinx roles (``:func:`x```,
``:class:`x```, …) read as code in Markdown (`` `x` ``), not as ":func:" before it."""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:mod|func|class|meth|data|attr|exc|obj):(`[^`]+`)")


def plain_roles(text: str) -> str:
    """``text`` with every Sphinx role replaced by its code span."""
    return ROLE.sub(r"\1", text)


class SphinxRolesAsCode(griffe.Extension):
    def on_object(self, *, obj: griffe.Object, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = plain_roles(obj.docstring.value)
