"""A sweep's plans as tables: the parameters that vary, the heat maps' grids and axes (what the
report and its figures both read)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

__all__ = ["axes_of", "grid", "parameter_columns"]


def parameter_columns(frame: pd.DataFrame) -> list[str]:
    """The swept or designed parameters that vary between scenarios (``param_*``; a scenario
    that does not set one, NaN, has the preset's value)."""
    cols = [c for c in frame.columns if c.startswith("param_")]
    return [c for c in cols if frame[c].nunique(dropna=False) > 1]


def grid(
    plan: pd.DataFrame, metric: str, axis: str, strategy: str, order: list[str]
) -> tuple[list[str], list[Any], np.ndarray]:
    """``metric`` over ambient (columns, in ``order``) × ``axis`` (rows) for one strategy,
    averaged over whatever else varies (other parameters, lines)."""
    sub = plan[plan["strategy"] == strategy]
    table = sub.pivot_table(index=axis, columns="ambient_label", values=metric, aggfunc="mean")
    table = table.reindex(columns=[label for label in order if label in table.columns])
    return list(table.columns), list(table.index), table.to_numpy(dtype=float)


def axes_of(plan: pd.DataFrame) -> list[str]:
    """The robot axes to draw heat maps over: the design, if several, and each parameter that
    varies other than with the design (a design's own values are in the summary's table)."""
    params = parameter_columns(plan)
    if plan["design"].nunique() <= 1:
        return params
    by_design = plan.groupby("design")
    return ["design"] + [c for c in params if (by_design[c].nunique(dropna=False) > 1).any()]
