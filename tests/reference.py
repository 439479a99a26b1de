"""Plain-NumPy reference implementations that the Rust kernels are tested against.

Written for clarity, not speed: each function follows the paper's or docs/method.md's formula
directly so that a disagreement points at the Rust code.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

# --- texture ---------------------------------------------------------------------------------


def histograms_ref(image: NDArray[np.uint8]) -> NDArray[np.float64]:
    """Per-channel ``np.bincount`` of the pixel values divided by the pixel count, (C, 256)."""
    pixels = image.reshape(image.shape[0] * image.shape[1], -1)
    return np.stack(
        [np.bincount(channel, minlength=256) / len(channel) for channel in pixels.T]
    ).astype(np.float64)


def authors_histogram(channel: NDArray[np.uint8]) -> NDArray[np.float64]:
    """The authors' construction (docs/method.md §6.2): pixel/255 in 256 bins on [0, 1] with
    ``density=True``, times the bin width."""
    density, edges = np.histogram(channel.ravel() / 255.0, bins=256, range=(0.0, 1.0), density=True)
    return density * np.diff(edges)


def kl_divergence_ref(
    p: NDArray[np.float64], q: NDArray[np.float64], eps: float = 1e-20, skip_empty: bool = True
) -> float:
    """``Σ p_b ln((p_b + eps) / (q_b + eps))`` over bins with ``p_b != 0`` (and ``q_b != 0`` if
    ``skip_empty``), the paper's KLD_c as the authors' code sums it."""
    keep = p != 0
    if skip_empty:
        keep &= q != 0
    with np.errstate(divide="ignore"):
        return float(np.sum(p[keep] * np.log((p[keep] + eps) / (q[keep] + eps))))


def kld_score_ref(
    image: NDArray[np.uint8],
    baseline: NDArray[np.float64],
    eps: float = 1e-20,
    skip_empty: bool = True,
) -> float:
    """The paper's KLD: the mean of :func:`kl_divergence_ref` over the image's channels."""
    p = histograms_ref(image)
    assert len(p) == len(baseline)
    return float(
        np.mean([kl_divergence_ref(p[c], baseline[c], eps, skip_empty) for c in range(len(p))])
    )


def jih_score_ref(a: NDArray[np.uint8], b: NDArray[np.uint8], bins: int = 10) -> float:
    """The paper's JIH on ``np.histogram2d`` over [0, 256)², as in the authors' code."""
    H, _, _ = np.histogram2d(a.ravel(), b.ravel(), bins=bins, range=((0, 256), (0, 256)))
    symmetric = np.linalg.norm((H + H.T) / 2)
    antisymmetric = np.linalg.norm((H - H.T) / 2)
    return float(0.5 * ((symmetric - antisymmetric) / (symmetric + antisymmetric) + 1))


# --- geometry --------------------------------------------------------------------------------
#: Axes of the optical frame (x right, y down, z optical axis) in the camera body frame.
R_CO = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def optical_from_robot(
    T_RC: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rotation and translation mapping robot-frame points to the optical frame."""
    rotation = (T_RC[:3, :3] @ R_CO).T
    return rotation, -rotation @ T_RC[:3, 3]


def floor_homography(K: NDArray[np.float64], T_RC: NDArray[np.float64]) -> NDArray[np.float64]:
    """``H = K [r1 r2 t]``: floor points ``(x, y, 1)`` (robot frame) to homogeneous pixels."""
    rotation, translation = optical_from_robot(T_RC)
    return K @ np.column_stack([rotation[:, 0], rotation[:, 1], translation])


