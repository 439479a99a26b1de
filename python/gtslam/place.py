"""Bag-of-words place recognition over binary (ORB) descriptors, as DBoW2 does it.

A :class:`Vocabulary` is a tree of binary words: trained from the descriptors of sample images
by hierarchical k-majority clustering (:meth:`Vocabulary.train`), or loaded from gtslam's
binary format or a DBoW2 YAML file such as the authors' ``vocabulary.bow``
(:meth:`Vocabulary.load`). It turns a frame's descriptors into a sparse, L1-normalised TF-IDF
:class:`BowVector`; two vectors score ``1 - ½‖v - w‖₁`` in [0, 1] (DBoW2's L1 score, 1 for
identical vectors). A :class:`PlaceDatabase` is an inverted index over added frames that returns
the best-scoring ones for a query.

Descriptors are ``(N, 32)`` uint8 arrays, one ORB descriptor per row, as
:func:`gtslam.features.extract_features` returns them. Everything is deterministic: training is
seeded, and query results are ordered by score, then id.
"""

from __future__ import annotations

import os
import re
import struct
import zlib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from gtslam import _core
from gtslam._core import FormatError
from gtslam.errors import printable
from gtslam.files import write_file

__all__ = [
    "MAX_VOCABULARY_BYTES",
    "BowVector",
    "FormatError",
    "PlaceDatabase",
    "Vocabulary",
    "VocabularyTree",
    "training_problem",
]

#: Largest vocabulary a gzip-compressed file may inflate to (1 GiB; a DBoW2 text vocabulary of
#: a million words takes about 350 MB). Within it, a file inflates at most to the size its own
#: header allows (:func:`_promised_bytes`).
MAX_VOCABULARY_BYTES = 1 << 30
#: First bytes of a vocabulary in gtslam's binary format.
_VOCABULARY_MAGIC = b"GTSLVOC\0"
_GZIP_MAGIC = b"\x1f\x8b"
#: Inflated bytes read before the size bound is known: they hold the header of either format.
_HEAD_BYTES = 1 << 16
#: Generous bytes per node of DBoW2's YAML (a node line with its descriptor, and a word line).
_YAML_NODE_BYTES = 1024
_YAML_K = re.compile(rb"^\s*k:\s*(\d+)\s*$", re.MULTILINE)
_YAML_L = re.compile(rb"^\s*L:\s*(\d+)\s*$", re.MULTILINE)


def training_problem(descriptor_arrays: list[NDArray[np.uint8]]) -> str | None:
    """Why :meth:`Vocabulary.train` cannot train on these images' descriptors (fewer than two
    images, or no descriptor at all: an untextured floor), or ``None`` when it can."""
    if len(descriptor_arrays) < 2:
        return f"{len(descriptor_arrays)} image(s); training needs at least 2"
    if not any(len(d) for d in descriptor_arrays):
        return f"no ORB features in {len(descriptor_arrays)} images"
    return None


def _promised_bytes(head: bytes) -> int | None:
    """The most bytes a vocabulary beginning with ``head`` can hold, from its own header:
    gtslam's binary format states its node count (each node takes 36 bytes and each word, at
    most one per node, 12), DBoW2's YAML its branching ``k`` and depth ``L`` (at most
    k + k² + ... + k^L nodes). ``None`` when ``head`` starts neither format."""
    if head.startswith(_VOCABULARY_MAGIC) and len(head) >= 26:
        nodes = int(struct.unpack_from("<I", head, 22)[0])
        return 38 + 48 * nodes
    k, levels = _YAML_K.search(head), _YAML_L.search(head)
    if k is None or levels is None:
        return None
    branching, depth = int(k.group(1)), min(int(levels.group(1)), 64)
    nodes = sum(min(branching**level, MAX_VOCABULARY_BYTES) for level in range(1, depth + 1))
    return _HEAD_BYTES + _YAML_NODE_BYTES * nodes


