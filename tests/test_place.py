"""Bag-of-words place recognition: vocabulary training, TF-IDF/L1 scoring against a plain-NumPy
reference, the inverted-index database, the binary formats, DBoW2 YAML import and ranking of
true revisits on a synthetic multi-session floor."""

from __future__ import annotations

import dataclasses
import gzip
import threading
from pathlib import Path

import cv2
import gtslam
import numpy as np
import pytest
from gtslam.cli import main
from gtslam.features import extract_features
from gtslam.place import BowVector, FormatError, PlaceDatabase, Vocabulary, VocabularyTree
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from reference import bow_transform_ref, l1_score_ref

Images = list[NDArray[np.uint8]]


def clustered_images(seed: int, images: int = 24, per_image: int = 60) -> Images:
    """Descriptor sets with place structure: 40 random prototypes, each image drawing around 8
    of them with about 6 % of the bits flipped, so words are shared by some images only."""
    rng = np.random.default_rng(seed)
    prototypes = rng.integers(0, 256, (40, 32), dtype=np.uint8)
    result = []
    for _ in range(images):
        chosen = prototypes[rng.choice(40, size=8, replace=False)]
        rows = chosen[rng.integers(0, 8, per_image)]
        flips = np.packbits(rng.random((per_image, 256)) < 0.06, axis=1)
        result.append(rows ^ flips)
    return result


IMAGES = clustered_images(1)
#: Scores are sums of weights in units of 2^-31, each off by less than one unit: within this
#: of the real-valued L1 score for up to 1 000 shared words.
SCORE_ATOL = 1000 * 2.0**-31
VOCABULARY = Vocabulary.train(IMAGES, k=4, levels=3, seed=0)
TREE = VOCABULARY.tree()


def reference_vector(tree: VocabularyTree, descriptors: NDArray[np.uint8]) -> dict[int, float]:
    """The reference TF-IDF vector, keyed by leaf node id."""
    return bow_transform_ref(
        tree.node_ids, tree.parent_ids, tree.weights, tree.descriptors, descriptors
    )


def by_node(tree: VocabularyTree, vector: BowVector) -> dict[int, float]:
    """``vector`` keyed by leaf node id instead of word id."""
    leaf = dict(zip(tree.word_ids.tolist(), tree.word_node_ids.tolist(), strict=True))
    return {leaf[w]: x for w, x in vector.as_dict().items()}


# --- training -------------------------------------------------------------------------------
def test_training_is_reproducible_for_a_seed() -> None:
    again = Vocabulary.train(IMAGES, k=4, levels=3, seed=0)
    assert again == VOCABULARY
    assert again.to_bytes() == VOCABULARY.to_bytes()
    other = Vocabulary.train(IMAGES, k=4, levels=3, seed=1)
    assert other != VOCABULARY  # k-means++ seeding differs, so the centres do


def test_tree_respects_k_levels_and_dbow2_layout() -> None:
    tree = TREE
    assert (VOCABULARY.k, VOCABULARY.levels) == (4, 3)
    m = len(tree.node_ids)
    assert np.array_equal(tree.node_ids, np.arange(1, m + 1))
    parent = dict(zip(tree.node_ids.tolist(), tree.parent_ids.tolist(), strict=True))
    fan_out = np.bincount(tree.parent_ids, minlength=m + 1)
    assert fan_out.max() <= 4
    depth = {0: 0}
    for node in tree.node_ids.tolist():  # breadth first: parents come first
        depth[node] = depth[parent[node]] + 1
    assert max(depth.values()) <= 3
    leaves = {n for n in tree.node_ids.tolist() if fan_out[n] == 0}
    assert set(tree.word_node_ids.tolist()) == leaves
    assert np.array_equal(np.sort(tree.word_ids), np.arange(VOCABULARY.words))
    inner = np.isin(tree.node_ids, tree.word_node_ids, invert=True)
    assert np.all(tree.weights[inner] == 0)


def test_idf_weights_are_log_image_frequencies() -> None:
    tree = TREE
    ones = tree._replace(weights=np.ones_like(tree.weights))
    containing: dict[int, int] = {}
    for image in IMAGES:
        for leaf in reference_vector(ones, image):
            containing[leaf] = containing.get(leaf, 0) + 1
    row = {node: i for i, node in enumerate(tree.node_ids.tolist())}
    for leaf in tree.word_node_ids.tolist():
        expected = np.log(len(IMAGES) / containing[leaf])
        assert tree.weights[row[leaf]] == pytest.approx(expected, rel=1e-14, abs=1e-15)