def ground_points_homography(
    pixels: NDArray[np.float64], K: NDArray[np.float64], T_RC: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Exact floor points of pixels by solving ``H (x, y, 1)ᵀ ∝ (u, v, 1)ᵀ``."""
    homogeneous = np.column_stack([pixels, np.ones(len(pixels))])
    floor = np.linalg.solve(floor_homography(K, T_RC), homogeneous.T).T
    return floor[:, :2] / floor[:, 2:]


def project_floor_points(
    points: NDArray[np.float64], K: NDArray[np.float64], T_RC: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pinhole pixels ``(N, 2)`` and optical-axis depths ``(N,)`` of floor points ``(x, y, 0)``."""
    rotation, translation = optical_from_robot(T_RC)
    in_optical = np.column_stack([points, np.zeros(len(points))]) @ rotation.T + translation
    pixels = in_optical @ K.T
    return pixels[:, :2] / pixels[:, 2:], in_optical[:, 2]


def ground_points_paper_nominal(
    pixels: NDArray[np.float64], K: NDArray[np.float64], T_RC: NDArray[np.float64]
) -> NDArray[np.float64]:
    """docs/method.md §2's closed form for the nominal camera (``R_RC = Ry(π/2)``, no skew):
    ``x = t_x − h (v − c_y) / f_y``, ``y = t_y − h (u − c_x) / f_x``."""
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    tx, ty, h = T_RC[:3, 3]
    return np.column_stack([tx - h * (pixels[:, 1] - cy) / fy, ty - h * (pixels[:, 0] - cx) / fx])


# --- estimate --------------------------------------------------------------------------------
def wrap_angle(theta: float) -> float:
    """``theta`` wrapped to (−π, π]."""
    wrapped = float(np.mod(theta, 2.0 * np.pi))
    return wrapped - 2.0 * np.pi if wrapped > np.pi else wrapped


def robust_weights(e: NDArray[np.float64], loss: str, c: float) -> NDArray[np.float64]:
    """IRLS weights of GTSAM's M-estimators at whitened residual norms ``e`` (docs/method.md §4)."""
    if loss == "huber":
        return np.where(e <= c, 1.0, c / np.maximum(e, c))
    if loss == "cauchy":
        return c**2 / (c**2 + e**2)
    if loss == "geman_mcclure":
        return c**4 / (c**2 + e**2) ** 2
    if loss == "none":
        return np.ones_like(e)
    raise ValueError(loss)


def rigid_residuals(
    pose: NDArray[np.float64], points_a: NDArray[np.float64], points_b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``p_a − R(theta) p_b − t`` for every match, ``(N, 2)``."""
    x, y, theta = pose
    rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    return points_a - points_b @ rot.T - np.array([x, y])


def weighted_kabsch(
    points_a: NDArray[np.float64], points_b: NDArray[np.float64], weights: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Minimiser ``(x, y, theta)`` of ``Σ w ‖p_a − R p_b − t‖²`` (weighted 2-D Kabsch)."""
    total = weights.sum()
    mean_a = weights @ points_a / total
    mean_b = weights @ points_b / total
    ca = points_a - mean_a
    cb = points_b - mean_b
    cos_sum = weights @ np.einsum("ij,ij->i", ca, cb)
    sin_sum = weights @ (cb[:, 0] * ca[:, 1] - cb[:, 1] * ca[:, 0])
    theta = np.arctan2(sin_sum, cos_sum)
    rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    t = mean_a - rot @ mean_b
    return np.array([t[0], t[1], theta])


def irls_rigid(
    points_a: NDArray[np.float64],
    points_b: NDArray[np.float64],
    start: NDArray[np.float64],
    loss: str,
    c: float,
    sigma: float,
    max_iterations: int,
    tolerance: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], int, bool]:
    """IRLS with weighted-Kabsch steps; returns (pose, final weights, iterations, converged).

    Stops when ``‖(Δx, Δy, Δtheta)‖ < tolerance`` (``tolerance=0`` runs every iteration).
    """
    pose = np.asarray(start, dtype=np.float64)
    iterations, converged = max_iterations, False
    for k in range(1, max_iterations + 1):
        e = np.linalg.norm(rigid_residuals(pose, points_a, points_b), axis=1) / sigma
        new = weighted_kabsch(points_a, points_b, robust_weights(e, loss, c))
        step = np.hypot(np.linalg.norm(new[:2] - pose[:2]), wrap_angle(new[2] - pose[2]))
        pose = new
        if step < tolerance:
            iterations, converged = k, True
            break
    e = np.linalg.norm(rigid_residuals(pose, points_a, points_b), axis=1) / sigma
    pose[2] = wrap_angle(pose[2])
    return pose, robust_weights(e, loss, c), iterations, converged


def pose_covariance(
    pose: NDArray[np.float64],
    points_a: NDArray[np.float64],
    weights: NDArray[np.float64],
    sigma: float,
) -> NDArray[np.float64]:
    """``sigma² (Σ w_i J_iᵀ J_i)⁻¹``, ``J_i = [[−1, 0, q_y], [0, −1, −q_x]]``, ``q = T⁻¹ p_a``."""
    x, y, theta = pose
    rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    q = (points_a - np.array([x, y])) @ rot  # rows of Rᵀ (p_a − t)
    jac = np.zeros((len(q), 2, 3))
    jac[:, 0, 0] = jac[:, 1, 1] = -1.0
    jac[:, 0, 2] = q[:, 1]
    jac[:, 1, 2] = -q[:, 0]
    info = np.einsum("n,nij,nik->jk", weights, jac, jac)
    return np.asarray(sigma**2 * np.linalg.inv(info), dtype=np.float64)


# --- place -----------------------------------------------------------------------------------
def hamming_ref(descriptor: NDArray[np.uint8], centres: NDArray[np.uint8]) -> NDArray[np.int64]:
    """Hamming distance from one 32-byte descriptor to each row of ``centres``."""
    return np.unpackbits(np.bitwise_xor(centres, descriptor), axis=1).sum(axis=1).astype(np.int64)


def bow_transform_ref(
    node_ids: NDArray[np.integer],
    parent_ids: NDArray[np.integer],
    weights: NDArray[np.float64],
    node_descriptors: NDArray[np.uint8],
    descriptors: NDArray[np.uint8],
) -> dict[int, float]:
    """DBoW2's TF-IDF transform from a tree in its file layout, keyed by leaf node id.

    Each descriptor descends from the root (node 0) to the child at the smallest Hamming
    distance (the first listed child on ties) until a leaf; it adds that leaf's weight, leaves
    of weight 0 are skipped, and the vector is L1-normalised.
    """
    children: dict[int, list[int]] = {}
    for node, parent in zip(node_ids.tolist(), parent_ids.tolist(), strict=True):
        children.setdefault(parent, []).append(node)
    row = {node: i for i, node in enumerate(node_ids.tolist())}
    vector: dict[int, float] = {}
    for d in descriptors:
        node = 0
        while node in children:
            kids = children[node]
            distances = hamming_ref(d, node_descriptors[[row[k] for k in kids]])
            node = kids[int(np.argmin(distances))]
        weight = float(weights[row[node]])
        if weight > 0:
            vector[node] = vector.get(node, 0.0) + weight
    total = sum(vector.values())
    return {node: value / total for node, value in vector.items()} if total > 0 else {}


def l1_score_ref(a: dict[int, float], b: dict[int, float]) -> float:
    """The textbook L1 score ``1 - ½ Σ |a_i - b_i|`` over all words (0 if either is empty)."""
    if not a or not b:
        return 0.0
    keys = a.keys() | b.keys()
    return 1.0 - 0.5 * sum(abs(a.get(k, 0.0) - b.get(k, 0.0)) for k in keys)
