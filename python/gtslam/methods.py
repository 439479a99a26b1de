"""The methods, as data: one table of small policy objects (docs/method.md §6.2).

Each :class:`Method` holds what distinguishes it: its texture signal (:mod:`gtslam.signals`),
whether loop candidates must overlap at the current estimates (the overlap gate), its loop
scope and its report labels. CLI choices, config validation, evaluation names and report
labels all come from :data:`METHODS`; no other module compares a method's name. A ninth
method is one :func:`register` call (plus, at most, one signal class). This module imports
neither OpenCV nor GTSAM.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from gtslam.signals import JihSignal, KldSignal, NoSignal, TextureSignal

__all__ = ["METHODS", "LoopScope", "Method", "method", "register"]

#: ``"none"``: no loop closing (odometry only); ``"single"``: one map across all sessions;
#: ``"many"``: a fresh map per session (the paper's Original (Many)).
LoopScope = Literal["none", "single", "many"]


@dataclass(frozen=True, slots=True)
class Method:
    """One method of the paper (or gtslam's own).

    ``name`` is the ``method=`` value, ``label`` its plot label and ``table_label`` its row in
    the accuracy table; ``signal`` scales loop covariances; ``overlap_gate`` skips candidates
    whose footprints do not overlap at the current estimates (optimising once before the
    loops are searched); ``loop_scope`` says which frames loops may join.
    """

    name: str
    label: str
    table_label: str
    signal: TextureSignal = field(default_factory=NoSignal)
    overlap_gate: bool = False
    loop_scope: LoopScope = "single"

    @property
    def closes_loops(self) -> bool:
        """Whether the method searches loop closures (and so needs a vocabulary)."""
        return self.loop_scope != "none"


#: Every method by name, in the order reports list them.
METHODS: dict[str, Method] = {}


def register(entry: Method) -> Method:
    """Add ``entry`` to :data:`METHODS` (a name already there is refused)."""
    if entry.name in METHODS:
        raise ValueError(f"a method named {entry.name!r} is already registered")
    METHODS[entry.name] = entry
    return entry


def method(name: str) -> Method:
    """The method called ``name``; ``ValueError`` names the choices otherwise."""
    try:
        return METHODS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown method {name!r}; choose one of {', '.join(METHODS)}") from None


for _entry in (
    Method("odometry", "Odometry", "Odometry", loop_scope="none"),
    Method("original-single", "Original (Single)", "Original (Single)"),
    Method("original-many", "Original (Many)", "Original (Many)", loop_scope="many"),
    Method("kld", "KLD", "KLD", KldSignal()),
    Method("kld-gray", "KLD (Gray)", "KLD (Grayscale)", KldSignal(gray=True)),
    Method("overlap", "Overlap", "Visual Overlap", overlap_gate=True),
    Method("jih", "JIH", "Joint Intensity Histogram", JihSignal()),
    Method("kld-overlap", "KLD + Overlap", "KLD + Overlap", KldSignal(), overlap_gate=True),
):
    register(_entry)
