"""The live view: a :class:`~gtslam.records.MapObserver` that logs each inserted frame to the
rerun viewer, to an ``.rrd`` file, or both (docs/method.md §17)."""

from __future__ import annotations

from collections.abc import Mapping
from os import PathLike
from pathlib import Path
from time import perf_counter
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gtslam.camera import Camera
from gtslam.errors import ConfigError, OutputError
from gtslam.records import FrameEvent
from gtslam.view.scene import Scene, blueprint

__all__ = ["RerunObserver", "check_recording_path", "close_stream", "recording_stream"]

#: The rerun application id of gtslam's recordings.
APPLICATION_ID = "gtslam"


def recording_stream(spawn: bool, path: str | PathLike[str] | None) -> Any:
    """A rerun recording stream with gtslam's layout, sent to a newly spawned viewer
    (``spawn``), to the ``.rrd`` file ``path``, or both.

    Raises
    ------
    ConfigError
        rerun is not installed (``pip install 'gtslam[view]'``), or neither a viewer nor a
        file was asked for.
    """
    try:
        import rerun as rr
    except ImportError:
        raise ConfigError("the live view needs rerun: pip install 'gtslam[view]'") from None
    if not spawn and path is None:
        raise ConfigError("a live view needs a viewer to spawn or an .rrd file to record to")
    stream = rr.RecordingStream(APPLICATION_ID)
    sinks: list[Any] = []
    if path is not None:
        check_recording_path(path, overwrite=True)
        sinks.append(rr.FileSink(str(path)))
    if spawn:
        rr.spawn(connect=False, hide_welcome_screen=True)
        sinks.append(rr.GrpcSink())
    stream.set_sinks(*sinks, default_blueprint=blueprint())
    return stream


def close_stream(stream: Any) -> None:
    """Write what ``stream`` (:func:`recording_stream`) holds and close its sinks."""
    stream.flush()
    stream.disconnect()


def check_recording_path(path: str | PathLike[str], overwrite: bool) -> None:
    """Refuse an ``.rrd`` path that cannot be recorded to: a folder, a missing folder, or
    (unless ``overwrite``) a file that exists (nothing already saved is lost)."""
    target = Path(path)
    if target.is_dir():
        raise ConfigError(f"{target} is a directory; name the .rrd file to record to")
    if not target.parent.is_dir():
        raise ConfigError(f"{target.parent} does not exist (the folder of {target})")
    if target.suffix != ".rrd":
        raise ConfigError(f"{target}: a rerun recording is an .rrd file")
    if target.exists() and not overwrite:
        raise OutputError(f"{target} exists; pass --overwrite to replace it")


class RerunObserver:
    """Shows a map as it grows in rerun: pass it as :class:`gtslam.Slam`'s ``observer``.

    Parameters
    ----------
    camera : Camera
        The map's camera (its footprint is drawn at each frame's pose).
    spawn : bool
        Start a rerun viewer and stream to it (``gtslam run --view``).
    path : path, optional
        Also (or only) record to this ``.rrd`` file (``gtslam run --rerun FILE``).
    truth : mapping, optional
        Ground-truth poses ``(N, 3)`` by source session, drawn beside the estimates.
    image_scale, jpeg_quality
        The logged images' scale (default a quarter) and JPEG quality.
    batch_frames, batch_seconds
        Frames are buffered and sent together (which is what makes the view cheap) once
        ``batch_frames`` (25) are buffered or ``batch_seconds`` (1.0) have passed since the
        last send: what the viewer shows lags the map by that much at most.

    ``seconds`` is the time spent logging so far (what the view costs the inserting thread).
    Call :meth:`close` (or use ``with``) to flush the recording.
    """

    def __init__(
        self,
        camera: Camera,
        spawn: bool = False,
        path: str | PathLike[str] | None = None,
        truth: Mapping[int, NDArray[np.float64]] | None = None,
        image_scale: float = 0.25,
        jpeg_quality: int = 80,
        batch_frames: int = 25,
        batch_seconds: float = 1.0,
    ) -> None:
        stream = recording_stream(spawn, path)
        self._scene = Scene(
            stream, camera, truth, image_scale, jpeg_quality, batch_frames, batch_seconds
        )
        self.seconds = 0.0

    def frame_inserted(self, event: FrameEvent) -> None:
        """Log the frame just inserted (:class:`~gtslam.records.MapObserver`)."""
        start = perf_counter()
        self._scene.log(event)
        self.seconds += perf_counter() - start

    @property
    def frames(self) -> int:
        """How many frames it has been shown."""
        return self._scene.frames

    def close(self) -> None:
        """Send everything logged so far, write it and close the recording's sinks."""
        self._scene.flush()
        close_stream(self._scene.stream)

    def __enter__(self) -> RerunObserver:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()
