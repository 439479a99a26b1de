"""The GTSAM Pose2 pose graph behind :class:`gtslam.Slam` (docs/method.md §6.1).

Keys are global integer frame ids (the session of each frame lives in the caller's table).
Factors and initial guesses are queued with :meth:`PoseGraph.add_prior`,
:meth:`~PoseGraph.add_between`, :meth:`~PoseGraph.add_anchor` (a loop closure to a frozen pose)
and :meth:`~PoseGraph.insert`; :meth:`~PoseGraph.optimize`
hands them to the back end: an iSAM2 update (``solver="isam2"``, only the new keys' guesses),
or a full Levenberg-Marquardt optimisation of the whole graph warm-started from the previous
solution (``solver="batch"``, the authors' behaviour). With ``log=True`` the graph also keeps
every operation as a :class:`~gtslam.records.GraphOp` (:meth:`~PoseGraph.drain`): the factor
log a map file stores, whose replay on a fresh graph reproduces the estimates exactly. The
graphs of one map (its own and its fragments', docs/method.md §10) share one log, each
operation tagged with its graph's number.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gtsam
import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.config import BackendConfig, Kernel
from gtslam.healing import (
    ODOMETRY_COST,
    gaussian_noise,
    least_plausible_step,
    loop_free_run,
    rejected_factors,
)
from gtslam.records import MAP_GRAPH, GraphOp, OpKind
from gtslam.se2 import covariance_problem, pose2

__all__ = ["PoseGraph", "anchor", "covariance_model", "pose2"]


def covariance_model(
    cov: ArrayLike, kernel: Kernel = "none", kernel_c: float = 1.0
) -> gtsam.noiseModel.Base:
    """A Gaussian noise model with 3x3 covariance ``cov`` (Pose2 tangent order x, y, theta),
    wrapped in a robust ``kernel`` with constant ``kernel_c`` unless ``kernel == "none"``.

    Raises ``ValueError`` unless ``cov`` is a finite, symmetric, positive-definite 3x3 matrix
    (GTSAM would accept it and produce garbage sigmas).
    """
    matrix = np.asarray(cov, dtype=np.float64)
    problem = covariance_problem(matrix)
    if problem is not None:
        raise ValueError(problem)
    gaussian = gtsam.noiseModel.Gaussian.Covariance(0.5 * (matrix + matrix.T))
    estimators: dict[str, Any] = {
        "huber": gtsam.noiseModel.mEstimator.Huber,
        "cauchy": gtsam.noiseModel.mEstimator.Cauchy,
        "geman_mcclure": gtsam.noiseModel.mEstimator.GemanMcClure,
    }
    if kernel == "none":
        return gaussian
    if kernel not in estimators:
        raise ValueError(f"unknown robust kernel {kernel!r}")
    return gtsam.noiseModel.Robust.Create(estimators[kernel].Create(kernel_c), gaussian)


def anchor(
    world_from_b: gtsam.Pose2, a_from_b: ArrayLike | gtsam.Pose2, cov: ArrayLike
) -> tuple[gtsam.Pose2, NDArray[np.float64]]:
    """The prior on pose a that equals ``BetweenFactorPose2(a, b, T = a_from_b, cov)`` with b
    held at its frozen ``world_from_b``: mean ``b T⁻¹`` and covariance ``Ad_T cov Ad_Tᵀ``.

    Exact, not linearised: with a = (b T⁻¹) Exp(δ), the between factor's error is
    Log(T⁻¹ Exp(-δ) T) = -Ad_{T⁻¹} δ, so both factors have the same whitened error for every a.
    """
    transform = pose2(a_from_b)
    adjoint = np.asarray(transform.AdjointMap(), dtype=np.float64)
    covariance = adjoint @ np.asarray(cov, dtype=np.float64) @ adjoint.T
    return world_from_b.compose(transform.inverse()), (covariance + covariance.T) / 2


def _triple(pose: ArrayLike | gtsam.Pose2) -> tuple[float, float, float]:
    """The numbers :func:`pose2` builds its Pose2 from, so that a replay builds the same."""
    if isinstance(pose, gtsam.Pose2):
        return (float(pose.x()), float(pose.y()), float(pose.theta()))
    x, y, theta = np.asarray(pose, dtype=np.float64).tolist()
    return (x, y, theta)


def _flat(cov: ArrayLike, size: int) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(cov, dtype=np.float64).reshape(size))


class PoseGraph:
    """A Pose2 factor graph with an incremental or batch back end.

    Parameters
    ----------
    backend : BackendConfig
        The solver and its parameters.
    log : bool or list of GraphOp
        Keep every operation for :meth:`drain` (what a map file stores): ``True`` in a log of
        its own, a list to append to a log shared with other graphs.
    graph : int
        The graph's number in its map (:data:`~gtslam.records.MAP_GRAPH` or a fragment's),
        which tags its logged operations.
    """

    def __init__(
        self, backend: BackendConfig, log: bool | list[GraphOp] = False, graph: int = MAP_GRAPH
    ) -> None:
        self._config = backend
        self._log: list[GraphOp] | None = log if isinstance(log, list) else ([] if log else None)
        self._graph_id = graph
        #: Every between factor added, as operations (what a fragment hands to the graph it
        #: joins, :meth:`gtslam.mapstate.MapState.merge`).
        self.betweens: list[GraphOp] = []
        self._pending = gtsam.NonlinearFactorGraph()
        self._pending_values = gtsam.Values()
        self._graph = gtsam.NonlinearFactorGraph()  # every factor handed to the back end
        self._values = gtsam.Values()  # batch: the current solution
        self._isam: gtsam.ISAM2 | None = None
        if backend.solver == "isam2":
            self._isam = gtsam.ISAM2(self._isam_params())
        self._keys: set[int] = set()  # keys handed to the back end
        self._estimate: gtsam.Values | None = gtsam.Values()  # None: recompute (iSAM2)
        # Healing (docs/method.md §10.3): the slots in ``_graph`` of the priors (known
        # inliers) and of each loop factor by (frame, candidate); the slots the last healing
        # rejected; loops that contradicted the map since.
        self._prior_slots: list[int] = []
        self._loop_slots: dict[tuple[int, int], int] = {}
        # The odometry factors' slots with their (source, frame), by frame and by source, and
        # the frames a prior or loop holds (the ends of loop-free runs).
        self._odometry_ends: dict[int, tuple[int, int]] = {}
        self._odometry_into: dict[int, int] = {}
        self._odometry_out_of: dict[int, list[int]] = {}
        self._held: set[int] = set()
        self._rejected: set[int] = set()
        self._queued_loops: list[int] = []  # the loop slots not handed to the back end yet
        self._contradictions = 0
        #: How many times the graph was healed.
        self.heals = 0

    def _isam_params(self) -> gtsam.ISAM2Params:
        backend = self._config
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(backend.isam2_relinearize_threshold)
        params.relinearizeSkip = backend.isam2_relinearize_skip
        params.enablePartialRelinearizationCheck = backend.isam2_partial_relinearization_check
        params.setFactorization("QR")  # Cholesky throws on the fallback Σ = 50 I (measured)
        return params

    @property
    def solver(self) -> str:
        """``"isam2"`` or ``"batch"``."""
        return self._config.solver

    def __contains__(self, key: int) -> bool:
        return key in self._keys or (key >= 0 and self._pending_values.exists(key))

    @property
    def _next_slot(self) -> int:
        """The slot in the graph of the next factor queued."""
        return int(self._graph.size() + self._pending.size())

    def add_prior(self, key: int, pose: ArrayLike | gtsam.Pose2, sigmas: Sequence[float]) -> None:
        """Queue a prior on ``key`` at ``pose`` with standard deviations (x [m], y [m], theta
        [rad])."""
        noise = gtsam.noiseModel.Diagonal.Sigmas(np.asarray(sigmas, dtype=np.float64))
        self._prior_slots.append(self._next_slot)
        self._held.add(int(key))
        self._pending.add(gtsam.PriorFactorPose2(key, pose2(pose), noise))
        if self._log is not None:
            self._record(self._op("prior", int(key), -1, _triple(pose), _flat(sigmas, 3)))

    def add_between(
        self,
        key_a: int,
        key_b: int,
        a_from_b: ArrayLike | gtsam.Pose2,
        cov: ArrayLike,
        kernel: Kernel = "none",
        kernel_c: float = 1.0,
        loop: bool = False,
    ) -> None:
        """Queue ``BetweenFactorPose2(key_a, key_b, T)``: ``T = a_from_b`` is the pose of frame b
        in frame a (``pose_a.between(pose_b)``), with covariance ``cov`` in b's tangent space
        (x, y, theta) and an optional robust kernel (see :func:`covariance_model`). ``loop``
        marks a loop closure, after which iSAM2 runs its extra updates. A factor that is
        neither a loop nor plain Gaussian (a wheel odometry step, docs/method.md §13) is no
        odometry step for healing: it costs what a loop costs to reject and ends the runs of
        odometry steps that healing searches."""
        noise = covariance_model(cov, kernel, kernel_c)
        slot, ends = self._next_slot, (int(key_a), int(key_b))
        if loop:
            self._loop_slots[ends] = slot
            self._queued_loops.append(slot)
            self._held.update(ends)
        elif kernel == "none":
            self._odometry_ends[slot] = ends
            self._odometry_into[ends[1]] = slot
            self._odometry_out_of.setdefault(ends[0], []).append(slot)
        self._pending.add(gtsam.BetweenFactorPose2(key_a, key_b, pose2(a_from_b), noise))
        if self._log is not None or self._graph_id != MAP_GRAPH:
            flat = _flat(cov, 9)
            op = self._op(
                "between", int(key_a), int(key_b), _triple(a_from_b), flat, kernel, kernel_c, loop
            )
            if self._graph_id != MAP_GRAPH:
                self.betweens.append(op)
            if self._log is not None:
                self._record(op)

    def add_anchor(
        self,
        key: int,
        pose: ArrayLike | gtsam.Pose2,
        cov: ArrayLike,
        kernel: Kernel = "none",
        kernel_c: float = 1.0,
        candidate: int = -1,
    ) -> None:
        """Queue a loop closure of ``key`` to the frozen pose of frame ``candidate`` as a prior
        on ``key`` at ``pose`` with full covariance ``cov`` and an optional robust kernel (see
        :func:`anchor`); iSAM2 runs its extra updates after it as after any loop."""
        noise = covariance_model(cov, kernel, kernel_c)
        self._loop_slots[(int(key), int(candidate))] = self._next_slot
        self._queued_loops.append(self._next_slot)
        self._held.add(int(key))
        self._pending.add(gtsam.PriorFactorPose2(key, pose2(pose), noise))
        if self._log is not None:
            flat = _flat(cov, 9)
            self._record(
                self._op(
                    "anchor", int(key), int(candidate), _triple(pose), flat, kernel, kernel_c, True
                )
            )

    def insert(self, key: int, guess: ArrayLike | gtsam.Pose2) -> None:
        """Queue the initial guess of a new key."""
        if key in self:
            raise ValueError(f"key {key} already has an estimate")
        self._pending_values.insert(key, pose2(guess))
        if self._log is not None:
            self._record(self._op("guess", int(key), -1, _triple(guess)))

    def optimize(self) -> None:
        """Hand the queued factors and guesses to the back end and update the estimates."""
        if self._log is not None:
            self._record(self._op("update"))
        if self._pending.size() == 0 and self._pending_values.size() == 0:
            return
        new_loops, self._queued_loops = self._queued_loops, []
        self._graph.push_back(self._pending)
        new_keys = self._pending_values.keys()  # a gtsam KeyVector, not a dict view
        self._keys.update(int(key) for key in new_keys)
        self._solve(loops=bool(new_loops))
        if new_loops and self._config.heal:
            self._judge_loops(new_loops)

    def _solve(self, loops: bool) -> None:
        """The back end's update with the queued factors and guesses (``loops``: among them
        a loop factor, after which iSAM2 runs its extra updates)."""
        if self._isam is not None:
            self._isam.update(self._pending, self._pending_values)
            if loops:
                for _ in range(self._config.isam2_extra_updates):
                    self._isam.update()
            # Every estimate is computed on demand: a full calculateEstimate per frame would
            # cost time in proportion to the map.
            self._estimate = None
        else:
            self._values.insert(self._pending_values)
            self._values = gtsam.LevenbergMarquardtOptimizer(
                self._solved_graph(), self._values, self._lm_params()
            ).optimize()
            self._estimate = self._values
        self._pending = gtsam.NonlinearFactorGraph()
        self._pending_values = gtsam.Values()

    def _lm_params(self) -> gtsam.LevenbergMarquardtParams:
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(self._config.lm_max_iterations)
        params.setRelativeErrorTol(self._config.lm_relative_error_tol)
        params.setAbsoluteErrorTol(self._config.lm_absolute_error_tol)
        params.setlambdaInitial(self._config.lm_lambda_initial)
        return params

    # --- healing (docs/method.md §10.3) -----------------------------------------------------

    def _solved_graph(self) -> gtsam.NonlinearFactorGraph:
        """Every factor, those the last healing rejected with their sigmas multiplied by
        ``heal_demotion``."""
        if not self._rejected:
            return self._graph
        solved = gtsam.NonlinearFactorGraph()
        demotion = self._config.heal_demotion
        for slot in range(self._graph.size()):
            factor = self._factor(slot)
            if slot in self._rejected:
                cov = gaussian_noise(factor.noiseModel()).covariance() * demotion**2
                factor = factor.cloneWithNewNoiseModel(gtsam.noiseModel.Gaussian.Covariance(cov))
            solved.add(factor)
        return solved

    def _factor(self, slot: int) -> Any:
        """The factor in ``slot`` (its own class: GTSAM's bindings downcast)."""
        return self._graph.at(slot)

    def _mahalanobis(self, slot: int) -> float:
        """The Mahalanobis distance of factor ``slot`` at the current estimate (its Gaussian
        part, before any kernel)."""
        factor = self._factor(slot)
        values = gtsam.Values()
        for key in factor.keys():  # noqa: SIM118 (a gtsam KeyVector)
            values.insert(key, self.pose(int(key)))
        return float(
            gaussian_noise(factor.noiseModel()).mahalanobisDistance(factor.unwhitenedError(values))
        )

    def _judge_loops(self, new_loops: list[int]) -> None:
        """Count the loop factors just added (their slots ``new_loops``) that contradict the
        estimate just solved; heal once ``heal_after`` have since the last healing."""
        bound = self._config.heal_max_mahalanobis
        self._contradictions += sum(self._mahalanobis(slot) > bound for slot in new_loops)
        if self._contradictions >= self._config.heal_after:
            self.heal()

    def heal(self) -> None:
        """Solve the whole graph again with graduated non-convexity from the current estimate
        (:func:`gtslam.healing.rejected_factors`); a rejected odometry factor in a run no loop
        holds gives way to the run's least plausible step; then go on from the solution with
        the rejected factors demoted (:meth:`_solved_graph`)."""
        self._contradictions = 0
        self.heals += 1
        costs = [1] * int(self._graph.size())
        for slot in self._odometry_ends:
            costs[slot] = ODOMETRY_COST
        rejected, solution = rejected_factors(
            self._graph,
            self._all_estimates(),
            set(self._prior_slots),
            self._config.heal_max_mahalanobis,
            costs,
            self._lm_params(),
        )
        for slot in sorted(rejected & self._odometry_ends.keys()):
            run = loop_free_run(
                slot, self._odometry_ends, self._odometry_into, self._odometry_out_of, self._held
            )
            steps = [self._factor(s).measured() for s in run]
            gaps = [self._odometry_ends[s][1] - self._odometry_ends[s][0] for s in run]
            wrongest = least_plausible_step(steps, gaps)
            if wrongest is not None and run[wrongest] not in rejected:
                rejected = (rejected - {slot}) | {run[wrongest]}
        self._rejected = rejected
        self._values = gtsam.LevenbergMarquardtOptimizer(
            self._solved_graph(), solution, self._lm_params()
        ).optimize()
        self._estimate = self._values
        if self._isam is not None:
            self._isam = gtsam.ISAM2(self._isam_params())
            self._isam.update(self._solved_graph(), self._values)
            self._estimate = None

    def loop_weight(self, frame: int, candidate: int) -> float | None:
        """The weight of the loop factor of ``frame`` to ``candidate`` in the graph now: 0 when
        the last healing rejected it, else its kernel's weight at the current estimate (1
        without a kernel); ``None`` when the graph has no such factor."""
        slot = self._loop_slots.get((int(frame), int(candidate)))
        if slot is None:
            return None
        if slot in self._rejected:
            return 0.0
        noise: Any = self._factor(slot).noiseModel()
        if not isinstance(noise, gtsam.noiseModel.Robust):
            return 1.0
        kernel: Any = noise.robust()
        return float(kernel.weight(self._mahalanobis(slot)))

    def pose(self, key: int) -> gtsam.Pose2:
        """The current estimate of ``key`` (its queued guess if not optimised yet); with
        iSAM2 one key's estimate costs the same at any map size."""
        if key in self._keys:
            if self._estimate is None:
                assert self._isam is not None
                return self._isam.calculateEstimatePose2(key)
            return self._estimate.atPose2(key)
        if self._pending_values.exists(key):
            return self._pending_values.atPose2(key)
        raise KeyError(f"no estimate for key {key}")

    def _all_estimates(self) -> gtsam.Values:
        if self._estimate is None:
            assert self._isam is not None
            self._estimate = self._isam.calculateEstimate()
        return self._estimate

    def poses(self, keys: Sequence[int]) -> NDArray[np.float64]:
        """The estimates of ``keys`` as an ``(N, 3)`` array of x, y, theta."""
        estimate = self._all_estimates()
        out = np.empty((len(keys), 3), dtype=np.float64)
        for row, key in enumerate(keys):
            pose = estimate.atPose2(key) if key in self._keys else self.pose(key)
            out[row] = (pose.x(), pose.y(), pose.theta())
        return out

    def marginal_covariance(self, key: int) -> NDArray[np.float64]:
        """The 3x3 marginal covariance of an optimised key (tangent order x, y, theta)."""
        if key not in self._keys:
            raise KeyError(f"no optimised estimate for key {key}")
        if self._isam is not None:
            return np.asarray(self._isam.marginalCovariance(key), dtype=np.float64)
        marginals = gtsam.Marginals(self._solved_graph(), self._all_estimates())
        return np.asarray(marginals.marginalCovariance(key), dtype=np.float64)

    def apply(self, op: GraphOp) -> None:
        """Perform a logged operation again (a map file's replay)."""
        if op.kind == "prior":
            self.add_prior(op.key_a, op.measurement, op.covariance)
        elif op.kind in ("between", "anchor"):
            cov = np.array(op.covariance, dtype=np.float64).reshape(3, 3)
            if op.kind == "between":
                self.add_between(
                    op.key_a, op.key_b, op.measurement, cov, op.kernel, op.kernel_c, op.loop
                )
            else:
                self.add_anchor(op.key_a, op.measurement, cov, op.kernel, op.kernel_c, op.key_b)
        elif op.kind == "guess":
            self.insert(op.key_a, op.measurement)
        else:
            self.optimize()

    def drain(self) -> list[GraphOp]:
        """The operations logged since the last call (empty without ``log``; with a shared
        log, every graph's)."""
        if self._log is None:
            return []
        ops = list(self._log)
        self._log.clear()
        return ops

    def _op(
        self,
        kind: OpKind,
        key_a: int = -1,
        key_b: int = -1,
        measurement: tuple[float, ...] = (),
        covariance: tuple[float, ...] = (),
        kernel: Kernel = "none",
        kernel_c: float = 1.0,
        loop: bool = False,
    ) -> GraphOp:
        """An operation on this graph (tagged with its number)."""
        return GraphOp(
            kind, key_a, key_b, measurement, covariance, kernel, kernel_c, loop, self._graph_id
        )

    def _record(self, op: GraphOp) -> None:
        assert self._log is not None
        self._log.append(op)

    @property
    def factor_count(self) -> int:
        """Factors handed to the back end so far."""
        return int(self._graph.size())