def _inflate(data: bytes) -> bytes:
    """The gzip stream ``data``, inflated no further than its vocabulary header allows (and
    :data:`MAX_VOCABULARY_BYTES`), so a small file cannot swell to gigabytes."""
    stream = zlib.decompressobj(wbits=16 + zlib.MAX_WBITS)
    try:
        parts = [stream.decompress(data, _HEAD_BYTES)]
        promised = _promised_bytes(parts[0])
        if promised is None:
            raise FormatError(
                "the gzip data holds neither gtslam's binary vocabulary format nor "
                "DBoW2 YAML with k and L"
            )
        limit = min(promised, MAX_VOCABULARY_BYTES)
        size = len(parts[0])
        while not stream.eof and size <= limit:
            parts.append(stream.decompress(stream.unconsumed_tail, limit + 1 - size))
            size += len(parts[-1])
            if not parts[-1] and not stream.unconsumed_tail:
                break  # the input ended before the stream did
    except zlib.error as error:
        raise FormatError(f"corrupt gzip data ({error})") from error
    if size > limit:
        allowed = (
            "the most its vocabulary header allows"
            if promised <= MAX_VOCABULARY_BYTES
            else "the most gtslam inflates (MAX_VOCABULARY_BYTES)"
        )
        raise FormatError(f"the gzip data inflates beyond {limit} bytes, {allowed}")
    if not stream.eof:
        raise FormatError("corrupt gzip data (the stream is truncated)")
    if stream.unused_data.strip(b"\0"):
        raise FormatError("corrupt gzip data (bytes after the end of the stream)")
    return b"".join(parts)


@dataclass(frozen=True, slots=True, eq=False)
class BowVector:
    """A sparse TF-IDF bag-of-words vector.

    Attributes
    ----------
    words : ndarray of uint32, shape (K,)
        Word ids, strictly increasing.
    weights : ndarray of float64, shape (K,)
        Weight of each word: positive and summing to 1 (L1-normalised), or empty when the frame
        has no descriptors (or only stop words). The weight of word w is
        ``n_w * idf_w / sum_u(n_u * idf_u)``, ``n_w`` counting the descriptors in w.
    """

    words: NDArray[np.uint32]
    weights: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.words.shape[0])

    def as_dict(self) -> dict[int, float]:
        """The vector as ``{word: weight}``."""
        return dict(zip(self.words.tolist(), self.weights.tolist(), strict=True))


class VocabularyTree(NamedTuple):
    """A vocabulary tree in DBoW2's layout (``TemplatedVocabulary::save``).

    The root is node 0 and is not listed; nodes are breadth first and a node's children keep
    DBoW2's order, which breaks distance ties (the first child wins).
    """

    #: Node ids 1..M, shape (M,).
    node_ids: NDArray[np.uint32]
    #: Parent of each node (0 = root), shape (M,).
    parent_ids: NDArray[np.uint32]
    #: IDF weight ``ln(N / N_w)`` of word nodes, 0 for inner nodes, shape (M,).
    weights: NDArray[np.float64]
    #: Cluster centre of each node, shape (M, 32).
    descriptors: NDArray[np.uint8]
    #: Word ids 0..W-1, shape (W,).
    word_ids: NDArray[np.uint32]
    #: Leaf node of each word, shape (W,).
    word_node_ids: NDArray[np.uint32]


def _vector(value: BowVector | NDArray[np.uint8], vocabulary: _core.Vocabulary) -> BowVector:
    """``value`` itself if it is a vector, else the transform of the descriptors it holds."""
    if isinstance(value, BowVector):
        return value
    words, weights = vocabulary.transform(value)
    return BowVector(words, weights)


