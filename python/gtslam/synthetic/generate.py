"""Render a synthetic multi-session dataset in the authors' layout."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from os import PathLike

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from gtslam.dataset import Dataset
from gtslam.synthetic.changes import Change, ChangeMask, apply_change, change_mask, plan_changes
from gtslam.synthetic.floor import floor_bounds, make_floor
from gtslam.synthetic.glare import CeilingMap
from gtslam.synthetic.presets import PRESETS, Preset
from gtslam.synthetic.render import Renderer
from gtslam.synthetic.surface import Floor
from gtslam.synthetic.trajectory import plan_sessions
from gtslam.synthetic.wheels import WheelModel, wheel_odometry

Frames = Iterator[tuple[NDArray[np.uint8], tuple[float, float, float]]]


class Scene:
    """A preset realised for a seed: the floor, every session's path and floor changes.

    Every random choice comes from ``numpy.random.SeedSequence(seed)``, spawned into
    independent streams for the floor, the paths, the changes, each frame's sensor noise and
    the dust on the lens, so the same preset and seed give the same bytes. The floor is
    generated on first use. Sessions must be rendered in order (each one's changes are painted
    onto the floor in place).

    ``rectified`` renders through the rectified pinhole camera with the preset's ``K`` (no
    distortion) along the same paths: the same set without distortion, for comparisons. The
    paths keep the lens's whole view on the floor and step by the overlap of the rectified
    camera's (what the features of a rectified image see).
    """

    def __init__(self, preset: Preset, seed: int, rectified: bool = False) -> None:
        self.preset = preset
        lens_camera = preset.rig.camera()
        pinhole = replace(lens_camera, distortion=None)
        self.camera = pinhole if rectified else lens_camera
        streams = np.random.SeedSequence(seed).spawn(6)
        floor_seed, path_seed, change_seed, frame_seed, lens_seed, wheel_seed = streams
        self._wheel_seeds = wheel_seed.spawn(len(preset.frames))
        self._floor_seed = floor_seed
        self._frame_seeds = [
            s.spawn(n)
            for s, n in zip(frame_seed.spawn(len(preset.frames)), preset.frames, strict=True)
        ]
        self.bounds_m = floor_bounds(*preset.floor_m, preset.texel_m)
        sessions = len(preset.frames)
        self.paths = plan_sessions(
            lens_camera,
            self.bounds_m,
            preset.frames,
            [np.random.default_rng(s) for s in path_seed.spawn(sessions)],
            preset.path,
            overlap_camera=pinhole,
        )
        self.changes: list[Change] = plan_changes(
            self.bounds_m,
            preset.coverage,
            [np.random.default_rng(s) for s in change_seed.spawn(sessions)],
            preset.tape,
        )
        ceiling = (
            None
            if preset.ceiling is None
            else CeilingMap(preset.ceiling, lens_camera, self.bounds_m)
        )
        self.renderer = Renderer(
            self.camera,
            preset.texel_m,
            preset.photometry,
            ceiling,
            lens_rng=np.random.default_rng(lens_seed),
        )
        self._floor: Floor | None = None
        self._changed = 0  # sessions whose changes are painted

    def floor(self, session: int) -> Floor:
        """The floor as it is in ``session`` (painting any changes up to it, in place)."""
        if session < self._changed - 1:
            raise RuntimeError(f"session {session} requested after session {self._changed - 1}")
        if self._floor is None:
            self._floor = self._bare_floor()
        while self._changed <= session:
            apply_change(self._floor, self.changes[self._changed])
            self._changed += 1
        return self._floor

    def change_masks(self) -> list[ChangeMask]:
        """Per session, what changed visibly on the floor since the previous session (the
        first: since the bare floor), :class:`~gtslam.synthetic.changes.ChangeMask`. The floor
        is painted again from its seed without rendering, on a copy of its own: the scene's
        floor and the images it renders are not touched."""
        floor = self._bare_floor()
        return [change_mask(floor, change, k) for k, change in enumerate(self.changes)]

    def _bare_floor(self) -> Floor:
        """The floor painted from its seed, before any session's changes."""
        return make_floor(
            *self.preset.floor_m,
            self.preset.texel_m,
            np.random.default_rng(self._floor_seed),
            self.preset.floor_style,
        )

    def wheel_odometry(
        self, session: int, model: WheelModel | None = None
    ) -> tuple[NDArray[np.float64], list[int]]:
        """``session``'s wheel odometry poses ``(N, 3)`` and the frames whose step slipped
        (:func:`~gtslam.synthetic.wheels.wheel_odometry`; its own random stream, so the
        images are the same with and without it)."""
        rng = np.random.default_rng(self._wheel_seeds[session])
        return wheel_odometry(self.paths[session], rng, model or WheelModel())

    def frames(self, session: int, bar: tqdm | None = None) -> Frames:
        """Render ``session``'s images one at a time with their poses ``(x, y, theta)``."""
        floor = self.floor(session)
        for pose_array, seed in zip(self.paths[session], self._frame_seeds[session], strict=True):
            pose = (float(pose_array[0]), float(pose_array[1]), float(pose_array[2]))
            yield self.renderer.render(floor, pose, np.random.default_rng(seed)), pose
            if bar is not None:
                bar.update()


