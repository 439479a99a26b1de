"""Deprecated aliases of renamed public names, kept for one release (CHANGELOG.md)."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["alias_getattr"]


def alias_getattr(module: str, aliases: Mapping[str, tuple[str, Callable[[], Any]]]) -> Any:
    """A module ``__getattr__`` serving each old name in ``aliases`` (old name -> (new name,
    getter)) with a ``DeprecationWarning`` that names the replacement."""

    def module_getattr(name: str) -> Any:
        if name in aliases:
            new, getter = aliases[name]
            warnings.warn(
                f"{module}.{name} is deprecated; use {new}", DeprecationWarning, stacklevel=2
            )
            return getter()
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return module_getattr
