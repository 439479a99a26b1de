# Hand-written stubs of the Rust extension; checked by `python -m mypy.stubtest gtslam._core`.
from collections.abc import Iterable, Iterator
from typing import Literal, final

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "RUNNER_UP_DISTINCT_THRESHOLDS",
    "EstimationError",
    "FormatError",
    "GtslamError",
    "HistogramAccumulator",
    "PlaceDatabase",
    "RemapTable",
    "RobustEstimate",
    "Vocabulary",
    "__version__",
    "estimate_transform",
    "footprint",
    "ground_points",
    "histogram_counts",
    "histograms",
    "jih_score",
    "kl_divergence",
    "kld_score",
    "kld_score_counts",
    "lens_pixels",
    "match_guided",
    "match_ratio",
    "overlap_area",
    "overlap_areas",
    "simple_overlap_area",
]

__version__: str

class GtslamError(Exception): ...
class EstimationError(GtslamError): ...

# --- texture -------------------------------------------------------------------------------
def histograms(image: NDArray[np.uint8]) -> NDArray[np.float64]: ...
def histogram_counts(image: NDArray[np.uint8]) -> NDArray[np.uint64]: ...
def kl_divergence(
    p: NDArray[np.float64], q: NDArray[np.float64], eps: float = 1e-20, skip_empty: bool = True
) -> float: ...
def kld_score(
    image: NDArray[np.uint8],
    baseline: NDArray[np.float64],
    eps: float = 1e-20,
    skip_empty: bool = True,
) -> float: ...
def kld_score_counts(
    counts: NDArray[np.integer],
    baseline: NDArray[np.float64],
    eps: float = 1e-20,
    skip_empty: bool = True,
) -> float: ...
def jih_score(image_a: NDArray[np.uint8], image_b: NDArray[np.uint8], bins: int = 256) -> float: ...

@final
class HistogramAccumulator:
    def __init__(self) -> None: ...
    @staticmethod
    def from_counts(counts: NDArray[np.uint64]) -> HistogramAccumulator: ...
    def add(self, image: NDArray[np.uint8]) -> None: ...
    def add_counts(self, counts: NDArray[np.integer]) -> None: ...
    def counts(self) -> NDArray[np.uint64]: ...
    def distribution(self) -> NDArray[np.float64]: ...
    @property
    def channels(self) -> int | None: ...
    @property
    def images(self) -> int: ...
    def __repr__(self) -> str: ...

# --- geometry ------------------------------------------------------------------------------
def ground_points(
    pixels: NDArray[np.float64],
    K: NDArray[np.float64],
    T_RC: NDArray[np.float64],
    mode: Literal["exact", "paper"] = "exact",
) -> NDArray[np.float64]: ...
def footprint(
    K: NDArray[np.float64],
    T_RC: NDArray[np.float64],
    width: int,
    height: int,
    mode: Literal["exact", "paper"] = "exact",
) -> NDArray[np.float64]: ...
def overlap_area(poly_a: NDArray[np.float64], poly_b: NDArray[np.float64]) -> float: ...
def overlap_areas(poly: NDArray[np.float64], polys: NDArray[np.float64]) -> NDArray[np.float64]: ...
def simple_overlap_area(poly_a: NDArray[np.float64], poly_b: NDArray[np.float64]) -> float: ...
def lens_pixels(
    pixels: NDArray[np.float64],
    K: NDArray[np.float64],
    model: Literal["pinhole", "fisheye"],
    coefficients: NDArray[np.float64],
    undistort: bool,
) -> NDArray[np.float64]: ...

@final
class RemapTable:
    def __new__(
        cls, map: NDArray[np.float32], source_width: int, source_height: int
    ) -> RemapTable: ...
    def remap(self, gray: NDArray[np.uint8]) -> NDArray[np.uint8]: ...
    @staticmethod
    def accelerated() -> bool: ...
    @property
    def block_share(self) -> float: ...

