"""SLAM configuration: frozen dataclasses, one per section, the paper and default profiles, TOML.

:meth:`Config.paper` reproduces the authors' behaviour with the paper's parameters
(docs/method.md §9); :meth:`Config.default` is the same method with the flaws of docs/method.md §8.1
fixed. Every value carries its unit in its name (``_m``, ``_rad``, ``_frames``). A TOML file
(:meth:`Config.from_toml`) holds the top-level keys ``method`` and ``profile`` and one table per
section (``[orb]``, ``[ground]``, ``[matcher]``, ``[estimator]``, ``[loop]``, ``[texture]``,
``[backend]``, ``[session]``, ``[checks]``, ``[vocabulary]``) with any subset of that section's
fields; an optional value (``None`` in Python) is written ``"none"``. Override single values with
:func:`dataclasses.replace`, e.g. ``replace(config, loop=replace(config.loop, window_frames=10))``.

Default-profile choices (each differs from the paper profile; measured on the synthetic
``small`` preset, seed 0, where stated):

* ``ground.projection = "exact"``: ray-plane intersection instead of depth = camera height,
  exact for the tilted camera of the synthetic rig and the real one (docs/method.md §2,
  §8.1 item 10).
* ``estimator``: RANSAC start (5 mm) and Cauchy IRLS with ``sigma_m = 0.005``: the paper's
  identity start and sigma = 1 m follow false matches (docs/method.md §8.1 item 4, issue 2's
  measurement: a 5 mm RANSAC recovered 8 of 8 pairs where Kabsch+IRLS failed on 3).
* ``loop.max_log10_lambda = -3.5``: Σ scales with sigma², so the paper's 1.1 gate at
  sigma = 1 m corresponds to ``1.1 + 2 log10(0.005) = -3.5`` at sigma = 5 mm.
* ``loop.max_candidates = 5``: bounds the verification cost per frame (docs/method.md §8.3); the
  best-scoring candidates are verified first, so true revisits are rarely cut.
* ``loop.loop_kernel = "cauchy"`` (c = 1): a false loop that passes the gates is down-weighted
  instead of corrupting the map (docs/method.md §8.1 item 6; with GTSAM 4.3, Cauchy was the
  best single kernel against gross outliers when measured).
* ``texture.jih_bins = 256``: the paper's prose (the code's 10 bins can only inflate Σ 1-2x).
* ``backend``: iSAM2 (relinearise threshold 0.01, checked every 10 updates on the touched
  cliques only) instead of batch LM after every frame: same optimum, cost flat in map size
  (checking every variable on every update grew from 0.25 to 2.7 ms per update over 10 000
  poses in 20 sessions; every 10th update on the touched cliques stayed at 0.1-0.2 ms).
* ``session.cross_session_odometry = False``: no odometry factor between unrelated images of
  two sessions (docs/method.md §8.1 item 1).
* ``session.live_sessions = 1``, ``session.live_frames = 250`` and ``loop.max_loops = 1``:
  the current session and every session that began within the last 250 frames are optimised,
  older ones are frozen (loops to them become exact priors on the current frame), and
  verification stops at the first accepted loop, so the cost per frame stays flat as the map
  grows (docs/method.md §8.3; measured in ``benches/RESULTS.md``: iSAM2 re-eliminating a floor
  covered by many sessions grew to 117 ms per frame at 1 200 frames). With sessions of 250
  frames or more only the current one is live; a map of up to 250 frames is optimised whole,
  so short sessions are still refined by the next ones (small preset: a first session that
  closes no loop of its own inherited 1.6 mm drift into every later session when frozen at
  once); two live sessions of 500 frames would cost hundreds of ms per frame.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from os import PathLike
from pathlib import Path
from typing import Any, Literal, Self, get_args

from gtslam._deprecation import alias_getattr
from gtslam.errors import ConfigError
from gtslam.features import OrbConfig
from gtslam.methods import METHODS as _METHODS
from gtslam.methods import Method

__all__ = [
    "PRIOR_MODES",
    "PROFILES",
    "BackendConfig",
    "ChecksConfig",
    "Config",
    "EstimatorConfig",
    "GroundConfig",
    "LoopConfig",
    "MatcherConfig",
    "PriorMode",
    "SessionConfig",
    "TextureConfig",
    "VocabularyConfig",
    "WheelConfig",
    "read_toml",
]

Profile = Literal["paper", "default"]
#: The profile names.
PROFILES: tuple[str, ...] = get_args(Profile)
Kernel = Literal["none", "huber", "cauchy", "geman_mcclure"]
#: Which sessions get a prior (docs/method.md §7.1): ``"every"`` session's first frame its
#: ground truth (the paper's protocol), only the ``"first"`` session's, ``"none"``; ``"auto"``
#: is ``"every"`` for sources with ground truth and ``"first"`` otherwise.
PriorMode = Literal["auto", "every", "first", "none"]
PRIOR_MODES: tuple[str, ...] = get_args(PriorMode)


def _fail(where: str, message: str, value: object) -> ConfigError:
    return ConfigError(f"{where} {message}, got {value!r}")


def _number(where: str, value: object, low: float | None = None, strict: bool = True) -> None:
    """``value`` must be a finite real (> low if strict, else >= low)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _fail(where, "must be a number", value)
    if not math.isfinite(value):
        raise _fail(where, "must be finite", value)
    if low is not None and (value <= low if strict else value < low):
        raise _fail(where, f"must be {'>' if strict else '>='} {low}", value)


