"""One call at a time: :func:`serialised` methods of an object run under its re-entrant lock, so
that any thread may use the object and concurrent calls queue instead of interleaving."""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from typing import Concatenate, ParamSpec, Protocol, TypeVar

__all__ = ["Serialised", "serialised"]

P = ParamSpec("P")
R = TypeVar("R")


class Serialised(Protocol):
    """An object whose :func:`serialised` methods share the lock ``_lock``."""

    _lock: threading.RLock


S = TypeVar("S", bound=Serialised)


def serialised(method: Callable[Concatenate[S, P], R]) -> Callable[Concatenate[S, P], R]:
    """Run ``method`` holding its object's ``_lock`` (a ``threading.RLock``, so a serialised
    method may call another)."""

    @functools.wraps(method)
    def locked(self: S, /, *args: P.args, **kwargs: P.kwargs) -> R:
        with self._lock:
            return method(self, *args, **kwargs)

    return locked