# --- estimate ------------------------------------------------------------------------------
@final
class RobustEstimate:
    @property
    def pose(self) -> tuple[float, float, float]: ...
    @property
    def cov(self) -> NDArray[np.float64]: ...
    @property
    def weights(self) -> NDArray[np.float64]: ...
    @property
    def iterations(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    @property
    def inliers(self) -> int: ...
    @property
    def runner_up_inliers(self) -> int: ...
    def __iter__(self) -> Iterator[tuple[float, float, float] | NDArray[np.float64]]: ...

RUNNER_UP_DISTINCT_THRESHOLDS: float

def estimate_transform(
    points_a: NDArray[np.float64],
    points_b: NDArray[np.float64],
    loss: Literal["huber", "cauchy", "geman_mcclure", "none"] = "geman_mcclure",
    c: float = 0.354,
    sigma: float = 1.0,
    init: Literal["ransac", "kabsch", "identity"] = "ransac",
    ransac_threshold: float = 0.005,
    ransac_confidence: float = 0.999,
    ransac_max_iterations: int = 1000,
    seed: int = 0,
    max_iterations: int = 100,
    tolerance: float = 1e-10,
    ransac_runner_up_ratio: float = 0.0,
) -> RobustEstimate: ...

# --- place ---------------------------------------------------------------------------------
class FormatError(GtslamError): ...

@final
class Vocabulary:
    @staticmethod
    def train(
        descriptor_arrays: Iterable[NDArray[np.uint8]], k: int = 9, levels: int = 5, seed: int = 0
    ) -> Vocabulary: ...
    @staticmethod
    def from_bytes(data: bytes) -> Vocabulary: ...
    @staticmethod
    def from_dbow2_yaml(text: str) -> Vocabulary: ...
    def to_bytes(self) -> bytes: ...
    @property
    def k(self) -> int: ...
    @property
    def levels(self) -> int: ...
    @property
    def words(self) -> int: ...
    def transform(
        self, descriptors: NDArray[np.uint8]
    ) -> tuple[NDArray[np.uint32], NDArray[np.float64]]: ...
    @staticmethod
    def score(
        words_a: NDArray[np.uint32],
        weights_a: NDArray[np.float64],
        words_b: NDArray[np.uint32],
        weights_b: NDArray[np.float64],
    ) -> float: ...
    def tree(
        self,
    ) -> tuple[
        NDArray[np.uint32],
        NDArray[np.uint32],
        NDArray[np.float64],
        NDArray[np.uint8],
        NDArray[np.uint32],
        NDArray[np.uint32],
    ]: ...
    def __eq__(self, value: object, /) -> bool: ...

def match_ratio(
    query: NDArray[np.uint8], train: NDArray[np.uint8], ratio: float
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]: ...
def match_guided(
    query: NDArray[np.uint8],
    query_points: NDArray[np.float64],
    train: NDArray[np.uint8],
    train_points: NDArray[np.float64],
    radius: float,
    ratio: float,
    max_distance: int,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]: ...

@final
class PlaceDatabase:
    def __new__(cls, vocabulary: Vocabulary) -> PlaceDatabase: ...
    def add(self, descriptors: NDArray[np.uint8]) -> int: ...
    def add_bow(self, words: NDArray[np.uint32], weights: NDArray[np.float64]) -> int: ...
    def query(
        self,
        descriptors: NDArray[np.uint8],
        top_k: int | None = 10,
        min_score: float = 0.0,
        exclude_last: int = 0,
    ) -> list[tuple[int, float]]: ...
    def query_bow(
        self,
        words: NDArray[np.uint32],
        weights: NDArray[np.float64],
        top_k: int | None = 10,
        min_score: float = 0.0,
        exclude_last: int = 0,
    ) -> list[tuple[int, float]]: ...
    def to_bytes(self) -> bytes: ...
    @staticmethod
    def from_bytes(data: bytes) -> PlaceDatabase: ...
    @property
    def vocabulary(self) -> Vocabulary: ...
    def __len__(self) -> int: ...
