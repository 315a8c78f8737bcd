"""A sweep's results on disk: a Parquet dataset per table, partitioned by strategy.

    DIR/sweep.json                      the sweep file as validated, and its scenario count
    DIR/scenarios/strategy=paper/…      one row per scenario (ok or error)
    DIR/spans/strategy=paper/…          one row per scenario and span
    DIR/events/strategy=paper/…         one row per event (where the stops happen)
    DIR/traces/strategy=paper/…         every signal of every step, only with traces = true

Rows are appended as they come, in files of their own (``part-<time>-<n>-<i>.parquet``), so an
interrupted sweep keeps what it finished and a rerun adds only the rest. A scenario rerun after a
lost worker may have two rows; readers keep the newest (``written_ns``).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

TABLES = ("scenarios", "spans", "events", "traces")
PARTITION = "strategy"


class SweepStore:
    """Append rows of a sweep to DIR; read them back as pandas frames."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self._pending: dict[str, list[dict[str, Any]]] = {t: [] for t in TABLES}
        self._flushes = 0

    # ------------------------------------------------------------ the manifest
    def manifest(self) -> dict[str, Any] | None:
        path = self.root / "sweep.json"
        if not path.is_file():
            return None
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
        return data

    def write_manifest(self, data: dict[str, Any]) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        text = json.dumps(data, indent=2, sort_keys=True, ensure_ascii=False) + "\n"
        (self.root / "sweep.json").write_text(text, encoding="utf-8")

    # ------------------------------------------------------------ writing
    def add(
        self,
        scenario: dict[str, Any],
        spans: list[dict[str, Any]],
        events: list[dict[str, Any]],
        trace: dict[str, list[Any]] | None,
    ) -> None:
        scenario = {**scenario, "written_ns": time.time_ns()}
        self._pending["scenarios"].append(scenario)
        self._pending["spans"].extend(spans)
        self._pending["events"].extend(events)
        if trace is not None:
            n = len(next(iter(trace.values())))
            rows = [{k: v[i] for k, v in trace.items()} for i in range(n)]
            for row in rows:
                row.update(scenario_id=scenario["scenario_id"], strategy=scenario["strategy"])
            self._pending["traces"].extend(rows)

    @property
    def pending(self) -> int:
        return len(self._pending["scenarios"])

    def flush(self) -> None:
        """Write what is pending, one file per table and partition."""
        if not self.pending:
            return
        self._flushes += 1
        stamp = f"{time.time_ns()}-{self._flushes}"
        for table, rows in self._pending.items():
            if not rows:
                continue
            arrow = pa.Table.from_pandas(pd.DataFrame(rows), preserve_index=False)
            pq.write_to_dataset(
                arrow,
                self.root / table,
                partition_cols=[PARTITION],
                basename_template=f"part-{stamp}-{{i}}.parquet",
            )
        self._pending = {t: [] for t in TABLES}

    # ------------------------------------------------------------ reading
    def read(self, table: str, columns: list[str] | None = None) -> pd.DataFrame:
        """All rows of ``table`` (empty frame if none), the newest row per scenario for
        "scenarios"."""
        folder = self.root / table
        files = sorted(folder.rglob("*.parquet")) if folder.is_dir() else []
        if not files:
            return pd.DataFrame()
        schema = pa.unify_schemas(
            [pq.read_schema(f) for f in files], promote_options="permissive"
        ).append(pa.field(PARTITION, pa.string()))
        if columns is not None:
            columns = [c for c in columns if c in schema.names]
        dataset = ds.dataset(folder, format="parquet", partitioning="hive", schema=schema)
        frame = dataset.to_table(columns=columns).to_pandas()
        if table == "scenarios" and "written_ns" in frame:
            frame = frame.sort_values("written_ns").drop_duplicates("scenario_id", keep="last")
            frame = frame.reset_index(drop=True)
        return frame

    def done_ids(self, retry_errors: bool = False) -> set[str]:
        """Scenarios already in the dataset: ok ones, and errors of the scenario itself (a
        rerun gives the same) unless ``retry_errors``; a lost worker's are always retried."""
        frame = self.read("scenarios", ["scenario_id", "status", "error_kind", "written_ns"])
        if frame.empty:
            return set()
        again = frame["error_kind"] == "cluster"
        if retry_errors:
            again |= frame["status"] == "error"
        return set(frame.loc[~again, "scenario_id"])