# --- transform and score --------------------------------------------------------------------
def test_transform_matches_the_numpy_reference(rng: np.random.Generator) -> None:
    queries = [*IMAGES[:5], rng.integers(0, 256, (50, 32), dtype=np.uint8), IMAGES[3][:1]]
    for descriptors in queries:
        vector = VOCABULARY.transform(descriptors)
        assert vector.words.dtype == np.uint32
        assert vector.weights.dtype == np.float64
        assert np.all(np.diff(vector.words.astype(np.int64)) > 0)
        expected = reference_vector(TREE, descriptors)
        got = by_node(TREE, vector)
        assert got.keys() == expected.keys()
        for node, weight in expected.items():
            assert got[node] == pytest.approx(weight, rel=1e-12)
        assert vector.weights.sum() == pytest.approx(1.0, abs=1e-12)


def test_transform_of_nothing_is_empty() -> None:
    empty = VOCABULARY.transform(np.empty((0, 32), dtype=np.uint8))
    assert len(empty) == 0
    assert VOCABULARY.score(empty, IMAGES[0]) == 0.0


def test_score_matches_the_numpy_reference() -> None:
    for i, j in [(0, 1), (0, 0), (2, 7), (5, 11), (3, 23)]:
        a, b = IMAGES[i], IMAGES[j]
        expected = l1_score_ref(reference_vector(TREE, a), reference_vector(TREE, b))
        assert VOCABULARY.score(a, b) == pytest.approx(expected, abs=SCORE_ATOL)
        assert VOCABULARY.score(b, a) == VOCABULARY.score(a, b)
        va, vb = VOCABULARY.transform(a), VOCABULARY.transform(b)
        assert VOCABULARY.score(va, vb) == VOCABULARY.score(a, b)
    assert VOCABULARY.score(IMAGES[4], IMAGES[4]) == pytest.approx(1.0, abs=SCORE_ATOL)


def test_score_of_disjoint_vectors_is_zero() -> None:
    a = BowVector(np.array([0, 2], np.uint32), np.array([0.5, 0.5]))
    b = BowVector(np.array([1, 3], np.uint32), np.array([0.25, 0.75]))
    assert VOCABULARY.score(a, b) == 0.0
    c = BowVector(np.array([2, 3], np.uint32), np.array([0.9, 0.1]))
    assert VOCABULARY.score(a, c) == pytest.approx(0.5)  # min(0.5, 0.9)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.integers(0, len(IMAGES) - 1), min_size=1, max_size=4),
    st.lists(st.integers(0, len(IMAGES) - 1), min_size=1, max_size=4),
    st.integers(1, 60),
)
def test_score_is_in_unit_interval_and_matches_reference(
    left: list[int], right: list[int], rows: int
) -> None:
    a = np.vstack([IMAGES[i][:rows] for i in left])
    b = np.vstack([IMAGES[i][:rows] for i in right])
    score = VOCABULARY.score(a, b)
    assert 0.0 <= score <= 1.0
    expected = l1_score_ref(reference_vector(TREE, a), reference_vector(TREE, b))
    assert score == pytest.approx(expected, abs=SCORE_ATOL)


def test_malformed_vectors_are_rejected() -> None:
    good = np.array([0.5, 0.5])
    with pytest.raises(ValueError, match="strictly increasing"):
        VOCABULARY.score(BowVector(np.array([3, 1], np.uint32), good), IMAGES[0])
    with pytest.raises(ValueError, match="sum to 1"):
        VOCABULARY.score(BowVector(np.array([1, 3], np.uint32), good * 3), IMAGES[0])
    with pytest.raises(TypeError, match="uint32"):
        VOCABULARY.score(BowVector(np.array([1, 3]), good), IMAGES[0])  # type: ignore[arg-type]
    database = PlaceDatabase(VOCABULARY)
    foreign = BowVector(np.array([VOCABULARY.words], np.uint32), np.array([1.0]))
    with pytest.raises(ValueError, match="outside a vocabulary"):
        database.add(foreign)


