#!/usr/bin/env python3
"""Download the paper's real dataset: ``python data_fetch.py DEST [--revision REV]``.

What it downloads: the Hugging Face dataset ``khartrise/multi-session-ground-texture-data``
(https://huggingface.co/datasets/khartrise/multi-session-ground-texture-data), recorded by the
paper's authors: 5 sessions (``path0_meters.txt`` ... ``path4_meters.txt``) of 225-249 RGB
images each, 1266x711 pixels, of a carpet floor seen by a downward-facing camera about 0.72 m
high, with tape added to the floor between sessions; the robot's motion-capture ground-truth
pose for every image (in the path files); ``camera_matrix.txt`` and ``camera_pose.txt``; and
the authors' DBoW2 vocabulary ``vocabulary.bow``. Size: the decoded images total about 3.1 GB
(the authors' pickle of them is 3,146,205,899 bytes); the compressed image files on the Hub are
smaller, but their exact download size has not been measured here, so plan for a few GB.

How: ``huggingface_hub.snapshot_download`` into DEST, first the path and camera files, then the
images they list. Interrupted downloads resume when rerun, and a complete DEST opens offline.
``--revision`` pins a branch, tag or commit (default: ``gtslam.fetch.DATASET_REVISION``; a
pinned commit gives the same bytes every time; huggingface_hub checks each file's size).
Afterwards the layout is checked with ``gtslam.Dataset.open`` and the sessions and
frame counts are printed; ``--verify`` also decodes every image. Offline, or when the files
are not in the expected layout, it prints one paragraph saying why and exits with status 1.
``--synthetic`` writes the paper-preset synthetic dataset instead (no network).

Needs gtslam installed (``pip install .`` in this checkout); this is the same code as
``gtslam fetch DEST`` (``gtslam fetch --help`` lists every option).
"""

from __future__ import annotations

import sys

from gtslam.cli import main

if __name__ == "__main__":
    sys.exit(main(["fetch", *sys.argv[1:]]))