def _integer(where: str, value: object, low: int, high: int | None = None, why: str = "") -> None:
    """``value`` must be an integer >= ``low`` (and <= ``high``, for the reason ``why``)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise _fail(where, "must be an integer", value)
    if value < low:
        raise _fail(where, f"must be >= {low}", value)
    if high is not None and value > high:
        raise _fail(where, f"must be <= {high} ({why})", value)


#: Why the counts that drive work per frame are bounded.
_PER_FRAME = "the work of every frame grows with it"


def _choice(where: str, value: object, choices: tuple[Any, ...]) -> None:
    if value not in choices:
        raise _fail(where, f"must be one of {', '.join(map(str, choices))}", value)


def _sigmas(where: str, value: object) -> None:
    """``value`` must be three positive numbers (x [m], y [m], theta [rad])."""
    if not isinstance(value, tuple) or len(value) != 3:
        raise _fail(where, "must be three numbers", value)
    for sigma in value:
        _number(where, sigma, 0.0)


def _flag(where: str, value: object) -> None:
    if not isinstance(value, bool):
        raise _fail(where, "must be true or false", value)


@dataclass(frozen=True, slots=True)
class GroundConfig:
    """Projection of keypoints to the floor: ``"exact"`` ray-plane intersection or the
    authors' ``"paper"`` depth = camera-height approximation (docs/method.md §2); and, for a
    camera with lens distortion, whether the gray image is rectified before ORB (``undistort
    = "image"``) or ORB's keypoints are undistorted (``"keypoints"``: cheaper, less accurate;
    :mod:`gtslam.rectify`)."""

    projection: Literal["exact", "paper"] = "exact"
    undistort: Literal["image", "keypoints"] = "image"

    def __post_init__(self) -> None:
        _choice("ground.projection", self.projection, ("exact", "paper"))
        _choice("ground.undistort", self.undistort, ("image", "keypoints"))


@dataclass(frozen=True, slots=True)
class MatcherConfig:
    """Descriptor matching (docs/method.md §3): Lowe ratio (``d1 < ratio * d2``) and the matcher.

    With ``guided`` (and the checks on, docs/method.md §15) a fit first matches only near a
    prediction: a motion prior whose spread at the motion gate is at most
    ``guided_prior_radius_m``, else the clear fit of ``guided_sample`` of the query's features
    matched exhaustively. Train points predicted within ``guided_radius_m`` (or the prior's
    spread) of a query point are its candidates, at most ``guided_max_distance`` bits away
    (after a sample, at most as far as the sample's farthest exhaustive match). A
    loop candidate within ``guided_neighbours`` frames of the previous frame's accepted loop is
    guided by the graph's poses instead (0: never). A guided fit that fails a check is matched
    exhaustively again.
    """

    ratio: float = 0.5
    method: Literal["bruteforce", "flann"] = "bruteforce"
    guided: bool = True
    guided_radius_m: float = 0.01
    guided_prior_radius_m: float = 0.05
    guided_sample: int = 200
    guided_max_distance: int = 64
    guided_neighbours: int = 5

    def __post_init__(self) -> None:
        _number("matcher.ratio", self.ratio, 0.0, strict=False)
        if self.ratio > 1.0:
            raise _fail("matcher.ratio", "must be <= 1", self.ratio)
        _choice("matcher.method", self.method, ("bruteforce", "flann"))
        _flag("matcher.guided", self.guided)
        _number("matcher.guided_radius_m", self.guided_radius_m, 0.0)
        _number("matcher.guided_prior_radius_m", self.guided_prior_radius_m, 0.0, strict=False)
        _integer("matcher.guided_sample", self.guided_sample, 2, 2**31 - 1, "a feature count")
        _integer("matcher.guided_max_distance", self.guided_max_distance, 0, 256, "bits")
        _integer("matcher.guided_neighbours", self.guided_neighbours, 0, 2**31 - 1, "frames")


@dataclass(frozen=True, slots=True)
class EstimatorConfig:
    """Robust SE(2) estimation (docs/method.md §4; :func:`gtslam.estimate_transform`).

    ``loss`` and its constant ``c``, the isotropic point noise ``sigma_m`` [m], the IRLS
    start ``init``, the RANSAC inlier threshold ``ransac_threshold_m`` [m] and the IRLS
    iteration cap ``max_iterations``.
    """

    loss: Literal["huber", "cauchy", "geman_mcclure", "none"] = "cauchy"
    c: float = 1.0
    sigma_m: float = 0.005
    init: Literal["ransac", "kabsch", "identity"] = "ransac"
    ransac_threshold_m: float = 0.005
    max_iterations: int = 100

    def __post_init__(self) -> None:
        _choice("estimator.loss", self.loss, ("huber", "cauchy", "geman_mcclure", "none"))
        _number("estimator.c", self.c, 0.0)
        _number("estimator.sigma_m", self.sigma_m, 0.0)
        _choice("estimator.init", self.init, ("ransac", "kabsch", "identity"))
        _number("estimator.ransac_threshold_m", self.ransac_threshold_m, 0.0)
        _integer("estimator.max_iterations", self.max_iterations, 1, 10_000, _PER_FRAME)


@dataclass(frozen=True, slots=True)
class LoopConfig:
    """Loop-closure candidates and gates (docs/method.md §6.1).

    A candidate must be at least ``window_frames`` frames older (global index), score at least
    ``bow_min_score`` in the bag-of-words database, give at least ``min_matches`` matches and
    an estimate whose (scaled) covariance has ``log10(λmax) <= max_log10_lambda``. At most
    ``max_candidates`` candidates are verified per frame (``None``: all, as the authors do),
    and verification stops once ``max_loops`` of them were accepted (``None``: never).
    ``loop_kernel`` with constant ``loop_kernel_c`` wraps loop factors (``"none"``: Gaussian).
    """

    window_frames: int = 30
    bow_min_score: float = 0.1
    min_matches: int = 4
    max_log10_lambda: float = -3.5
    max_candidates: int | None = 5
    max_loops: int | None = 1
    loop_kernel: Kernel = "cauchy"
    loop_kernel_c: float = 1.0

    def __post_init__(self) -> None:
        _integer("loop.window_frames", self.window_frames, 1, 2**31 - 1, "a frame count")
        _number("loop.bow_min_score", self.bow_min_score, 0.0, strict=False)
        _integer("loop.min_matches", self.min_matches, 2, 2**31 - 1, "a match count")
        _number("loop.max_log10_lambda", self.max_log10_lambda)
        for name in ("max_candidates", "max_loops"):
            if getattr(self, name) is not None:
                _integer(
                    f"loop.{name}", getattr(self, name), 1, 100_000, f'{_PER_FRAME}; "none": all'
                )
        _choice("loop.loop_kernel", self.loop_kernel, ("none", "huber", "cauchy", "geman_mcclure"))
        _number("loop.loop_kernel_c", self.loop_kernel_c, 0.0)


@dataclass(frozen=True, slots=True)
class TextureConfig:
    """Texture scores: the KLD epsilon ``kld_eps`` and whether empty bins are skipped
    (``kld_skip_empty``, the authors' code), and the JIH bins per axis ``jih_bins``."""

    kld_eps: float = 1e-20
    kld_skip_empty: bool = True
    jih_bins: int = 256

    def __post_init__(self) -> None:
        _number("texture.kld_eps", self.kld_eps, 0.0)
        _flag("texture.kld_skip_empty", self.kld_skip_empty)
        _integer("texture.jih_bins", self.jih_bins, 1)
        if self.jih_bins != 10 and 256 % self.jih_bins:
            raise _fail("texture.jih_bins", "must divide 256 or be 10", self.jih_bins)


@dataclass(frozen=True, slots=True)
class BackendConfig:
    """The pose-graph optimiser (:mod:`gtslam.graph`).

    ``solver``: ``"isam2"`` (incremental) or ``"batch"`` (Levenberg-Marquardt over the whole
    graph after every frame, warm-started; the authors'). iSAM2: relinearisation threshold and
    skip, whether only the cliques an update touches are checked for relinearisation (GTSAM's
    ``enablePartialRelinearizationCheck``; checking every variable costs time in proportion to
    the map), and ``isam2_extra_updates`` empty updates after each update that adds loops.
    LM: iteration cap, relative and absolute error tolerances and initial lambda (GTSAM's
    defaults in the paper profile).

    Healing (docs/method.md §10.3): with ``heal`` on, a loop factor whose Mahalanobis distance
    at the estimate just after it was added exceeds ``heal_max_mahalanobis`` contradicts the
    map; after ``heal_after`` contradicting loops (one: a loop contradicts rarely, measured
    in docs/method.md §10.3) the whole graph is solved again with
    graduated non-convexity (truncated least squares, the same bound on each factor; priors
    are known inliers) and every factor it rejects stays in the graph with its standard
    deviations multiplied by ``heal_demotion`` (so no part of the map comes loose).
    """

    solver: Literal["isam2", "batch"] = "isam2"
    isam2_relinearize_threshold: float = 0.01
    isam2_relinearize_skip: int = 10
    isam2_partial_relinearization_check: bool = True
    isam2_extra_updates: int = 1
    lm_max_iterations: int = 100
    lm_relative_error_tol: float = 1e-5
    lm_absolute_error_tol: float = 1e-5
    lm_lambda_initial: float = 1e-5
    heal: bool = True
    heal_max_mahalanobis: float = 10.0
    heal_after: int = 1
    heal_demotion: float = 1000.0

    def __post_init__(self) -> None:
        _choice("backend.solver", self.solver, ("isam2", "batch"))
        _flag("backend.heal", self.heal)
        _number("backend.heal_max_mahalanobis", self.heal_max_mahalanobis, 0.0)
        _integer("backend.heal_after", self.heal_after, 1, 1000)
        _number("backend.heal_demotion", self.heal_demotion, 1.0, strict=False)
        _number("backend.isam2_relinearize_threshold", self.isam2_relinearize_threshold, 0.0)
        _integer(
            "backend.isam2_relinearize_skip",
            self.isam2_relinearize_skip,
            1,
            2**31 - 1,
            "GTSAM stores it as a 32-bit integer",
        )
        _flag(
            "backend.isam2_partial_relinearization_check",
            self.isam2_partial_relinearization_check,
        )
        _integer("backend.isam2_extra_updates", self.isam2_extra_updates, 0, 100, _PER_FRAME)
        _integer("backend.lm_max_iterations", self.lm_max_iterations, 1, 10_000, _PER_FRAME)
        _number("backend.lm_relative_error_tol", self.lm_relative_error_tol, 0.0)
        _number("backend.lm_absolute_error_tol", self.lm_absolute_error_tol, 0.0)
        _number("backend.lm_lambda_initial", self.lm_lambda_initial, 0.0)


@dataclass(frozen=True, slots=True)
class SessionConfig:
    """Session handling (docs/method.md §6.1, §8.1).

    ``prior_variance`` of the isotropic prior on a frame given a pose (m² and rad²);
    ``weak_prior_sigmas`` (x [m], y [m], theta [rad]) of the prior that anchors a session whose
    first frame has no pose at the origin until a loop ties it to the map;
    ``odometry_fallback_variance`` of the isotropic covariance used when odometry fails
    (the previous transform is reused); ``cross_session_odometry``: add the authors' odometry
    factor from the last frame of the previous session to the first of the next;
    ``live_sessions``: how many of the most recent sessions (the current one included) are
    optimised jointly (``None``: all). Older sessions keep their poses, and a loop closure to
    one anchors the current frame (an exact prior, :func:`gtslam.graph.anchor`) instead of
    linking two variables, so that the back end's cost per frame does not grow with the map.
    ``live_frames``: an older session also stays live while it and the sessions after it hold
    at most this many frames (``None``: no such allowance), so a small map is optimised whole
    and a session is refined by the next ones until the map outgrows the allowance. Loops
    closed to a session while it was live stay in the graph after it freezes, so it can still
    move a little with the session they link it to; the anchors of later loops to it take its
    estimate at that time as fixed (an approximation only in this hand-over).
    ``priors``: which sessions' first frames the session driver gives a prior
    (:data:`PriorMode`; a run records the mode it used).
    """

    prior_variance: float = 1e-5
    weak_prior_sigmas: tuple[float, float, float] = (100.0, 100.0, math.pi)
    odometry_fallback_variance: float = 50.0
    cross_session_odometry: bool = False
    live_sessions: int | None = 1
    live_frames: int | None = 250
    priors: PriorMode = "auto"

    def __post_init__(self) -> None:
        _choice("session.priors", self.priors, PRIOR_MODES)
        _number("session.prior_variance", self.prior_variance, 0.0)
        _sigmas("session.weak_prior_sigmas", self.weak_prior_sigmas)
        _number("session.odometry_fallback_variance", self.odometry_fallback_variance, 0.0)
        _flag("session.cross_session_odometry", self.cross_session_odometry)
        if self.live_sessions is not None:
            _integer("session.live_sessions", self.live_sessions, 1)
        if self.live_frames is not None:
            _integer("session.live_frames", self.live_frames, 0)


@dataclass(frozen=True, slots=True)
class ChecksConfig:
    """The checks every fit must pass before it becomes a factor, and the fragments a session
    breaks into when none passes (docs/method.md §10). ``enabled = False`` (the paper profile)
    is the authors' behaviour: every fit with a positive-definite covariance is used, a failed
    odometry step reuses the previous one (``session.odometry_fallback_variance``) and a session
    without a pose is held by ``session.weak_prior_sigmas``.

    A fit is usable when it has at least ``min_inliers`` inliers and ``min_inlier_fraction`` of
    the matches (*support*); an odometry step lies within ``max_motion_mahalanobis`` of the
    constant-velocity prediction from the last verified step, whose standard deviations per step
    are ``motion_sigmas`` (x [m], y [m], theta [rad]) (*motion*); its runner-up, the best RANSAC
    hypothesis distinct from it (searched in ``runner_up_search`` of the RANSAC samples), has at
    most ``max_runner_up_ratio`` of its inliers, unless the images agree at ``strict_min_ncc``
    (*ambiguous*); and the two images warped into their shared footprint correlate (zero-mean
    NCC of the thumbnails, shading removed at ``ncc_detail_px`` thumbnail pixels:
    :func:`gtslam.photometric.photometric_agreement`) at least ``min_ncc``, and at least
    ``ambiguous_min_ncc`` when the runner-up has ``ambiguous_runner_up_ratio`` of the inliers or
    more, or ``strict_min_ncc`` for an odometry step over a frame that could not be verified
    (*photometric*: such steps see little overlap, where a floor that repeats fits wrongly most
    often); a fit without a distinct runner-up that explains ``clear_inlier_fraction`` of the
    matches (above 1: none) needs no photometric check. When a fit fails a check other than
    support, the next motion is fitted to the matches it leaves unexplained, up to
    ``hypotheses`` fits; a later one must agree photometrically as an ambiguous fit must. When
    the ratio test leaves an odometry step too few matches or too little support, the frames are
    matched again at ``loose_ratio`` (at most ``matcher.ratio``: never), and those fits too must
    agree as an ambiguous fit must. A fragment attaches to the map (or to an older fragment)
    once ``attach_loops`` verified loops agree on where it lies, within ``attach_tolerance_m``
    and ``attach_tolerance_rad``. :meth:`gtslam.Slam.localize` answers a global call once
    ``localize_fits`` verified fits to distinct map frames agree within the same tolerances;
    when they do not and ``localize_second_look`` is on, the image's features are found again
    spread over the image (:func:`gtslam.features.spread_keypoints`) and searched once more,
    one agreeing fit more needed.
    """

    enabled: bool = True
    min_inliers: int = 6
    min_inlier_fraction: float = 0.1
    runner_up_search: float = 0.25
    max_runner_up_ratio: float = 0.95
    ncc_detail_px: float = 2.0
    min_ncc: float = 0.55
    ambiguous_runner_up_ratio: float = 0.3
    ambiguous_min_ncc: float = 0.75
    strict_min_ncc: float = 0.85
    motion_sigmas: tuple[float, float, float] = (0.2, 0.2, 0.6)
    max_motion_mahalanobis: float = 3.0
    hypotheses: int = 3
    clear_inlier_fraction: float = 0.9
    loose_ratio: float = 0.8
    attach_loops: int = 3
    attach_tolerance_m: float = 0.02
    attach_tolerance_rad: float = 0.02
    localize_fits: int = 3
    localize_second_look: bool = True

    def __post_init__(self) -> None:
        _flag("checks.enabled", self.enabled)
        _integer("checks.min_inliers", self.min_inliers, 2, 2**31 - 1, "an inlier count")
        for name in (
            "min_inlier_fraction",
            "runner_up_search",
            "max_runner_up_ratio",
            "ambiguous_runner_up_ratio",
        ):
            _number(f"checks.{name}", getattr(self, name), 0.0, strict=False)
        if self.runner_up_search > 1.0 or self.min_inlier_fraction > 1.0:
            raise _fail(
                "checks.runner_up_search and checks.min_inlier_fraction",
                "must be <= 1",
                (self.runner_up_search, self.min_inlier_fraction),
            )
        _number("checks.ncc_detail_px", self.ncc_detail_px, 0.0, strict=False)
        for name in ("min_ncc", "ambiguous_min_ncc", "strict_min_ncc"):
            _number(f"checks.{name}", getattr(self, name), -1.0, strict=False)
        _sigmas("checks.motion_sigmas", self.motion_sigmas)
        _number("checks.max_motion_mahalanobis", self.max_motion_mahalanobis, 0.0)
        _integer("checks.hypotheses", self.hypotheses, 1, 100, _PER_FRAME)
        _number("checks.clear_inlier_fraction", self.clear_inlier_fraction, 0.0, strict=False)
        _number("checks.loose_ratio", self.loose_ratio, 0.0, strict=False)
        if self.loose_ratio > 1.0:
            raise _fail("checks.loose_ratio", "must be <= 1", self.loose_ratio)
        _integer("checks.attach_loops", self.attach_loops, 1, 1000, "a loop count")
        _integer("checks.localize_fits", self.localize_fits, 1, 1000, "a fit count")
        _flag("checks.localize_second_look", self.localize_second_look)
        _number("checks.attach_tolerance_m", self.attach_tolerance_m, 0.0)
        _number("checks.attach_tolerance_rad", self.attach_tolerance_rad, 0.0)


@dataclass(frozen=True, slots=True)
class WheelConfig:
    """Wheel odometry (docs/method.md §13): the robot's motion since the previous frame, from
    its wheel encoders, given with a frame (:meth:`gtslam.Slam.insert_frame`'s
    ``wheel_odometry``, a dataset's ``path{K}_odometry.txt``, a bag's ``nav_msgs/Odometry``).

    With ``enabled`` (the default profile; the paper profile ignores it: the authors had none)
    and the checks on, a step enters the graph as a between factor with standard deviations
    ``sigma_m + sigma_per_m * distance`` (x and y [m]) and ``sigma_rad + sigma_per_rad *
    |turn|`` (theta [rad]) unless the caller gives its own, under a Cauchy kernel of constant
    ``kernel_c`` (wheels slip: a verified loop that disagrees outweighs the step). The steps
    since the last verified frame are the motion prior of the odometry check (the same gate,
    their own covariance, its standard deviations at least ``gate_floor_m`` and
    ``gate_floor_rad``: a visual fit is more precise than wheels, and the gate is there to
    catch fits that are wrong by far). A visual step that disagrees with the wheels is
    accepted only when it agrees with the constant-velocity prediction and the images agree as
    over a skipped frame (the wheels slipped: their step is left out); a frame that vision
    cannot register joins its session by the wheels alone instead of starting a fragment. With
    ``calibrate`` the wheels' distance and turn scales are measured against the verified visual
    steps and corrected (:class:`gtslam.wheels.WheelCalibration`).
    """

    enabled: bool = True
    sigma_m: float = 0.003
    sigma_per_m: float = 0.03
    sigma_rad: float = 0.01
    sigma_per_rad: float = 0.05
    gate_floor_m: float = 0.01
    gate_floor_rad: float = 0.02
    calibrate: bool = True
    kernel_c: float = 3.0

    def __post_init__(self) -> None:
        _flag("wheel.enabled", self.enabled)
        _flag("wheel.calibrate", self.calibrate)
        _number("wheel.kernel_c", self.kernel_c, 0.0)
        _number("wheel.gate_floor_m", self.gate_floor_m, 0.0, strict=False)
        _number("wheel.gate_floor_rad", self.gate_floor_rad, 0.0, strict=False)
        _number("wheel.sigma_m", self.sigma_m, 0.0)
        _number("wheel.sigma_rad", self.sigma_rad, 0.0)
        _number("wheel.sigma_per_m", self.sigma_per_m, 0.0, strict=False)
        _number("wheel.sigma_per_rad", self.sigma_per_rad, 0.0, strict=False)

    def sigmas(self, step: tuple[float, float, float]) -> tuple[float, float, float]:
        """The standard deviations (x [m], y [m], theta [rad]) of a wheel ``step``."""
        distance = math.hypot(step[0], step[1])
        linear = self.sigma_m + self.sigma_per_m * distance
        return (linear, linear, self.sigma_rad + self.sigma_per_rad * abs(step[2]))


@dataclass(frozen=True, slots=True)
class VocabularyConfig:
    """How :class:`gtslam.Slam` trains a bag-of-words vocabulary when it is given none: from the
    descriptors of the map's first session, when that session ends (:meth:`Vocabulary.train`
    with branching ``k``, depth ``levels`` and ``seed``; the authors' vocabulary: 9 and 5)."""

    k: int = 9
    levels: int = 5
    seed: int = 0

    def __post_init__(self) -> None:
        _integer("vocabulary.k", self.k, 2, 1024, "the largest branching training supports")
        _integer("vocabulary.levels", self.levels, 1, 32, "the deepest tree training supports")
        _integer("vocabulary.seed", self.seed, 0, 2**64 - 1, "seeds are 64-bit")


_SECTIONS: dict[str, type[Any]] = {
    "orb": OrbConfig,
    "ground": GroundConfig,
    "matcher": MatcherConfig,
    "estimator": EstimatorConfig,
    "loop": LoopConfig,
    "texture": TextureConfig,
    "backend": BackendConfig,
    "session": SessionConfig,
    "checks": ChecksConfig,
    "wheel": WheelConfig,
    "vocabulary": VocabularyConfig,
}


@dataclass(frozen=True, slots=True)
class Config:
    """Everything a :class:`gtslam.Slam` run depends on: the method, the profile the values came
    from, and one dataclass per section. Build with :meth:`paper`, :meth:`default`,
    :meth:`for_profile` or :meth:`from_toml`."""

    method: str = "kld"
    profile: Profile = "default"
    orb: OrbConfig = field(default_factory=OrbConfig)
    ground: GroundConfig = field(default_factory=GroundConfig)
    matcher: MatcherConfig = field(default_factory=MatcherConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    texture: TextureConfig = field(default_factory=TextureConfig)
    backend: BackendConfig = field(default_factory=BackendConfig)
    session: SessionConfig = field(default_factory=SessionConfig)
    checks: ChecksConfig = field(default_factory=ChecksConfig)
    wheel: WheelConfig = field(default_factory=WheelConfig)
    vocabulary: VocabularyConfig = field(default_factory=VocabularyConfig)

    def __post_init__(self) -> None:
        _choice("method", self.method, tuple(_METHODS))
        _choice("profile", self.profile, PROFILES)
        for name, kind in _SECTIONS.items():
            if not isinstance(getattr(self, name), kind):
                raise _fail(name, f"must be a {kind.__name__}", getattr(self, name))

    @property
    def policy(self) -> Method:
        """The method's policy object (:data:`gtslam.methods.METHODS`)."""
        return _METHODS[self.method]

    @classmethod
    def default(cls, method: str = "kld") -> Config:
        """The default profile: the method with docs/method.md §8.1's flaws fixed (module docs)."""
        _choice("method", method, tuple(_METHODS))
        return cls(method=method)

    @classmethod
    def paper(cls, method: str = "kld") -> Config:
        """The paper profile: the authors' behaviour and parameters (docs/method.md §6, §9)."""
        _choice("method", method, tuple(_METHODS))
        return cls(
            method=method,
            profile="paper",
            ground=GroundConfig(projection="paper"),
            estimator=EstimatorConfig(loss="geman_mcclure", c=0.354, sigma_m=1.0, init="identity"),
            loop=LoopConfig(
                max_log10_lambda=1.1, max_candidates=None, max_loops=None, loop_kernel="none"
            ),
            texture=TextureConfig(jih_bins=10),
            backend=BackendConfig(
                solver="batch",
                isam2_relinearize_threshold=0.1,
                isam2_relinearize_skip=10,
                isam2_partial_relinearization_check=False,
                heal=False,
            ),
            session=SessionConfig(cross_session_odometry=True, live_sessions=None),
            checks=ChecksConfig(enabled=False),
            wheel=WheelConfig(enabled=False),
            matcher=MatcherConfig(guided=False),
        )

    @classmethod
    def for_profile(cls, profile: str, method: str = "kld") -> Config:
        """:meth:`paper` or :meth:`default` by name."""
        _choice("profile", profile, PROFILES)
        return cls.paper(method) if profile == "paper" else cls.default(method)

    @classmethod
    def from_toml(cls, path: str | PathLike[str], base: Config | None = None) -> Config:
        """Read a TOML file over ``base``.

        Without ``base`` the file's ``profile`` (default ``"default"``) and ``method`` (default
        ``"kld"``) choose it. With ``base`` the file's values replace the base's; a ``method``
        key replaces the base's method, and the base keeps its ``profile`` label.

        Raises
        ------
        ConfigError
            A file that cannot be read, is not UTF-8 or not TOML, an unknown section or key,
            or a bad value; the message names the file and the key.
        """
        data = read_toml(path)
        try:
            return cls.from_dict(data, base)
        except ConfigError as error:
            raise ConfigError(f"{path}: {error}") from error

    @classmethod
    def from_dict(cls, data: dict[str, Any], base: Config | None = None) -> Config:
        """Like :meth:`from_toml`, from the parsed TOML document."""
        for key, value in data.items():
            if key not in ("method", "profile") and key not in _SECTIONS:
                raise ConfigError(f"unknown key {key!r}")
            if key in _SECTIONS and not isinstance(value, dict):
                raise ConfigError(f"{key} must be a table, got {value!r}")
        if base is None:
            base = cls.for_profile(data.get("profile", "default"), data.get("method", "kld"))
        elif "profile" in data:
            _choice("profile", data["profile"], PROFILES)
        changes: dict[str, Any] = {}
        if "method" in data:
            changes["method"] = data["method"]
        for name, table in data.items():
            if name in _SECTIONS:
                changes[name] = _section(name, getattr(base, name), table)
        try:
            return replace(base, **changes)
        except TypeError as error:  # a field of the wrong type reaches a dataclass check
            raise ConfigError(str(error)) from error

    def differences(self, other: Config, here: str, there: str) -> str:
        """The settings in which ``other`` differs from this configuration, as text naming
        each with both values in TOML (``"loop.window_frames = 30 {here}, 5 {there}"``, joined
        by ``"; "``); empty when the two are equal."""
        found = [
            (key, getattr(self, key), getattr(other, key))
            for key in ("method", "profile")
            if getattr(self, key) != getattr(other, key)
        ]
        for name in _SECTIONS:
            ours, theirs = getattr(self, name), getattr(other, name)
            found += [
                (f"{name}.{item.name}", getattr(ours, item.name), getattr(theirs, item.name))
                for item in fields(ours)
                if getattr(ours, item.name) != getattr(theirs, item.name)
            ]
        return "; ".join(
            f"{key} = {_toml_value(a)} {here}, {_toml_value(b)} {there}" for key, a, b in found
        )

    def to_toml(self) -> str:
        """The configuration as TOML text that :meth:`from_toml` reads back equal."""
        lines = [f"method = {_toml_value(self.method)}", f"profile = {_toml_value(self.profile)}"]
        for name in _SECTIONS:
            section = getattr(self, name)
            lines += ["", f"[{name}]"]
            lines += [
                f"{f.name} = {_toml_value(getattr(section, f.name))}" for f in fields(section)
            ]
        return "\n".join(lines) + "\n"

    def with_priors(self, priors: str) -> Self:
        """A copy with ``session.priors`` replaced."""
        _choice("session.priors", priors, PRIOR_MODES)
        return replace(self, session=replace(self.session, priors=priors))  # type: ignore[arg-type]

    def without_wheel_odometry(self) -> Self:
        """A copy that ignores wheel odometry (``wheel.enabled`` false)."""
        return replace(self, wheel=replace(self.wheel, enabled=False))

    def with_solver(self, solver: str) -> Self:
        """A copy with ``backend.solver`` replaced."""
        _choice("backend.solver", solver, ("isam2", "batch"))
        return replace(self, backend=replace(self.backend, solver=solver))  # type: ignore[arg-type]


def read_toml(path: str | PathLike[str]) -> dict[str, Any]:
    """The TOML document in the file ``path``.

    Raises
    ------
    ConfigError
        The file cannot be read, is not UTF-8 text or not valid TOML (the message names the
        file and where).
    """
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise ConfigError(f"{path}: cannot read the configuration ({error.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ConfigError(
            f"{path}: not UTF-8 text (byte {error.start} is {data[error.start]:#04x}); TOML "
            "files are UTF-8"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: invalid TOML: {error}") from error


def _section(name: str, current: Any, table: dict[str, Any]) -> Any:
    """``current`` with the keys of ``table`` replaced, converted from TOML types."""
    known = {f.name: f for f in fields(current)}
    values: dict[str, Any] = {}
    for key, value in table.items():
        if key not in known:
            raise ConfigError(f"unknown key {name}.{key}")
        if value == "none" and "None" in str(known[key].type):
            value = None
        elif isinstance(value, list):
            value = tuple(value)
        values[key] = value
    try:
        return replace(current, **values)
    except ConfigError as error:
        raise ConfigError(str(error)) from error
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{name}: {error}") from error


def _toml_value(value: object) -> str:
    if value is None:
        return '"none"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, tuple):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


__getattr__ = alias_getattr(
    "gtslam.config", {"METHODS": ("tuple(gtslam.methods.METHODS)", lambda: tuple(_METHODS))}
)
