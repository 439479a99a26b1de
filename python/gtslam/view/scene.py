"""What the live view draws of a map, and where (docs/method.md §17): one frame's image with
its keypoints and odometry inliers, each session's trajectory (estimate and ground truth),
the loop candidates coloured by verdict and reason, the footprint on the floor, the texture
signal, the odometry fit and the fragments, all on the ``frame`` timeline of a rerun
recording.

Entity paths (the map's y axis points up: rerun's 2D views grow downwards, so world y is
drawn negated):

- ``camera/image`` (JPEG at ``image_scale``), ``camera/image/keypoints``,
  ``camera/image/inliers``;
- ``world/s{K}/estimate`` (line strips, redrawn now and then: :class:`Scene`; a floating
  fragment's frames have no estimate on the map, so the estimate breaks there),
  ``world/s{K}/truth`` (drawn whole at the session's first frame), ``world/robot``,
  ``world/footprint``, ``world/loops`` (this frame's candidates);
- ``signal/kld`` (the frame's KLD score), ``signal/cov_scale`` (the largest covariance scale
  the texture signal gave the frame's estimated loop candidates: KLD and JIH),
  ``odometry/inliers``, ``odometry/matches``, ``fragments/floating``
  (scalars) and ``events`` (text: lost, fragment attached, loop accepted).

Colours and sizes are logged once (static); the frames' geometry and values are sent in
batches as columns, which costs a fraction of a ``log`` call per frame.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from time import perf_counter
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.camera import Camera
from gtslam.records import FrameEvent, FrameRecord, LoopRecord, Reason
from gtslam.se2 import transform_points

__all__ = ["REASON_COLOURS", "TIMELINE", "Scene", "blueprint"]

#: The timeline every frame is logged on (the frame's global id).
TIMELINE = "frame"
#: RGB colour of a loop candidate by the reason of its verdict: accepted green, a link between
#: parts blue, the gates' rejections warm, the checks' rejections purple.
REASON_COLOURS: Mapping[Reason, tuple[int, int, int]] = {
    "accepted": (46, 204, 64),
    "link": (0, 116, 217),
    "slip": (127, 219, 255),
    "no-overlap": (170, 170, 170),
    "few-matches": (255, 220, 0),
    "estimation-failed": (255, 133, 27),
    "covariance": (255, 65, 54),
    "support": (177, 13, 201),
    "ambiguous": (240, 18, 190),
    "motion": (133, 20, 75),
    "photometric": (255, 150, 200),
}
#: The same, packed as rerun's ``0xRRGGBBAA``.
PACKED_COLOURS: Mapping[Reason, int] = {
    reason: (r << 24) | (g << 16) | (b << 8) | 0xFF for reason, (r, g, b) in REASON_COLOURS.items()
}
#: Colours of the trajectories: estimates by session (cycled), ground truth gray.
SESSION_COLOURS = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189))
TRUTH_COLOUR = (150, 150, 150)
KEYPOINT_COLOUR, INLIER_COLOUR = (255, 220, 0), (46, 204, 64)
#: Every session's estimates are drawn again after at least this many frames.
ESTIMATE_FRAMES = 25
#: ... or this share of the frames logged so far, whichever is more.
ESTIMATE_SHARE = 0.02


def blueprint(playback_speed: float | None = None) -> Any:
    """The viewer's layout: the camera image, the odometry fit's and the texture signal's
    series, the events, the map (latest state) and the loop history (every candidate up to
    the time cursor, over the robot's trail); ``playback_speed`` multiplies the playback's
    speed (a recording opened in the viewer plays from its first frame)."""
    import rerun as rr
    import rerun.blueprint as rrb

    history = rrb.VisibleTimeRange(
        TIMELINE,
        start=rrb.TimeRangeBoundary.infinite(),
        end=rrb.TimeRangeBoundary.cursor_relative(seq=0),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="camera", name="camera"),
                rrb.TimeSeriesView(origin="odometry", name="odometry fit"),
                rrb.TimeSeriesView(
                    origin="/", contents=["/signal/**", "/fragments/**"], name="signal, fragments"
                ),
                rrb.TextLogView(origin="events", name="events"),
                row_shares=[3, 2, 2, 2],
            ),
            rrb.Vertical(
                rrb.Spatial2DView(origin="world", name="map"),
                rrb.Spatial2DView(
                    origin="world",
                    contents=["/world/robot", "/world/loops"],
                    name="loop history",
                    time_ranges=history,
                    overrides={"world/loops": rr.LineStrips2D.from_fields(show_labels=False)},
                ),
                row_shares=[3, 2],
            ),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE, playback_speed=playback_speed),
        collapse_panels=True,
    )


class _Batch:
    """The rows of the per-frame entities not yet sent, sent together as columns
    (``send_columns``: one call per entity for many frames, a fraction of a ``log`` each)."""

    def __init__(self) -> None:
        #: Frames buffered.
        self.frames = 0
        self.scalars: dict[str, tuple[list[int], list[float]]] = {}
        #: Per entity: frames and, per frame, its points ``(k, 2)``.
        self.points: dict[str, tuple[list[int], list[NDArray[np.float64]]]] = {}
        #: Per entity: frames and, per frame, its strips ``(k, P, 2)`` (P the same for all),
        #: their packed colours ``(k,)`` and labels.
        self.strips: dict[
            str, tuple[list[int], list[NDArray[np.float64]], list[NDArray[np.uint32]], list[str]]
        ] = {}
        self.images: tuple[list[int], list[bytes]] = ([], [])
        self.texts: tuple[list[int], list[str], list[str]] = ([], [], [])

    def scalar(self, entity: str, frame: int, value: float) -> None:
        frames, values = self.scalars.setdefault(entity, ([], []))
        frames.append(frame)
        values.append(float(value))

    def point_set(self, entity: str, frame: int, points: NDArray[np.float64]) -> None:
        frames, values = self.points.setdefault(entity, ([], []))
        frames.append(frame)
        values.append(points)

    def strip_set(
        self,
        entity: str,
        frame: int,
        strips: NDArray[np.float64],
        colours: NDArray[np.uint32] | None = None,
        labels: list[str] | None = None,
    ) -> None:
        frames, all_strips, all_colours, all_labels = self.strips.setdefault(
            entity, ([], [], [], [])
        )
        frames.append(frame)
        all_strips.append(strips)
        if colours is not None:
            all_colours.append(colours)
            all_labels.extend(labels or [])

    def send(self, stream: Any) -> None:
        """Send every buffered row."""
        import rerun as rr

        def index(frames: list[int]) -> list[Any]:
            return [rr.TimeColumn(TIMELINE, sequence=frames)]

        for entity, (frames, values) in self.scalars.items():
            columns = rr.Scalars.columns(scalars=np.asarray(values))
            stream.send_columns(entity, indexes=index(frames), columns=columns)
        for entity, (frames, sets) in self.points.items():
            positions = rr.Points2D.columns(positions=np.concatenate(sets))
            columns = positions.partition([len(p) for p in sets])
            stream.send_columns(entity, indexes=index(frames), columns=columns)
        for entity, (frames, rows, colours, labels) in self.strips.items():
            fields: dict[str, Any] = {"strips": np.concatenate(rows)}
            if colours:
                fields["colors"] = np.concatenate(colours)
                fields["labels"] = labels
            columns = rr.LineStrips2D.columns(**fields).partition([len(row) for row in rows])
            stream.send_columns(entity, indexes=index(frames), columns=columns)
        if self.images[0]:
            frames, blobs = self.images
            columns = rr.EncodedImage.columns(blob=blobs, media_type=["image/jpeg"] * len(blobs))
            stream.send_columns("camera/image", indexes=index(frames), columns=columns)
        if self.texts[0]:
            frames, texts, levels = self.texts
            columns = rr.TextLog.columns(text=texts, level=levels)
            stream.send_columns("events", indexes=index(frames), columns=columns)


class Scene:
    """Logs frames of one map into the rerun recording ``stream``.

    ``camera`` is the map's; ``truth`` holds ground-truth poses ``(N, 3)`` by the frames'
    source session (``FrameRecord.source``, else their session), indexed by source frame
    index; ``image_scale`` the scale of the logged images and ``jpeg_quality`` their
    compression.

    The per-frame entities are buffered and sent together once ``batch_frames`` frames are
    buffered or ``batch_seconds`` have passed since the last send, whichever comes first
    (what the viewer shows lags the map by that much at most). Every session's estimates
    are drawn again once :data:`ESTIMATE_SHARE` of the frames so far, and at least
    :data:`ESTIMATE_FRAMES`, came since they last were, and at :meth:`flush`: a map of ``n``
    frames costs ``O(n)`` per redraw and about ``log(n) / ESTIMATE_SHARE`` redraws in all.
    Call :meth:`flush` at the end.
    """

    def __init__(
        self,
        stream: Any,
        camera: Camera,
        truth: Mapping[int, NDArray[np.float64]] | None = None,
        image_scale: float = 0.25,
        jpeg_quality: int = 80,
        batch_frames: int = 25,
        batch_seconds: float = 1.0,
    ) -> None:
        if not 0 < image_scale <= 1:
            raise ValueError(f"image_scale must be in (0, 1], got {image_scale}")
        if not 1 <= jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be in [1, 100], got {jpeg_quality}")
        if batch_frames < 1:
            raise ValueError(f"batch_frames must be at least 1, got {batch_frames}")
        if not (math.isfinite(batch_seconds) and batch_seconds >= 0):
            raise ValueError(f"batch_seconds must be a number >= 0, got {batch_seconds}")
        self.stream = stream
        outline = camera.footprint()
        self._footprint = np.vstack([outline, outline[:1]])
        self._truth = dict(truth or {})
        self._scale = image_scale
        self._jpeg = [int(cv2.IMWRITE_JPEG_QUALITY), int(jpeg_quality)]
        self._batch_frames, self._batch_seconds = batch_frames, batch_seconds
        self._batch = _Batch()
        self._sent = perf_counter()
        self._floating: tuple[int, ...] = ()
        #: Each logged frame's session and row in it, and its (x, y) when it was inserted.
        self._rows: dict[int, tuple[int, int]] = {}
        self._inserted: dict[int, NDArray[np.float64]] = {}
        #: The estimates drawn last (the loops' ends are drawn where these put them).
        self._drawn: Mapping[int, NDArray[np.float64]] = {}
        #: The first frame logged of each fragment (whether it attached, once it stops floating).
        self._first: dict[int, int] = {}
        self._sessions: set[int] = set()
        self._poses: Callable[[], dict[int, NDArray[np.float64]]] | None = None
        self._frames = self._drawn_at = 0
        self._last = -1
        self._styles()

    def _styles(self) -> None:
        """The entities' colours and sizes, logged once (static): the frames send geometry."""
        import rerun as rr

        styles = {
            "camera/image/keypoints": rr.Points2D.from_fields(
                radii=rr.Radius.ui_points(1.5), colors=KEYPOINT_COLOUR
            ),
            "camera/image/inliers": rr.Points2D.from_fields(
                radii=rr.Radius.ui_points(2.5), colors=INLIER_COLOUR
            ),
            "world/robot": rr.Points2D.from_fields(radii=rr.Radius.ui_points(4.0)),
            "world/loops": rr.LineStrips2D.from_fields(radii=rr.Radius.ui_points(1.0)),
        }
        for entity, style in styles.items():
            self.stream.log(entity, style, static=True)

    @property
    def frames(self) -> int:
        """How many frames were logged."""
        return self._frames

    def log(self, event: FrameEvent) -> None:
        """Log one inserted frame."""
        batch, record = self._batch, event.record
        frame = record.frame
        self._rows[frame] = (record.session, record.index)
        self._poses, self._last = event.poses, frame
        if record.session not in self._sessions:
            self._new_session(record)
        self._image(event)
        if all(math.isfinite(v) for v in event.pose):
            where = np.array(event.pose)
            self._inserted[frame] = where[:2]
            batch.point_set("world/robot", frame, _flip(where[None, :2]))
            outline = _flip(transform_points(where, self._footprint))
            batch.strip_set("world/footprint", frame, outline[None])
        batch.strip_set("world/loops", frame, *self._loops(event.loops))
        if math.isfinite(record.kld):
            batch.scalar("signal/kld", frame, record.kld)
        scales = [loop.cov_scale for loop in event.loops if loop.cov is not None]
        if scales:  # the texture signal's covariance scale of the frame's loops (KLD, JIH)
            batch.scalar("signal/cov_scale", frame, max(scales))
        if record.inliers >= 0:
            batch.scalar("odometry/inliers", frame, record.inliers)
            batch.scalar("odometry/matches", frame, record.matches)
        batch.scalar("fragments/floating", frame, len(event.floating))
        poses = functools.cache(event.poses)  # computed at most once for this frame
        self._events(event, poses)
        self._frames += 1
        batch.frames += 1
        due = max(ESTIMATE_FRAMES, math.ceil(ESTIMATE_SHARE * self._frames))
        if self._frames - self._drawn_at >= due:
            self._estimates(frame, poses())
        if batch.frames >= self._batch_frames or perf_counter() - self._sent >= self._batch_seconds:
            self._send()

    def flush(self) -> None:
        """Send every frame logged so far, and every session's estimates now."""
        if self._poses is not None and self._drawn_at < self._frames:
            self._estimates(self._last, self._poses())
        self._send()

    def _send(self) -> None:
        self._batch.send(self.stream)
        self._batch = _Batch()
        self._sent = perf_counter()

    def final(self, frame: int, poses: Mapping[int, NDArray[np.float64]]) -> None:
        """Log every session's final estimates ``poses`` at ``frame`` (one step after the
        last frame of a replayed map)."""
        import rerun as rr

        self.flush()
        self._estimates(frame, poses)
        self.stream.log("events", rr.TextLog(f"the map's final estimates ({len(poses)} sessions)"))

    def _estimates(self, frame: int, poses: Mapping[int, NDArray[np.float64]]) -> None:
        """Draw every session's estimates ``poses`` at ``frame``; the loops' ends follow."""
        self.stream.set_time(TIMELINE, sequence=frame)
        for session, estimate in poses.items():
            self.stream.log(f"world/s{session}/estimate", _strips(estimate, _colour(session)))
        self._drawn, self._drawn_at = poses, self._frames

    def _where(self, frame: int) -> NDArray[np.float64] | None:
        """Where ``frame`` is drawn: its estimate drawn last, else where it was inserted
        (``None`` when it is not on the map)."""
        drawn = _estimate(self._drawn, self._rows, frame)
        return drawn if drawn is not None else self._inserted.get(frame)

    def _new_session(self, record: FrameRecord) -> None:
        """A session's first frame: its ground truth drawn whole (when known)."""
        self._sessions.add(record.session)
        session = record.source[0] if record.source is not None else record.session
        truth = self._truth.get(session)
        if truth is not None:
            self.stream.set_time(TIMELINE, sequence=record.frame)
            self.stream.log(f"world/s{record.session}/truth", _strips(truth, TRUTH_COLOUR, 1.0))

    def _image(self, event: FrameEvent) -> None:
        batch, scale, frame = self._batch, self._scale, event.record.frame
        if event.image is not None:
            image = np.asarray(event.image)
            if scale != 1:  # nearest: a tenth of INTER_AREA's time; at ¼ it looks the same
                height, width = image.shape[:2]
                size = (max(1, round(width * scale)), max(1, round(height * scale)))
                image = np.asarray(cv2.resize(image, size, interpolation=cv2.INTER_NEAREST))
            ok, jpeg = cv2.imencode(".jpg", image, self._jpeg)
            if ok:
                batch.images[0].append(frame)
                batch.images[1].append(jpeg.tobytes())
        keypoints = event.features.keypoints_px * scale
        batch.point_set("camera/image/keypoints", frame, keypoints)
        batch.point_set("camera/image/inliers", frame, keypoints[event.odometry_inliers])

    def _loops(
        self, loops: tuple[LoopRecord, ...]
    ) -> tuple[NDArray[np.float64], NDArray[np.uint32], list[str]]:
        """This frame's loop candidates as lines between where the two frames are drawn,
        coloured (packed) and labelled by reason (a candidate with an end not on the map is
        left out)."""
        strips: list[NDArray[np.float64]] = []
        colours: list[int] = []
        labels: list[str] = []
        for loop in loops:
            ends = [self._where(loop.frame), self._where(loop.cand_frame)]
            if ends[0] is None or ends[1] is None:
                continue
            strips.append(_flip(np.array(ends)))
            colours.append(PACKED_COLOURS[loop.reason])
            labels.append(loop.reason)
        array = np.array(strips, np.float64).reshape(-1, 2, 2)
        return array, np.array(colours, np.uint32), labels

    def _events(
        self, event: FrameEvent, poses: Callable[[], dict[int, NDArray[np.float64]]]
    ) -> None:
        record = event.record
        lines: list[tuple[str, str]] = []
        if record.odometry == "fragment":
            lines.append(
                (
                    "WARN",
                    f"frame {record.frame} (session {record.session}): odometry lost "
                    f"({record.reason}); fragment {event.part} starts",
                )
            )
        elif record.odometry == "wheel":
            lines.append(
                ("INFO", f"frame {record.frame}: joined by the wheels alone ({record.reason})")
            )
        if event.part >= 0:
            self._first.setdefault(event.part, record.frame)
        gone = sorted(set(self._floating) - set(event.floating))
        if gone:
            for fragment in gone:
                first = self._first.get(fragment)
                attached = first is not None and _estimate(poses(), self._rows, first) is not None
                fate = "attached to the map" if attached else "dropped with its session's map"
                lines.append(("INFO", f"fragment {fragment} {fate} at frame {record.frame}"))
        self._floating = event.floating
        for loop in event.loops:
            if loop.accepted or loop.reason == "link":
                lines.append(
                    (
                        "INFO",
                        f"loop {loop.frame} -> {loop.cand_frame} (session "
                        f"{loop.cand_session}): {loop.reason}",
                    )
                )
        frames, texts, levels = self._batch.texts
        for level, text in lines:
            frames.append(record.frame)
            texts.append(text)
            levels.append(level)


def _colour(session: int) -> tuple[int, int, int]:
    return SESSION_COLOURS[session % len(SESSION_COLOURS)]


_FLIP = np.array([1.0, -1.0])


def _flip(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """World (x, y) as drawn: y up."""
    return np.asarray(np.asarray(points, np.float64)[..., :2] * _FLIP, np.float64)


def _strips(poses: NDArray[np.float64], colour: tuple[int, int, int], width: float = 1.5) -> Any:
    """The finite runs of ``poses`` as line strips ``width`` UI points wide (a NaN row breaks
    the line)."""
    import rerun as rr

    finite = np.asarray(np.isfinite(poses).all(axis=1), dtype=bool)
    breaks = np.flatnonzero(np.diff(finite.astype(np.int8)) != 0) + 1
    runs = [run for run in np.split(np.arange(len(poses)), breaks) if run.size and finite[run[0]]]
    return rr.LineStrips2D(
        [_flip(poses[run, :2]) for run in runs], radii=rr.Radius.ui_points(width), colors=colour
    )


def _estimate(
    poses: Mapping[int, NDArray[np.float64]], rows: Mapping[int, tuple[int, int]], frame: int
) -> NDArray[np.float64] | None:
    """The (x, y) estimate of ``frame`` (``None`` when unknown or not on the map)."""
    if frame not in rows:
        return None
    session, row = rows[frame]
    estimate = poses.get(session)
    if estimate is None or row >= len(estimate) or not np.isfinite(estimate[row]).all():
        return None
    return estimate[row, :2]
