"""The live view of a map in rerun (``gtslam[view]``; docs/method.md §17): a
:class:`RerunObserver` passed to :class:`gtslam.Slam` logs each frame as it is inserted,
:func:`replay_map` replays a stored map. Nothing here imports rerun until a recording is made.
"""

from __future__ import annotations

from gtslam.view.live import RerunObserver, check_recording_path, close_stream, recording_stream
from gtslam.view.replay import replay_map, stored_events
from gtslam.view.scene import REASON_COLOURS, TIMELINE, Scene, blueprint

__all__ = [
    "REASON_COLOURS",
    "TIMELINE",
    "RerunObserver",
    "Scene",
    "blueprint",
    "check_recording_path",
    "close_stream",
    "recording_stream",
    "replay_map",
    "stored_events",
]
