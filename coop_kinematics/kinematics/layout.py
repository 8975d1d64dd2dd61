"""Flat rows of named fields: where each output of a generated program sits.

Every evaluator here (a robot frame's :class:`~coop_kinematics.kinematics.evaluator.Evaluator`,
the reference sweep, the cooperation kernel) produces one flat float64 row per state. The
:class:`Layout` of that row is derived in one place, :meth:`Layout.flatten`, from the named
outputs the algorithm returns (nested lists whose nesting is the field's shape), so no
offset is ever written by hand: a node that republishes numbers asks the layout where they
are.
"""

from __future__ import annotations

import math
import sys
import threading
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

Shape = tuple[int, ...]
_FLOAT64 = np.dtype(np.float64)


def _shape_of(value: Any) -> Shape:
    """The shape of a nested list of scalars (``[]`` for a scalar)."""
    if isinstance(value, (list, tuple)):
        return (len(value), *_shape_of(value[0])) if value else (0,)
    return ()


def _flat(value: Any, out: list) -> None:
    if isinstance(value, (list, tuple)):
        for item in value:
            _flat(item, out)
    else:
        out.append(value)


class Layout(Mapping[str, tuple[int, Shape]]):
    """Named fields of a flat row, row-major, in order: ``name -> (offset, shape)``.

    Example:
        >>> layout, flat = Layout.flatten({"pose": [[1, 0], [0, 1]], "twist": [5, 6, 7]})
        >>> layout["twist"], layout.size, flat
        ((4, (3,)), 7, [1, 0, 0, 1, 5, 6, 7])
        >>> layout.view(np.arange(7.0), "pose")
        array([[0., 1.],
               [2., 3.]])
    """

    __slots__ = ("_fields", "_record", "_slices", "size")

    def __init__(self, fields: Sequence[tuple[str, Shape]]) -> None:
        self._fields: dict[str, tuple[int, Shape]] = {}
        self._slices: dict[str, tuple[int, int, Shape]] = {}
        offset = 0
        for name, shape in fields:
            if name in self._fields:
                raise ValueError(f"field {name!r} appears twice")
            size = math.prod(shape)
            self._fields[name] = (offset, tuple(shape))
            self._slices[name] = (offset, offset + size, tuple(shape))
            offset += size
        self.size = offset
        # one row as a single structured value whose named fields are the row's fields
        self._record = np.dtype({
            "names": list(self._fields),
            "formats": [(np.float64, shape) for _, shape in self._fields.values()],
            "offsets": [8 * start for start, _ in self._fields.values()],
            "itemsize": 8 * offset,
        })

    @staticmethod
    def flatten(named: Mapping[str, Any]) -> tuple[Layout, list]:
        """The layout of named nested-list outputs and their scalars, flattened in order."""
        layout = Layout([(name, _shape_of(value)) for name, value in named.items()])
        flat: list = []
        for value in named.values():
            _flat(value, flat)
        return layout, flat

    def __getitem__(self, name: str) -> tuple[int, Shape]:
        return self._fields[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._fields)

    def __len__(self) -> int:
        return len(self._fields)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Layout) and self._fields == other._fields

    def __hash__(self) -> int:
        return hash(tuple(self._fields.items()))

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}@{o}{list(s)}" for k, (o, s) in self._fields.items())
        return f"Layout({inner}; size {self.size})"

    def view(self, row: np.ndarray, name: str) -> np.ndarray:
        """Field ``name`` of one row (1-D), as a view in the field's shape."""
        start, stop, shape = self._slices[name]
        part = row[start:stop]
        return part if len(shape) == 1 else part.reshape(shape)

    def record(self, row: np.ndarray) -> Any:
        """Every field of one row, as views in their shapes, indexed by name (``rec["pose"]``).

        A C-contiguous float64 row of at least :attr:`size` values becomes one 0-d
        structured array over its memory (a single numpy call, after which each field's
        view costs one index: what keeps building a state's fields cheap); any other row, a
        dict of the views :meth:`view` makes. Either way the views share the row's memory
        and its writeability.
        """
        if row.dtype is _FLOAT64:
            try:
                return np.ndarray((), self._record, row)
            except (TypeError, ValueError):  # too short, or not contiguous
                pass
        return {name: self.view(row, name) for name in self._fields}

    def batch_view(self, rows: np.ndarray, name: str) -> np.ndarray:
        """Field ``name`` of N rows ((N, size)), as an (N, *shape) view."""
        start, stop, shape = self._slices[name]
        part = rows[:, start:stop]
        return part if len(shape) == 1 else part.reshape((rows.shape[0], *shape))

    def indices(self, name: str) -> np.ndarray:
        """Positions of field ``name`` in a row, in the field's shape (``row[indices]`` is it)."""
        start, stop, shape = self._slices[name]
        return np.arange(start, stop, dtype=np.intp).reshape(shape)


class RowPool:
    """The memory of the last batches an evaluator returned, reused once nothing refers to it.

    A batch of N states is N rows of about a kilobyte. New memory costs the operating
    system's first-touch page faults, which for 100,000 states take about as long as the
    evaluation itself (docs/benchmarks.md). The pool keeps the rows of the last
    :attr:`KEEP` large batches it handed out; when one of them is referenced by nothing but
    the pool (its batch and every view of its fields are gone), the next batch of that shape
    is written there instead of into new memory. A batch that is still held, or any view of
    it, is never written to. :meth:`clear` lets the kept memory go.

    Example:
        >>> pool = RowPool()
        >>> first = pool.take((20_000, 16))
        >>> address = first.__array_interface__["data"][0]
        >>> del first                                   # the caller dropped its batch
        >>> pool.take((20_000, 16)).__array_interface__["data"][0] == address
        True
    """

    KEEP = 2  # a loop ``batch = f(...)`` still holds the previous batch during the call
    MIN_BYTES = 1 << 20  # smaller arrays come quickly from the allocator's own free lists

    def __init__(self) -> None:
        self._kept: list[np.ndarray] = []
        self._lock = threading.Lock()

    def take(self, shape: tuple[int, int]) -> np.ndarray:
        """An uninitialised C-contiguous float64 array of ``shape`` that nothing else uses."""
        if shape[0] * shape[1] * 8 < self.MIN_BYTES:
            return np.empty(shape)
        with self._lock:
            for i in range(len(self._kept)):
                rows = self._kept[i]
                # references: the list, the name rows, getrefcount's argument
                if rows.shape == shape and sys.getrefcount(rows) == 3:
                    del self._kept[i]
                    break
            else:
                rows = np.empty(shape)
            self._kept.append(rows)
            del self._kept[:-self.KEEP]
            return rows

    def clear(self) -> None:
        """Forget the kept memory (it is freed once the batches using it are gone)."""
        with self._lock:
            self._kept.clear()