# --- database -------------------------------------------------------------------------------
def filled_database(images: Images = IMAGES) -> PlaceDatabase:
    database = PlaceDatabase(VOCABULARY)
    for i, image in enumerate(images):
        assert database.add(image) == i
    return database


def brute_force(
    query: NDArray[np.uint8], top_k: int | None, min_score: float, exclude_last: int
) -> list[tuple[int, float]]:
    """Every stored image scored one by one, filtered and sorted as the query promises."""
    stored = IMAGES[: len(IMAGES) - exclude_last] if exclude_last else IMAGES
    scored = [(i, VOCABULARY.score(query, image)) for i, image in enumerate(stored)]
    kept = [(i, s) for i, s in scored if s > 0 and s >= min_score]
    kept.sort(key=lambda hit: (-hit[1], hit[0]))
    return kept if top_k is None else kept[:top_k]


@pytest.mark.parametrize(
    ("top_k", "min_score", "exclude_last"),
    [(10, 0.0, 0), (None, 0.0, 0), (3, 0.2, 0), (5, 0.0, 7), (None, 0.35, 20), (1, 0.0, 23)],
)
def test_query_equals_brute_force_scoring(
    top_k: int | None, min_score: float, exclude_last: int
) -> None:
    database = filled_database()
    for q in (0, 9, 23):
        hits = database.query(IMAGES[q], top_k, min_score, exclude_last)
        assert hits == brute_force(IMAGES[q], top_k, min_score, exclude_last)
    assert database.query(IMAGES[0], exclude_last=len(IMAGES)) == []
    assert database.query(IMAGES[0], top_k=0) == []


def test_a_stored_frame_finds_itself_first() -> None:
    database = filled_database()
    assert len(database) == len(IMAGES)
    for i, image in enumerate(IMAGES):
        best, score = database.query(image, top_k=1)[0]
        assert best == i
        assert score == pytest.approx(1.0, abs=SCORE_ATOL)


def test_vectors_and_descriptors_are_interchangeable() -> None:
    by_descriptors = filled_database()
    by_vectors = PlaceDatabase(VOCABULARY)
    for image in IMAGES:
        by_vectors.add(VOCABULARY.transform(image))
    for image in IMAGES[:4]:
        vector = VOCABULARY.transform(image)
        assert by_vectors.query(vector, top_k=None) == by_descriptors.query(image, top_k=None)


def test_concurrent_adds_and_queries_are_consistent() -> None:
    database = PlaceDatabase(VOCABULARY)
    ids: list[int] = []
    lock = threading.Lock()

    def work(image: NDArray[np.uint8]) -> None:
        entry = database.add(image)
        database.query(image)
        with lock:
            ids.append(entry)

    threads = [threading.Thread(target=work, args=(image,)) for image in IMAGES]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(ids) == list(range(len(IMAGES)))
    serial = filled_database()
    for image in IMAGES[:3]:
        hits = database.query(image, top_k=None)
        # Entry ids depend on the thread order; the multiset of scores does not.
        assert sorted(s for _, s in hits) == sorted(s for _, s in serial.query(image, top_k=None))


# --- formats --------------------------------------------------------------------------------
def test_vocabulary_round_trips(tmp_path: Path) -> None:
    back = Vocabulary.from_bytes(VOCABULARY.to_bytes())
    path = tmp_path / "vocabulary.bow"
    VOCABULARY.save(path)
    loaded = Vocabulary.load(path)
    assert back == VOCABULARY == loaded
    assert not (tmp_path / "vocabulary.bow.tmp").exists()
    for image in IMAGES[:6]:
        expected = VOCABULARY.transform(image)
        for vocabulary in (back, loaded):
            got = vocabulary.transform(image)
            assert np.array_equal(got.words, expected.words)
            assert np.array_equal(got.weights, expected.weights)


def test_database_round_trip_gives_identical_queries() -> None:
    database = filled_database(IMAGES[:20])
    back = PlaceDatabase.from_bytes(database.to_bytes())
    assert len(back) == 20
    assert back.vocabulary == VOCABULARY
    for image in IMAGES:
        for args in [(10, 0.0, 0), (None, 0.1, 3)]:
            assert back.query(image, *args) == database.query(image, *args)
    assert back.add(IMAGES[20]) == 20 == database.add(IMAGES[20])
    assert back.to_bytes() == database.to_bytes()


