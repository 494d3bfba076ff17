"""Reading .rrd recordings back with the Rerun SDK, for the tests that check what a recording holds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rerun.chunk import RrdReader


def columns(path: Path, entity: str, column: str) -> np.ndarray:
    parts = []
    for chunk in RrdReader(str(path)).stream():
        if str(chunk.entity_path) == entity:
            batch = chunk.to_record_batch()
            if column in batch.schema.names:
                rows = [np.asarray(v, dtype=np.float64).reshape(-1) for v in batch.column(column).to_pylist()]
                parts.append(np.array(rows))
    return np.concatenate(parts) if parts else np.zeros(0)


def times_s(path: Path, entity: str, timeline: str = "sim_time") -> np.ndarray:
    """The ``timeline`` values [s] of ``entity``'s rows, in file order."""
    import pyarrow as pa

    parts = []
    for chunk in RrdReader(str(path)).stream():
        if str(chunk.entity_path) == entity:
            batch = chunk.to_record_batch()
            if timeline in batch.schema.names:
                parts.append(batch.column(timeline).cast(pa.int64()).to_numpy() * 1e-9)
    return np.concatenate(parts) if parts else np.zeros(0)


def entities(path: Path) -> set[str]:
    return {str(chunk.entity_path) for chunk in RrdReader(str(path)).stream()}
