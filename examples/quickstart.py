"""The README's quick start: render a tiny synthetic set and call the kernels on it."""

from __future__ import annotations

import gtslam
import numpy as np
from gtslam.synthetic import generate_dataset

dataset = generate_dataset("demo-data", preset="tiny", seed=0, overwrite=True)
camera, sessions = dataset.camera, dataset.sessions
baseline = gtslam.HistogramAccumulator()  # session 0's pooled histograms
for frame in sessions[0]:
    baseline.add(frame.image())
last = sessions[-1][0].image()
print("KLD of a last-session frame:", gtslam.kld_score(last, baseline))
poly = camera.footprint()  # (4, 2) floor polygon, robot frame [m]
print("footprint area [m²]:", gtslam.overlap_area(poly, poly))
p_b = np.random.default_rng(0).uniform(-0.5, 0.5, (200, 2))
p_a = p_b @ np.array([[0.0, -1.0], [1.0, 0.0]]).T + (0.1, 0.2)  # rotate 90°, shift
pose, cov = gtslam.estimate_transform(p_a, p_b, loss="cauchy", c=1.0, sigma_m=0.005)
print("pose of b in a (x, y, theta):", np.round(pose, 6))