@pytest.mark.parametrize("kind", ["vocabulary", "database"])
def test_truncated_or_corrupt_bytes_raise_format_error(kind: str, rng: np.random.Generator) -> None:
    read = Vocabulary.from_bytes if kind == "vocabulary" else PlaceDatabase.from_bytes
    data = VOCABULARY.to_bytes() if kind == "vocabulary" else filled_database().to_bytes()
    for n in [0, 4, 8, 12, 20, 100, len(data) // 2, len(data) - 8, len(data) - 1]:
        with pytest.raises(FormatError):
            read(data[:n])
    for position in rng.choice(len(data), 30, replace=False):
        corrupt = bytearray(data)
        corrupt[position] ^= 0x04
        with pytest.raises(FormatError):
            read(bytes(corrupt))
    with pytest.raises(FormatError):
        read(data + b"\0")
    other = filled_database().to_bytes() if kind == "vocabulary" else VOCABULARY.to_bytes()
    with pytest.raises(FormatError, match="not a gtslam"):
        read(other)
    assert issubclass(FormatError, gtslam.GtslamError)


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=300))
def test_arbitrary_bytes_never_crash(data: bytes) -> None:
    for read in (Vocabulary.from_bytes, PlaceDatabase.from_bytes, Vocabulary.from_dbow2_yaml):
        with pytest.raises(FormatError):
            read(data)


def test_load_rejects_files_of_neither_format(tmp_path: Path) -> None:
    cases = {
        "binary.bow": bytes(range(256)),
        "text.bow": b"just some text\n",
        "broken.bow.gz": b"\x1f\x8b" + b"\0" * 30,
        "other.yml": b"%YAML:1.0\n---\nsomething: 1\n",
    }
    for name, content in cases.items():
        path = tmp_path / name
        path.write_bytes(content)
        with pytest.raises(FormatError, match=name):
            Vocabulary.load(path)
    with pytest.raises(FileNotFoundError, match="missing"):
        Vocabulary.load(tmp_path / "missing.bow")


# --- DBoW2 ------------------------------------------------------------------------------------
def dbow2_yaml(
    tree: VocabularyTree, k: int, levels: int, scoring: int = 0, weighting: int = 0
) -> str:
    """A vocabulary as DBoW2's ``TemplatedVocabulary::save`` writes it through OpenCV 4: nodes
    in its stack order (children of a parent together, the last parent expanded first), inner
    nodes with weight 0, descriptors as 32 byte values each followed by a space."""
    children: dict[int, list[int]] = {}
    for node, parent in zip(tree.node_ids.tolist(), tree.parent_ids.tolist(), strict=True):
        children.setdefault(parent, []).append(node)
    row = {node: i for i, node in enumerate(tree.node_ids.tolist())}
    lines = [
        "%YAML:1.0",
        "---",
        "vocabulary:",
        f"   k: {k}",
        f"   L: {levels}",
        f"   scoringType: {scoring}",
        f"   weightingType: {weighting}",
        "   nodes:",
    ]
    stack = [0]
    while stack:
        parent = stack.pop()
        for child in children[parent]:
            i = row[child]
            weight = float(tree.weights[i])
            text = "".join(f"{b} " for b in tree.descriptors[i].tolist())
            lines.append(
                f"      - {{ nodeId:{child}, parentId:{parent}, weight:{weight!r},\n"
                f'          descriptor:"{text}" }}'
            )
            if child in children:
                stack.append(child)
    lines.append("   words:")
    for word, node in sorted(zip(tree.word_ids.tolist(), tree.word_node_ids.tolist(), strict=True)):
        lines.append(f"      - {{ wordId:{word}, nodeId:{node} }}")
    return "\n".join(lines) + "\n"


