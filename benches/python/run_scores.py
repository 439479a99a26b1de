"""The evaluation's scores of one run, for the benchmark scripts: the run's files written to a
fresh folder and scored as ``gtslam evaluate`` scores them."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from gtslam.dataset import Dataset
from gtslam.evaluation.accuracy import metrics
from gtslam.evaluation.rundata import RunData, ground_truth
from gtslam.runner import RunResult, write_outputs


def scored_run(result: RunResult, dataset: Dataset, out: Path) -> dict[str, Any]:
    """Write ``result`` into ``out`` (replaced) and return its row of the evaluation's
    metrics: ``rmse_mm`` (per-session snapshots), ``located`` [%] and ``steps`` (the odometry
    steps against the truth, :func:`gtslam.evaluation.steps.odometry_steps`)."""
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    write_outputs(out, result)
    document = metrics([RunData.read(out)], ground_truth(dataset))
    name = next(iter(document["position_rmse_m"]))
    return {
        "rmse_mm": 1000 * document["position_rmse_m"][name],
        "located": 100 * document["located"][name],
        "steps": document["odometry_steps"][name],
    }
