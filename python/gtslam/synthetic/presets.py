"""Named dataset presets: ``tiny`` for unit tests, ``small`` for end-to-end runs,
``small-printed`` (look-alike printed tape in the last session), ``paper``, the hard
``small-aliased`` / ``tiny-aliased`` (a floor that repeats, and steps of little overlap), and
``small-distorted`` / ``small-fisheye`` / ``tiny-distorted`` (the small and tiny floors through
a wide lens that is not rectified) and ``small-video`` (one pass over the aliased floor at a
video's frame rate)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from gtslam.lens import Distortion
from gtslam.synthetic.changes import PRINTED_TAPES, TAPES, TapeStyle
from gtslam.synthetic.floor import FLOOR_STYLES
from gtslam.synthetic.glare import Ceiling
from gtslam.synthetic.render import Photometry
from gtslam.synthetic.rig import Rig
from gtslam.synthetic.trajectory import PathStyle


@dataclass(frozen=True, slots=True)
class Preset:
    """Everything that defines a synthetic dataset except the seed.

    ``floor_m`` is the floor's ``(width, height)`` and ``texel_m`` its texel size; ``frames``
    the frame count of each session and ``coverage`` the fraction of the floor covered by tape
    in each session; ``floor_style`` one of :data:`~gtslam.synthetic.floor.FLOOR_STYLES`;
    ``ceiling`` the lights glossy tape reflects (``None``: no glare).
    """

    rig: Rig
    floor_m: tuple[float, float]
    texel_m: float
    frames: tuple[int, ...]
    coverage: tuple[float, ...]
    floor_style: str = "carpet"
    path: PathStyle = field(default_factory=PathStyle)
    tape: TapeStyle = field(default_factory=TapeStyle)
    photometry: Photometry = field(default_factory=Photometry)
    ceiling: Ceiling | None = field(default_factory=Ceiling)

    def __post_init__(self) -> None:
        if len(self.frames) != len(self.coverage) or not self.frames:
            raise ValueError("frames and coverage need one entry per session")
        if self.floor_style not in FLOOR_STYLES:
            raise ValueError(
                f"unknown floor style {self.floor_style!r}; choose one of {', '.join(FLOOR_STYLES)}"
            )


#: The paper's camera (docs/method.md §1.1, paper §IV-A): an Intel RealSense D435i, rectified to
#: 1266x711 (about 69° x 42° field of view), 0.72 m above the floor, mounted a little ahead of
#: the robot's origin with a slight tilt. Its ground pixel is about 0.78 mm.
PAPER_RIG = Rig(
    width=1266,
    height=711,
    focal_px=(918.6, 919.9),
    principal_offset_px=(1.3, -1.9),
    height_m=0.72,
    forward_m=0.095,
    left_m=-0.012,
    pitch_deg=1.4,
    roll_deg=0.8,
    yaw_deg=0.6,
)

#: The paper's camera scaled to 320x180 pixels (the same field of view), for fast tests.
TINY_RIG = replace(
    PAPER_RIG, width=320, height=180, focal_px=(232.2, 232.5), principal_offset_px=(0.3, -0.5)
)

#: A wide lens that is not rectified: the paper's camera with strong barrel distortion (k1 = -0.3,
#: k2 = 0.1 keeps it one to one over the whole image) and a little decentring. It sees 35 % more
#: floor than the rectified camera with the same K, whose corners it pulls in by 19 %.
WIDE_LENS = Distortion("pinhole", (-0.3, 0.1, 0.0005, -0.0003))
#: A fisheye (equidistant) lens on the paper's camera: about 45° off axis at the corners.
FISHEYE_LENS = Distortion("fisheye", (0.03, -0.01, 0.002, -0.0005))

#: The aliased presets' driving: steps leave 30-45 % footprint overlap as usual, and about one
#: in sixteen leaves only 17-23 % (the longest step allowed grows to fit it).
ALIASED_PATH = PathStyle(low_overlap=(0.17, 0.23), low_overlap_probability=0.06, max_step_m=0.5)
#: A video's driving: about 6 cm between frames (a robot at 0.6 m/s filmed at 10 fps).
VIDEO_PATH = PathStyle(overlap=(0.8, 0.9), max_step_m=0.12, max_turn_deg=8.0)
#: Their tape: plain tape before the second session, printed tape before the third.
ALIASED_TAPE = TapeStyle(tapes_by_session=(TAPES, TAPES, PRINTED_TAPES))

PRESETS = {
    "tiny": Preset(TINY_RIG, (2.8, 2.4), 0.002, (12, 12, 12), (0.0, 0.4, 0.75)),
    "small": Preset(PAPER_RIG, (3.6, 3.0), 0.0007, (40, 40, 40), (0.0, 0.4, 0.75)),
    # The small preset with printed marking tape laid before the last session: its lettering
    # looks alike wherever it lies, which is where false loop closures come from.
    "small-printed": Preset(
        PAPER_RIG,
        (3.6, 3.0),
        0.0007,
        (40, 40, 40),
        (0.0, 0.4, 0.75),
        tape=TapeStyle(tapes_by_session=(TAPES, TAPES, PRINTED_TAPES)),
    ),
    # The aliased presets: a floor that repeats (quilted stone stamps and printed tiles,
    # gtslam.synthetic.aliased) and a few steps of about 20 % overlap, where consistent but
    # wrong fits are likely. tiny-aliased is for fast tests, small-aliased for the tables.
    "tiny-aliased": Preset(
        TINY_RIG,
        (2.8, 2.4),
        0.002,
        (12, 12),
        (0.0, 0.15),
        floor_style="aliased",
        path=ALIASED_PATH,
        tape=TapeStyle(tapes_by_session=(TAPES, PRINTED_TAPES)),
    ),
    "small-aliased": Preset(
        PAPER_RIG,
        (3.6, 3.0),
        0.0007,
        (50, 50, 50),
        (0.0, 0.15, 0.3),
        floor_style="aliased",
        path=ALIASED_PATH,
        tape=ALIASED_TAPE,
    ),
    # The small and tiny floors through lenses that are not rectified: what a robot's own
    # camera gives before calibration is applied (issue 17).
    "tiny-distorted": Preset(
        replace(TINY_RIG, distortion=WIDE_LENS), (3.2, 2.8), 0.002, (12, 12), (0.0, 0.4)
    ),
    "small-distorted": Preset(
        replace(PAPER_RIG, distortion=WIDE_LENS), (3.6, 3.0), 0.0007, (40, 40, 40), (0.0, 0.4, 0.75)
    ),
    "small-fisheye": Preset(
        replace(PAPER_RIG, distortion=FISHEYE_LENS),
        (3.6, 3.0),
        0.0007,
        (40, 40, 40),
        (0.0, 0.4, 0.75),
    ),
    # One pass over the aliased floor (printed tiles and quilted stone) filmed as a video is:
    # successive frames 80-90 % overlapping, small turns between them (issue 18's single-pass
    # video).
    "small-video": Preset(
        PAPER_RIG,
        (3.6, 3.0),
        0.0007,
        (300,),
        (0.0,),
        floor_style="aliased",
        path=VIDEO_PATH,
    ),
    "paper": Preset(
        PAPER_RIG, (5.04, 4.06), 0.0007, (236, 249, 225, 241, 230), (0.0, 0.2, 0.4, 0.6, 0.8)
    ),
}
#: The preset names, smallest first.
PRESET_NAMES = tuple(PRESETS)