def opencv_yaml(tree: VocabularyTree, k: int, levels: int) -> str:
    """The same vocabulary written by OpenCV's own YAML emitter (cv2.FileStorage)."""
    storage = cv2.FileStorage("vocabulary.yml", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY)
    storage.startWriteStruct("vocabulary", cv2.FILE_NODE_MAP)
    for key, value in [("k", k), ("L", levels), ("scoringType", 0), ("weightingType", 0)]:
        storage.write(key, value)
    storage.startWriteStruct("nodes", cv2.FILE_NODE_SEQ)
    for node, parent, weight, descriptor in zip(
        tree.node_ids.tolist(),
        tree.parent_ids.tolist(),
        tree.weights.tolist(),
        tree.descriptors,
        strict=True,
    ):
        storage.startWriteStruct("", cv2.FILE_NODE_MAP | cv2.FILE_NODE_FLOW)
        storage.write("nodeId", node)
        storage.write("parentId", parent)
        storage.write("weight", weight)
        storage.write("descriptor", "".join(f"{b} " for b in descriptor.tolist()))
        storage.endWriteStruct()
    storage.endWriteStruct()
    storage.startWriteStruct("words", cv2.FILE_NODE_SEQ)
    for word, node in zip(tree.word_ids.tolist(), tree.word_node_ids.tolist(), strict=True):
        storage.startWriteStruct("", cv2.FILE_NODE_MAP | cv2.FILE_NODE_FLOW)
        storage.write("wordId", word)
        storage.write("nodeId", node)
        storage.endWriteStruct()
    storage.endWriteStruct()
    storage.endWriteStruct()
    text: str = storage.releaseAndGetString()
    return text


def test_reads_a_dbow2_yaml_vocabulary(tmp_path: Path) -> None:
    trained = Vocabulary.train(IMAGES, k=3, levels=2, seed=4)
    tree = trained.tree()
    text = dbow2_yaml(tree, 3, 2)
    path = tmp_path / "vocabulary.bow"
    path.write_text(text)
    # OpenCV reads the hand-written file as the YAML DBoW2 loads it from.
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    node = storage.getNode("vocabulary")
    assert node.getNode("k").real() == 3
    assert node.getNode("nodes").size() == len(tree.node_ids)
    storage.release()

    loaded = Vocabulary.load(path)
    assert (loaded.k, loaded.levels, loaded.words) == (3, 2, trained.words)
    assert loaded == trained  # the same tree, whatever the order DBoW2 lists nodes in
    gz = tmp_path / "vocabulary.yml.gz"
    gz.write_bytes(gzip.compress(text.encode()))
    assert Vocabulary.load(gz) == trained
    assert Vocabulary.from_dbow2_yaml(opencv_yaml(tree, 3, 2)) == trained

    # Scores against the plain-NumPy TF-IDF/L1 reference over the arrays written to the file.
    for i, j in [(0, 1), (2, 2), (4, 17), (8, 9)]:
        expected = l1_score_ref(
            reference_vector(tree, IMAGES[i]), reference_vector(tree, IMAGES[j])
        )
        assert loaded.score(IMAGES[i], IMAGES[j]) == pytest.approx(expected, abs=SCORE_ATOL)