def change_masks(preset: str | Preset = "tiny", seed: int = 0) -> list[ChangeMask]:
    """What changed visibly on the floor of ``preset`` (a name of :data:`PRESETS` or a
    :class:`Preset`) rendered with ``seed`` before each session: :meth:`Scene.change_masks`.
    What changed between sessions ``k < l`` is the union of the masks of sessions
    ``k + 1 .. l``."""
    if isinstance(preset, str):
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
        preset = PRESETS[preset]
    return Scene(preset, seed).change_masks()


def generate_dataset(
    dest: str | PathLike[str],
    preset: str = "small",
    seed: int = 0,
    overwrite: bool = False,
    progress: bool = True,
    floor: str | None = None,
    rectified: bool = False,
    wheel_odometry: bool = False,
) -> Dataset:
    """Render the synthetic multi-session dataset ``preset`` into directory ``dest``.

    Parameters
    ----------
    dest
        The directory to write (the authors' layout, PNG images); see :meth:`Dataset.write`.
    preset
        ``"tiny"`` (320x180 images, 3 sessions of 12 frames: for unit tests), ``"small"``
        (1266x711, 3 sessions of 40 frames), ``"small-printed"`` (``"small"`` with printed
        marking tape, whose lettering looks alike everywhere, laid before the last session),
        ``"tiny-aliased"`` / ``"small-aliased"`` (320x180, 2 x 12 frames / 1266x711, 3 x 50
        frames on a floor that repeats, with a few steps of about 20 % overlap) or
        ``"paper"`` (1266x711, 5 sessions of 225-249 frames on a 5.04 m x 4.06 m floor at
        0.7 mm per texel), see :data:`PRESETS`.
    seed
        Seeds every random choice; the same preset and seed give the same bytes.
    overwrite
        Replace a dataset already in ``dest``.
    progress
        Show a progress bar over frames.
    floor
        Replace the preset's floor style (``"carpet"``, a quilted photo: ``"gravel"``,
        ``"grass"``, or ``"aliased"``; see :func:`~gtslam.synthetic.floor.make_floor`).
    rectified
        Render a preset with a distorted lens (``"small-distorted"``, ``"small-fisheye"``,
        ``"tiny-distorted"``) through the rectified pinhole camera with the same ``K``, along
        the same paths on the same floor: the set without distortion (see :class:`Scene`).
    wheel_odometry
        Also write each session's wheel odometry (``path{K}_odometry.txt``,
        :meth:`Scene.wheel_odometry`: noise, a 1-2 % scale error, occasional slips).

    Returns
    -------
    Dataset
        The written dataset, opened.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    chosen = PRESETS[preset]
    if floor is not None:
        chosen = replace(chosen, floor_style=floor)
    scene = Scene(chosen, seed, rectified)
    with tqdm(
        total=sum(scene.preset.frames), disable=not progress, unit="frame", desc=f"synth {preset}"
    ) as bar:
        count = len(scene.preset.frames)
        sessions = ((k, scene.frames(k, bar)) for k in range(count))
        odometry = {k: scene.wheel_odometry(k)[0] for k in range(count)} if wheel_odometry else None
        return Dataset.write(dest, scene.camera, sessions, overwrite=overwrite, odometry=odometry)