class Vocabulary:
    """A binary bag-of-words vocabulary (DBoW2 layout, TF-IDF weighting, L1 scoring).

    Create one with :meth:`train`, :meth:`load`, :meth:`from_bytes` or :meth:`from_dbow2_yaml`.
    A vocabulary is immutable; equal vocabularies compare equal.
    """

    __slots__ = ("_core",)
    __hash__ = None  # type: ignore[assignment]

    def __init__(self, core: _core.Vocabulary) -> None:
        self._core = core

    @classmethod
    def train(
        cls,
        descriptor_arrays: Iterable[NDArray[np.uint8]],
        k: int = 9,
        levels: int = 5,
        seed: int = 0,
    ) -> Vocabulary:
        """Train a vocabulary from the descriptors of training images.

        Hierarchical k-majority clustering, as DBoW2's ``create``: k-means++ seeding (a centre
        drawn with probability proportional to its Hamming distance to the nearest chosen one),
        assignment by Hamming distance, centres updated by per-bit majority vote until the
        assignment is stable, recursively to ``levels`` levels; the leaves are the words. Each
        word's IDF weight is ``ln(N / N_w)``, with N training images and N_w of them containing
        the word (0 for words in every image: stop words).

        Parameters
        ----------
        descriptor_arrays : iterable of ndarray of uint8, shape (N_i, 32)
            One array per training image (at least two images; N_i may be 0).
        k : int
            Branching factor, 2..1024 (the authors' vocabulary: 9).
        levels : int
            Depth below the root, 1..32 (the authors': 5); at most ``k**levels`` words.
        seed : int
            Non-negative seed; equal seeds and data give equal vocabularies on any machine.

        Raises
        ------
        TypeError
            An array is not uint8.
        ValueError
            A shape is not (N, 32), a parameter is out of range, fewer than two images or no
            descriptor at all.
        """
        return cls(_core.Vocabulary.train(list(descriptor_arrays), k, levels, seed))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Vocabulary:
        """Read a vocabulary file, detecting its format.

        gtslam's binary format (:meth:`save`) or DBoW2's OpenCV YAML (``%YAML`` header, node
        ``vocabulary``), either of them gzip-compressed too: a compressed file is inflated at
        most to the size its header allows (and :data:`MAX_VOCABULARY_BYTES`). Only DBoW2
        vocabularies with L1 scoring and TF-IDF weighting are supported.

        Raises
        ------
        OSError
            The file cannot be read.
        FormatError
            The file is neither format, or is truncated, corrupt or unsupported.
        """
        data = Path(path).read_bytes()
        try:
            if data.startswith(_GZIP_MAGIC):
                data = _inflate(data)
            if data.startswith(_VOCABULARY_MAGIC):
                return cls.from_bytes(data)
            return cls.from_dbow2_yaml(data)
        except FormatError as error:
            raise FormatError(printable(f"{path}: {error}")) from error

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the vocabulary in gtslam's binary format: whole or not at all (into a new
        temporary file beside ``path``, then renamed over it), replacing only a regular file.

        Raises
        ------
        OutputError
            ``path`` is a symbolic link, a folder or a device.
        OSError
            The folder cannot be written.
        """
        write_file(path, self.to_bytes(), "vocabulary")

    @classmethod
    def from_bytes(cls, data: bytes) -> Vocabulary:
        """Read gtslam's binary format (:meth:`to_bytes`).

        Raises
        ------
        FormatError
            The bytes are truncated, corrupt (checksum mismatch), inconsistent or of a newer
            format version.
        """
        return cls(_core.Vocabulary.from_bytes(bytes(data)))

    @classmethod
    def from_dbow2_yaml(cls, text: str | bytes) -> Vocabulary:
        """Parse a DBoW2 vocabulary from its OpenCV YAML text (``TemplatedVocabulary::save``).

        Raises
        ------
        FormatError
            Not a DBoW2 vocabulary, malformed, or a scoring or weighting other than L1 / TF-IDF.
        """
        if isinstance(text, bytes):
            try:
                text = text.decode("utf-8")
            except UnicodeDecodeError as error:
                raise FormatError(
                    "neither gtslam's binary vocabulary format nor DBoW2 YAML text"
                ) from error
        return cls(_core.Vocabulary.from_dbow2_yaml(text))

    def to_bytes(self) -> bytes:
        """The vocabulary in gtslam's binary format: magic ``GTSLVOC\\0``, format version, k, L,
        weighting and scoring codes, the nodes (parent, descriptor), the words (node, IDF
        weight) and a checksum; see the Rust crate ``gtslam_place`` for the layout."""
        return self._core.to_bytes()

    @property
    def k(self) -> int:
        """Branching factor."""
        return self._core.k

    @property
    def levels(self) -> int:
        """Depth below the root."""
        return self._core.levels

    @property
    def words(self) -> int:
        """Number of words (leaves)."""
        return self._core.words

    def transform(self, descriptors: NDArray[np.uint8]) -> BowVector:
        """The TF-IDF bag-of-words vector of a frame's ``(N, 32)`` uint8 descriptors.

        Each descriptor descends the tree to the closest child (Hamming distance, the first
        child winning ties) down to a word and adds that word's IDF weight; stop words are
        skipped and the vector is L1-normalised (DBoW2's ``transform``).
        """
        return _vector(descriptors, self._core)

    def score(self, a: BowVector | NDArray[np.uint8], b: BowVector | NDArray[np.uint8]) -> float:
        """DBoW2's L1 score ``1 - ½‖a - b‖₁`` in [0, 1] of two vectors or descriptor sets.

        For L1-normalised vectors this is ``sum(min(a_i, b_i))`` over the shared words: 1 for
        identical vectors, 0 when no word is shared.
        """
        va, vb = _vector(a, self._core), _vector(b, self._core)
        return _core.Vocabulary.score(va.words, va.weights, vb.words, vb.weights)

    def tree(self) -> VocabularyTree:
        """The tree in DBoW2's layout (nodes breadth first), e.g. to write a DBoW2 file."""
        return VocabularyTree(*self._core.tree())

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Vocabulary):
            return NotImplemented
        return self._core == other._core

    def __repr__(self) -> str:
        return f"Vocabulary(k={self.k}, levels={self.levels}, words={self.words})"


