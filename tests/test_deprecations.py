"""Renamed public names keep working for one release, with a DeprecationWarning naming the
replacement (CHANGELOG.md)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from gtslam import Dataset
from gtslam.features import extract_features
from gtslam.methods import METHODS
from gtslam.se2 import between, transform_points, transform_polygons


def test_features_points_is_points_m(tiny_dataset: Dataset) -> None:
    features = extract_features(tiny_dataset.sessions[0][0].image(), tiny_dataset.camera)
    with pytest.warns(DeprecationWarning, match="use points_m"):
        points = features.points
    assert points is features.points_m


def test_config_methods_is_the_method_table() -> None:
    import gtslam.config

    with pytest.warns(DeprecationWarning, match=r"tuple\(gtslam.methods.METHODS\)"):
        names = gtslam.config.METHODS
    assert names == tuple(METHODS)


def test_moved_pose_helpers_are_the_se2_ones() -> None:
    import gtslam.evaluation.loops as loops
    import gtslam.synthetic.trajectory as trajectory

    pose_a, pose_b = np.array([0.3, -0.2, 0.4]), np.array([1.0, 0.5, -2.9])
    polygon = np.array([[0.0, 0.0], [0.2, 0.0], [0.2, 0.1]])
    with pytest.warns(DeprecationWarning, match=r"gtslam.se2.between"):
        relative_pose = loops.relative_pose
    np.testing.assert_array_equal(relative_pose(pose_a, pose_b), between(pose_a, pose_b))
    with pytest.warns(DeprecationWarning, match=r"transform_points"):
        world_footprint = loops.world_footprint
    np.testing.assert_array_equal(
        world_footprint(polygon, pose_a), transform_points(pose_a, polygon)
    )
    with pytest.warns(DeprecationWarning, match=r"transform_polygons"):
        footprints_in_world = trajectory.footprints_in_world
    np.testing.assert_array_equal(
        footprints_in_world(polygon, pose_a[None]), transform_polygons(polygon, pose_a[None])
    )
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        _ = loops.nothing  # type: ignore[attr-defined]


def test_front_end_names_are_exported_lazily() -> None:
    code = (
        "import sys, gtslam\n"
        "assert 'cv2' not in sys.modules\n"
        "import gtslam.features as f, gtslam.matching as m\n"
        "assert gtslam.extract_features is f.extract_features\n"
        "assert gtslam.match_features is m.match_features\n"
        "assert gtslam.Features is f.Features\n"
        "names = {'extract_features', 'match_features', 'Features'}\n"
        "print(sorted(names - set(gtslam.__all__)))"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    assert out.stdout.strip() == "[]"