def test_refuses_unsupported_dbow2_configurations() -> None:
    tree = Vocabulary.train(IMAGES, k=3, levels=2, seed=4).tree()
    with pytest.raises(FormatError, match="L2_NORM"):
        Vocabulary.from_dbow2_yaml(dbow2_yaml(tree, 3, 2, scoring=1))
    with pytest.raises(FormatError, match="BINARY"):
        Vocabulary.from_dbow2_yaml(dbow2_yaml(tree, 3, 2, weighting=3))
    with pytest.raises(FormatError, match="deeper than L"):
        Vocabulary.from_dbow2_yaml(dbow2_yaml(tree, 3, 1))
    text = dbow2_yaml(tree, 3, 2)
    with pytest.raises(FormatError):
        Vocabulary.from_dbow2_yaml(text[: len(text) // 2])


# --- argument checks ------------------------------------------------------------------------
def test_bad_arguments_raise_type_and_value_errors() -> None:
    with pytest.raises(TypeError, match="uint8"):
        Vocabulary.train([image.astype(np.int16) for image in IMAGES])
    with pytest.raises(ValueError, match=r"\(N, 32\)"):
        Vocabulary.train([image[:, :31] for image in IMAGES])
    with pytest.raises(ValueError, match="k must be"):
        Vocabulary.train(IMAGES, k=1)
    with pytest.raises(ValueError, match="levels must be"):
        Vocabulary.train(IMAGES, levels=0)
    with pytest.raises(ValueError, match="seed"):
        Vocabulary.train(IMAGES, seed=-1)
    with pytest.raises(ValueError, match="at least 2"):
        Vocabulary.train(IMAGES[:1])
    with pytest.raises(ValueError, match="no descriptors"):
        Vocabulary.train([np.empty((0, 32), np.uint8)] * 3)
    database = filled_database(IMAGES[:3])
    with pytest.raises(ValueError, match="top_k"):
        database.query(IMAGES[0], top_k=-1)
    with pytest.raises(ValueError, match="exclude_last"):
        database.query(IMAGES[0], exclude_last=-2)
    with pytest.raises(ValueError, match="min_score"):
        database.query(IMAGES[0], min_score=float("nan"))
    with pytest.raises(TypeError, match="uint8"):
        database.add([[0] * 32])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"\(N, 32\)"):
        VOCABULARY.transform(IMAGES[0].reshape(-1))
    strided = np.repeat(IMAGES[0], 2, axis=1)[:, ::2]  # a non-contiguous view
    assert np.array_equal(
        VOCABULARY.transform(strided).words, VOCABULARY.transform(IMAGES[0]).words
    )


# --- synthetic floor: ranking true revisits -------------------------------------------------
def test_database_ranks_true_revisits_above_other_frames() -> None:
    """Cross-session place recognition on a rendered multi-session floor.

    A 3.0 m x 2.4 m carpet floor with the paper's camera (1266x711, 0.72 m up), two sessions of
    16 frames, 20 % of the floor taped over before the second. The vocabulary is trained on
    session 0 only, as ``gtslam vocab`` does by default; every frame then queries the frames of
    the other session. A true revisit is a frame whose ground-truth footprint overlaps the
    query's. Chance level (the share of cross-session pairs that overlap) is 0.48 here and
    0.47-0.52 for seeds 0-4, which give precision@5 between 0.80 and 0.86; 0.70 lies five
    binomial standard errors (32 queries x 5 results) above chance, so this fails only if the
    ranking breaks.
    """
    from gtslam.se2 import transform_polygons
    from gtslam.synthetic import PRESETS, Scene

    preset = dataclasses.replace(
        PRESETS["small"], floor_m=(3.0, 2.4), frames=(16, 16), coverage=(0.0, 0.2)
    )
    scene = Scene(preset, seed=0)
    features, poses, sessions = [], [], []
    for session in range(2):
        for image, pose in scene.frames(session):
            features.append(extract_features(image, scene.camera))
            poses.append(pose)
            sessions.append(session)
    session_of = np.array(sessions)
    polygons = transform_polygons(scene.camera.footprint(), np.array(poses))
    overlaps = np.array([gtslam.overlap_areas(p, polygons) > 0 for p in polygons])
    other = session_of[:, None] != session_of[None, :]

    vocabulary = Vocabulary.train(
        [f.descriptors for f, s in zip(features, sessions, strict=True) if s == 0]
    )
    database = PlaceDatabase(vocabulary)
    for f in features:
        database.add(f.descriptors)
    precisions = []
    for q, f in enumerate(features):
        hits = [i for i, _ in database.query(f.descriptors, top_k=None) if other[q, i]][:5]
        if (overlaps[q] & other[q]).any():
            precisions.append(np.mean(overlaps[q, hits]) if hits else 0.0)
    chance = overlaps[other].mean()
    assert len(precisions) >= 24
    assert 0.4 < chance < 0.6
    assert np.mean(precisions) >= 0.70, (np.mean(precisions), chance)


# --- CLI ------------------------------------------------------------------------------------
def test_vocab_command_trains_from_a_dataset(tmp_path: Path) -> None:
    from gtslam.synthetic import generate_dataset

    dataset = generate_dataset(tmp_path / "data", preset="tiny", seed=0, progress=False)
    out = tmp_path / "vocabulary.bow"
    args = ["vocab", str(dataset.root), str(out), "--k", "5", "--levels", "3", "--no-progress"]
    assert main(args) == 0
    vocabulary = Vocabulary.load(out)
    assert (vocabulary.k, vocabulary.levels) == (5, 3)
    first = dataset.sessions[0][0]
    descriptors = extract_features(first.image(), dataset.camera).descriptors
    assert vocabulary.score(descriptors, descriptors) == pytest.approx(1.0)
    assert main([*args[:3], "--sessions", "0,7", "--no-progress"]) == 2
    with pytest.raises(SystemExit):
        main([*args[:3], "--sessions", "zero"])
