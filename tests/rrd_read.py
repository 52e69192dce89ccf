"""Reading Rerun recordings back in tests (``rerun.chunk.RrdReader``, rerun-sdk 0.41)."""

from __future__ import annotations

import numpy as np
from rerun.chunk import RrdReader

__all__ = ["chunks", "column", "vec_column", "static_text", "entities"]


def chunks(path, entity, static=None, timeline=None):
    return list(RrdReader(path).stream().filter(content=entity, is_static=static, has_timeline=timeline))


def column(path, entity, component, timeline=None):
    """Temporal values of one component (rows in time order) and the index column (int64 ns or sequence)."""
    values, index = [], []
    for ch in chunks(path, entity, static=False, timeline=timeline):
        if ch.entity_path != entity:
            continue
        rb = ch.to_record_batch()
        values.append(np.asarray(rb.column(component).flatten()).reshape(rb.num_rows, -1))
        if timeline:
            index.append(np.asarray(rb.column(timeline).cast("int64")))
    order = np.argsort(np.concatenate(index), kind="stable") if index else None
    v = np.concatenate(values)
    return (v[order], np.concatenate(index)[order]) if order is not None else (v, None)


def vec_column(path, entity, component, timeline):
    """Like column for fixed-size-list components (translations, quaternions): (n, k)."""
    values, index = [], []
    for ch in chunks(path, entity, static=False, timeline=timeline):
        if ch.entity_path != entity:
            continue
        rb = ch.to_record_batch()
        col = rb.column(component)  # list<fixed_size_list<float32, k>>
        inner = col.flatten()
        k = inner.type.list_size
        values.append(np.asarray(inner.flatten()).reshape(-1, k))
        index.append(np.asarray(rb.column(timeline).cast("int64")))
    idx = np.concatenate(index)
    order = np.argsort(idx, kind="stable")
    return np.concatenate(values)[order], idx[order]


def static_text(path, entity) -> str:
    found = [c for c in chunks(path, entity, static=True) if c.entity_path == entity]
    assert found, f"no static {entity}"
    return found[-1].to_record_batch().column("TextDocument:text").to_pylist()[-1][0]


def entities(path) -> set[str]:
    return {c.entity_path for c in RrdReader(path).stream()}