class PlaceDatabase:
    """An inverted-index database of frames' bag-of-words vectors over one vocabulary.

    Each word keeps the list of entries that contain it, so a query only walks the lists of its
    own words. Safe to share between threads (adds are serialised, queries run concurrently);
    ``add`` and ``query`` release the GIL. To add a frame and query with it (as the authors do),
    transform it once with :meth:`Vocabulary.transform` and pass the :class:`BowVector` to both.

    Parameters
    ----------
    vocabulary : Vocabulary
        The vocabulary every added and queried frame is transformed with.
    """

    __slots__ = ("_core",)

    def __init__(self, vocabulary: Vocabulary) -> None:
        self._core = _core.PlaceDatabase(vocabulary._core)

    @property
    def vocabulary(self) -> Vocabulary:
        """The vocabulary of this database."""
        return Vocabulary(self._core.vocabulary)

    def add(self, descriptors: NDArray[np.uint8] | BowVector) -> int:
        """Add a frame, given as ``(N, 32)`` uint8 descriptors or as a vector of this
        vocabulary; returns its entry id (0, 1, 2, ... in the order of adding)."""
        if isinstance(descriptors, BowVector):
            return self._core.add_bow(descriptors.words, descriptors.weights)
        return self._core.add(descriptors)

    def query(
        self,
        descriptors: NDArray[np.uint8] | BowVector,
        top_k: int | None = 10,
        min_score: float = 0.0,
        exclude_last: int = 0,
    ) -> list[tuple[int, float]]:
        """The stored frames most similar to a frame, best first.

        Parameters
        ----------
        descriptors : ndarray of uint8, shape (N, 32), or BowVector
            The query frame.
        top_k : int or None
            Most results returned; None returns every entry that passes ``min_score``.
        min_score : float
            Smallest score returned (the authors use 0.1). Entries sharing no word with the
            query are never returned.
        exclude_last : int
            Leave out the ``exclude_last`` most recently added entries (e.g. the frame itself
            and its neighbours in time).

        Returns
        -------
        list of (int, float)
            ``(entry id, L1 score)`` pairs, by decreasing score, equal scores by increasing id.
        """
        if isinstance(descriptors, BowVector):
            return self._core.query_bow(
                descriptors.words, descriptors.weights, top_k, min_score, exclude_last
            )
        return self._core.query(descriptors, top_k, min_score, exclude_last)

    def to_bytes(self) -> bytes:
        """The database in gtslam's binary format, self-contained: it embeds the vocabulary's
        bytes, then every word's posting list, then a checksum."""
        return self._core.to_bytes()

    @classmethod
    def from_bytes(cls, data: bytes) -> PlaceDatabase:
        """Read :meth:`to_bytes` output; the result answers queries identically.

        Raises
        ------
        FormatError
            The bytes are truncated, corrupt, inconsistent or of a newer format version.
        """
        database = cls.__new__(cls)
        database._core = _core.PlaceDatabase.from_bytes(bytes(data))
        return database

    def __len__(self) -> int:
        return len(self._core)

    def __repr__(self) -> str:
        return f"PlaceDatabase({len(self)} entries, {self.vocabulary!r})"
