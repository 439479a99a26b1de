"""The map's place-recognition index: the bag-of-words database of the frames that loops may
join, with the global frame id of each entry, and the vocabulary it is built on (trained from
the first session when none was given)."""

from __future__ import annotations

import logging
from collections.abc import Sequence

from gtslam.config import Config
from gtslam.features import Features
from gtslam.place import BowVector, PlaceDatabase, Vocabulary, training_problem

__all__ = ["PlaceIndex"]

log = logging.getLogger(__name__)


class PlaceIndex:
    """Bag-of-words index of a map's frames (none for methods that close no loops)."""

    def __init__(self, config: Config, vocabulary: Vocabulary | None) -> None:
        self._config = config
        self.vocabulary = vocabulary
        self._database: PlaceDatabase | None = None
        self._frames: list[int] = []
        self.reset()

    @property
    def active(self) -> bool:
        """Whether frames are indexed (a vocabulary is known and the method closes loops)."""
        return self._database is not None

    def reset(self) -> None:
        """Empty the index (a fresh map per session)."""
        vocabulary = self.vocabulary if self._config.policy.closes_loops else None
        self._database = None if vocabulary is None else PlaceDatabase(vocabulary)
        self._frames = []

    def vector(self, features: Features) -> BowVector | None:
        """The frame's bag-of-words vector (``None`` while the index is inactive), computed once
        for both adding and querying."""
        if self._database is None:
            return None
        assert self.vocabulary is not None  # an index is only built on a vocabulary
        return self.vocabulary.transform(features.descriptors)

    def add(self, frame: int, features: Features, vector: BowVector | None = None) -> None:
        """Index ``frame`` (its ``vector`` when already known)."""
        if self._database is not None:
            self._database.add(features.descriptors if vector is None else vector)
            self._frames.append(frame)

    def query(
        self, vector: BowVector, top_k: int | None, min_score: float
    ) -> list[tuple[int, float]]:
        """``(frame, score)`` of the best-scoring indexed frames, best first."""
        assert self._database is not None
        results = self._database.query(vector, top_k=top_k, min_score=min_score)
        return [(self._frames[entry], score) for entry, score in results]

    def train(
        self, frames: Sequence[int], features: Sequence[Features], index_frames: bool
    ) -> dict[int, BowVector]:
        """Without a vocabulary and for a method that closes loops: train one from the
        descriptors of ``frames`` (every frame of the map so far; ``config.vocabulary``), start
        the index and, with ``index_frames``, add those frames to it. Returns the vectors of
        the frames added. Frames too few or too featureless to train on (a session of one
        frame, a black floor) are logged and left for a later session to train with."""
        if self.vocabulary is not None or not self._config.policy.closes_loops:
            return {}
        descriptors = [features[f].descriptors for f in frames]
        problem = training_problem(descriptors)
        if problem is not None:
            log.warning(
                "no vocabulary yet (%s): loops are searched once the map's frames can train one",
                problem,
            )
            return {}
        settings = self._config.vocabulary
        self.vocabulary = Vocabulary.train(
            descriptors, k=settings.k, levels=settings.levels, seed=settings.seed
        )
        self.reset()
        vectors: dict[int, BowVector] = {}
        if index_frames:
            for frame in frames:
                vector = self.vector(features[frame])
                self.add(frame, features[frame], vector)
                if vector is not None:
                    vectors[frame] = vector
        return vectors
