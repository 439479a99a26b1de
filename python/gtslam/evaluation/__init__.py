"""The paper's evaluation (docs/method.md §7) and more, as ``gtslam evaluate`` runs it.

:func:`gtslam.evaluation.pipeline.evaluate` runs methods over a dataset (in worker processes),
then scores and plots the runs from their files: accuracy (:mod:`.accuracy`), loop-closure
labelling by ground truth (:mod:`.loops`), KLD wear maps (:mod:`.wear`), the timing profile
(:mod:`.timing`), figures (:mod:`.plots`) and ``report.md`` (:mod:`.report`). Each module reads
runs through :mod:`.rundata`.
"""

from __future__ import annotations
