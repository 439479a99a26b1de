"""``gtslam view``'s work: a stored map replayed into the live view, frame by frame as it was
built, then its final estimates (docs/method.md §17)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import closing
from functools import partial
from os import PathLike

import numpy as np
from numpy.typing import NDArray

from gtslam.dataset import Dataset
from gtslam.errors import DatasetError, MapError
from gtslam.features import Features
from gtslam.mapstore import MapStore
from gtslam.matching import match_features
from gtslam.records import FrameEvent, StoredFrame
from gtslam.registration import explained
from gtslam.view.scene import Scene

__all__ = ["replay_map", "stored_events"]


def stored_events(store: MapStore, dataset: Dataset | None = None) -> Iterator[FrameEvent]:
    """The :class:`~gtslam.records.FrameEvent` of each frame of ``store``, in order, as the
    live view saw it: its pose and every session's estimates as they stood right after its
    insertion, the odometry inliers found again (its features matched to its step's source
    and explained by the stored step), and its image from ``dataset`` (by the frame's source
    ids) when given.

    Raises
    ------
    DatasetError
        ``dataset`` lacks a frame the map names, or its camera is not the map's.
    """
    if dataset is not None and dataset.camera != store.camera:
        raise DatasetError(f"{dataset.root} was taken with another camera than the map's")
    config = store.config
    threshold = config.estimator.ransac_threshold_m
    features: list[Features] = []
    estimates: dict[int, list[tuple[float, float, float]]] = {}
    floating: set[int] = set()
    for item in store.history():
        if not isinstance(item, StoredFrame):
            estimates[item] = []
            if config.policy.loop_scope == "many":  # a fresh map: its fragments are dropped
                floating.clear()
            continue
        record = item.record
        features.append(item.features)
        estimates[record.session].append(item.pose)
        for op in item.ops:
            if op.kind == "fragment":
                floating.add(op.key_a)
            elif op.kind == "attach":
                floating.discard(op.key_a)
        inliers = np.empty(0, dtype=np.intp)
        if record.step is not None and record.odometry_from >= 0:
            source = features[record.odometry_from]
            matches = match_features(
                source, item.features, config.matcher.ratio, config.matcher.method
            )
            inliers = explained(matches, source, item.features, record.step, threshold)[1]
        # The estimates as they stood: each session's list is only ever appended to, so its
        # length now is enough, and the arrays are made only when the view asks.
        lengths = {session: len(poses) for session, poses in estimates.items()}
        yield FrameEvent(
            record,
            _image(dataset, record.source) if dataset is not None else None,
            item.features,
            inliers,
            item.loops,
            item.pose,
            item.part,
            tuple(sorted(floating)),
            partial(_snapshot, estimates, lengths),
        )


def _snapshot(
    estimates: dict[int, list[tuple[float, float, float]]], lengths: dict[int, int]
) -> dict[int, NDArray[np.float64]]:
    """Each session's first ``lengths[session]`` estimates as an ``(N, 3)`` array."""
    return {
        session: np.array(estimates[session][:count], dtype=np.float64).reshape(-1, 3)
        for session, count in lengths.items()
    }


def _image(dataset: Dataset, source: tuple[int, int] | None) -> NDArray[np.uint8]:
    if source is None:
        raise DatasetError("the map's frames carry no source ids, so no image can be found")
    session, index = source
    try:
        frames = dataset.session(session)
        return frames[index].image()
    except (KeyError, IndexError):
        raise DatasetError(
            f"{dataset.root} has no frame {index} in session {session}, which the map holds"
        ) from None


def replay_map(
    path: str | PathLike[str],
    stream: object,
    dataset: Dataset | None = None,
    progress: bool = True,
) -> int:
    """Replay the map file ``path`` into the rerun recording ``stream``
    (:func:`gtslam.view.recording_stream`): every stored frame (:func:`stored_events`), then,
    one step after the last frame, every session's final estimates (the map reopened). Returns
    the number of frames replayed.

    Raises
    ------
    MapError
        ``path`` is not a readable map file.
    DatasetError
        As :func:`stored_events`.
    """
    from tqdm import tqdm

    from gtslam.evaluation.rundata import ground_truth
    from gtslam.slam import Slam

    truth = None if dataset is None else ground_truth(dataset)
    with closing(MapStore.open(path, readonly=True)) as store:
        scene = Scene(stream, store.camera, truth)
        count = 0
        try:
            events = stored_events(store, dataset)
            for event in tqdm(events, desc="replay", unit="frame", disable=not progress):
                scene.log(event)
                count += 1
        except ValueError as error:
            raise MapError(f"{path}: {error}") from error
    with Slam.open(path, readonly=True) as slam:
        final = slam.poses()
    scene.final(count, final)
    return count
