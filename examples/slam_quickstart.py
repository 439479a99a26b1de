"""The README's SLAM quick start: map the tiny synthetic set with KLD and score it."""

from __future__ import annotations

import gtslam
from gtslam.metrics import position_rmse_m
from gtslam.synthetic import generate_dataset

dataset = generate_dataset("demo-data", preset="tiny", seed=0, overwrite=True, progress=False)
slam = gtslam.Slam(gtslam.Config.default("kld"), camera=dataset.camera)
for session in dataset.sessions:
    slam.new_session(session.session)
    for frame in session:  # ground-truth prior on each session's first frame, as the paper
        slam.insert_frame(frame.image(), prior=frame.pose if frame.index == 0 else None)
truth = {s.session: s.poses() for s in dataset.sessions}
print(f"position RMSE, final graph: {position_rmse_m(slam.poses(), truth):.3f} m")
