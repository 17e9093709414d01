"""The values logged in an `.rrd`, read back with Rerun's own chunk reader (not the code that wrote them)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import rerun.chunk as rrc


def rrd_columns(path: str | Path) -> dict[str, dict[str, list[Any]]]:
    """Every entity's columns of ``path``'s first recording: ``{entity: {column: [row values...]}}``.

    Rows of an entity's chunks are concatenated in file order; a static chunk
    and a temporal one of the same entity land in the same lists (column names
    such as ``Scalars:scalars``, ``capture_time`` or ``stage`` tell them apart).
    """
    out: dict[str, dict[str, list[Any]]] = defaultdict(lambda: defaultdict(list))
    for chunk in rrc.RrdReader(str(path)).store().stream():
        batch = chunk.to_record_batch()
        for name, column in zip(batch.schema.names, batch.columns):
            if name == "rerun.controls.RowId":
                continue
            out[chunk.entity_path][name].extend(column.to_pylist())
    return out


def scalars(columns: dict[str, dict[str, list[Any]]], entity: str) -> list[float]:
    """The scalar series logged at ``entity`` (one value a row)."""
    return [float(v[0]) for v in columns[entity]["Scalars:scalars"] if v]
