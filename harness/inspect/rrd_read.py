"""Reading an .rrd back (rerun.chunk.RrdReader): one entity's components as columns in time order.

For tests and tools that check what a recording holds; the viewer needs none of this.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from harness.inspect.entities import TIMELINE


def entity_columns(path: Path, entity: str, static: bool = False) -> dict[str, list]:
    """{component column name: values, "sim_time": seconds} of one entity's timed rows, sorted by
    sim time (static=True: its static rows instead, no time). entity without the leading "/"."""
    from rerun.chunk import RrdReader

    want = "/" + entity.lstrip("/")
    rows: list[dict] = []
    for chunk in RrdReader(str(path)).store().stream().to_chunks():
        if chunk.entity_path != want or bool(chunk.is_static) != static:
            continue
        rb = chunk.to_record_batch()
        names = [n for n in rb.schema.names if n != "rerun.controls.RowId" and n != "log_time"]
        cols = {n: rb.column(rb.schema.names.index(n)).to_pylist() for n in names}
        for i in range(rb.num_rows):
            rows.append({n: cols[n][i] for n in names})
    if not static:
        for r in rows:
            r[TIMELINE] = r[TIMELINE].total_seconds() if hasattr(r[TIMELINE], "total_seconds") else float(r[TIMELINE])
        rows.sort(key=lambda r: r[TIMELINE])
    out: dict[str, list] = {}
    for r in rows:
        for k, v in r.items():
            out.setdefault(k, []).append(v)
    return out


def column_array(values: list, width: int) -> np.ndarray:
    """A component column of one instance per row (e.g. [[x, y, z]] each) as an (N, width) array."""
    return np.array([np.asarray(v, dtype=float).reshape(-1)[:width] for v in values]).reshape(-1, width)


def store_entities(path: Path, blueprint: bool = False) -> set[str]:
    """Entity paths of the file's first recording (blueprint=True: of its blueprint)."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    stores = reader.blueprints() if blueprint else reader.recordings()
    if not stores:
        return set()
    return {c.entity_path for c in reader.store(store=stores[0]).stream().to_chunks()}
