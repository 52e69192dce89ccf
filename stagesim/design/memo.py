"""Bounded memos for the parser's pure steps, keyed on an exact serialisation of their inputs.

A design sweep parses the same base design hundreds of times with one or two numbers changed, so most
of each parse (a part, a flexure, the stage-wide tables) repeats one already made. The parser memoises
those steps here. Two rules keep a memoised parse identical to a fresh one:

* **exact keys**: a key is the :mod:`pickle` of everything the step reads (:func:`exact_key`). Pickle
  records each value's type and a float's 8 bytes, so ``1``, ``1.0`` and ``True`` differ, as do ``0.0``
  and ``-0.0`` (which compare equal, and would share a dict key); equal bytes unpickle to equal data of
  the same types. Data pickle cannot encode is not memoised: the step runs as it would without a memo.
* **only successes**: a step that raises stores nothing, so an invalid design raises afresh every time,
  with the message the unmemoised parser gives (which may name values, such as every known parameter,
  that the key leaves out).

The memoised results are frozen dataclasses of numbers, strings and tuples, read-only views, or are
copied before they are handed out (:func:`stagesim.design.expressions.resolve_parameters`): a caller
cannot change what a later parse returns.
"""

from __future__ import annotations

import pickle
import weakref
from collections import OrderedDict
from collections.abc import Callable
from typing import TypeVar

__all__ = ["Memo", "exact_key", "clear_memos"]

T = TypeVar("T")


def exact_key(*inputs) -> bytes | None:
    """The pickle of `inputs` (module notes), or None if they cannot be pickled (then do not memoise).

    Equal bytes mean equal inputs of the same types; the converse may fail (pickle shares a repeated
    object, a string say, by reference), which costs a recomputation, never a wrong result.
    """
    try:
        return pickle.dumps(inputs, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # anything pickle refuses (an open file, a lambda, a recursion too deep): no memo
        return None


#: Every memo made, for :func:`clear_memos`.
_MEMOS: weakref.WeakSet = weakref.WeakSet()


def clear_memos() -> None:
    """Empty every memo (a parse afterwards starts from nothing, as the first one of a process does)."""
    for memo in list(_MEMOS):
        memo.clear()


class Memo:
    """A least-recently-used memo of at most `maxsize` successful results.

    Safe to share between threads: each change is one call of the C ``OrderedDict``, and a race costs at
    most a recomputation.

    Parameters
    ----------
    maxsize : int
        Entries kept; the least recently used goes when a new one would exceed it.
    """

    def __init__(self, maxsize: int):
        self.maxsize = max(1, maxsize)
        self._entries: OrderedDict = OrderedDict()
        _MEMOS.add(self)

    def __len__(self) -> int:
        return len(self._entries)

    def clear(self) -> None:
        self._entries.clear()

    def get(self, key, compute: Callable[..., T], *args) -> T:
        """The result stored under `key`, else ``compute(*args)`` stored under it; `key` None: ``compute(*args)``
        alone.

        An exception of `compute` propagates and nothing is stored.
        """
        if key is None:
            return compute(*args)
        entries = self._entries
        try:
            value = entries[key]
        except KeyError:
            value = compute(*args)
            entries[key] = value
            self._trim()
        else:
            self._touch(key)
        return value

    def remember(self, key) -> bool:
        """Record `key` (with the value None); whether it was recorded already."""
        if key in self._entries:
            self._touch(key)
            return True
        self._entries[key] = None
        self._trim()
        return False

    # Another thread may have removed the entry since it was looked up: then there is nothing to do.

    def _touch(self, key) -> None:
        try:
            self._entries.move_to_end(key)
        except KeyError:
            pass

    def _trim(self) -> None:
        while len(self._entries) > self.maxsize:
            try:
                self._entries.popitem(last=False)
            except KeyError:
                break
