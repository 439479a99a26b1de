"""Precision@5 of bag-of-words place recognition on a dataset with ground truth.

    python benches/python/place_precision.py DATASET [--train-sessions 0] [--k 9] [--levels 5]

Every frame queries a database of all frames; its top 5 results from *other* sessions are
judged by ground truth: a true revisit is a frame whose footprint on the floor (the camera's
footprint moved by the frame's pose) overlaps the query's. Queries without any true revisit in
another session are skipped. Chance level is the share of cross-session pairs that overlap.
On the small synthetic preset (``gtslam synth DATA --preset small --seed 0``) this is what
``benches/RESULTS.md`` records.
"""

from __future__ import annotations

import argparse

import gtslam
import numpy as np
from gtslam.features import extract_features
from gtslam.place import PlaceDatabase, Vocabulary
from gtslam.se2 import transform_polygons
from tqdm import tqdm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset")
    parser.add_argument("--train-sessions", default="0", help="comma-separated (default: 0)")
    parser.add_argument("--k", type=int, default=9)
    parser.add_argument("--levels", type=int, default=5)
    args = parser.parse_args()

    dataset = gtslam.Dataset.open(args.dataset)
    frames = list(dataset.frames())
    features = [extract_features(f.image(), dataset.camera) for f in tqdm(frames, unit="frame")]
    session = np.array([f.session for f in frames])
    train = {int(s) for s in args.train_sessions.split(",")}
    vocabulary = Vocabulary.train(
        [f.descriptors for f, s in zip(features, session, strict=True) if s in train],
        k=args.k,
        levels=args.levels,
    )
    database = PlaceDatabase(vocabulary)
    for f in features:
        database.add(f.descriptors)

    poses = np.array([f.pose for f in frames])
    polygons = transform_polygons(dataset.camera.footprint(), poses)
    overlaps = np.array([gtslam.overlap_areas(p, polygons) > 0 for p in polygons])
    other = session[:, None] != session[None, :]
    precisions = []
    for q, f in enumerate(features):
        if not (overlaps[q] & other[q]).any():
            continue
        hits = [i for i, _ in database.query(f.descriptors, top_k=None) if other[q, i]][:5]
        precisions.append(float(np.mean(overlaps[q, hits])) if hits else 0.0)
    print(f"{vocabulary!r} trained on sessions {sorted(train)}")
    print(f"cross-session precision@5 = {np.mean(precisions):.3f} over {len(precisions)} queries")
    print(f"chance level = {overlaps[other].mean():.3f}")


if __name__ == "__main__":
    main()
