"""Kernels whose cost is bounded and that Ctrl-C interrupts (issue 23, item 12): a polygon's
vertex count is bounded, since convex clipping costs the product of the two counts, and the
batched kernels check for signals between chunks."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from gtslam import overlap_area, overlap_areas


def _circle(n: int) -> np.ndarray:
    angles = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([np.cos(angles), np.sin(angles)])


def test_polygons_beyond_the_vertex_limit_are_refused() -> None:
    largest = _circle(1024)
    assert overlap_area(largest, largest) == pytest.approx(np.pi, rel=1e-4)
    for n in (1025, 100_000):
        with pytest.raises(ValueError, match=f"at most 1024 vertices .* got {n}"):
            overlap_area(largest, _circle(n))
    with pytest.raises(ValueError, match="poly: a polygon may have at most 1024 vertices"):
        overlap_areas(_circle(2000), largest[None])


def test_a_batch_run_in_chunks_names_the_bad_polygon_and_keeps_the_order() -> None:
    largest = _circle(1024)
    polys = np.stack([largest * (1 + k / 10) for k in range(6)])
    areas = overlap_areas(largest, polys)
    np.testing.assert_allclose(areas, overlap_area(largest, largest), rtol=1e-12)
    polys[4, :2] = polys[4, 1::-1]  # two vertices swapped: not convex
    with pytest.raises(ValueError, match=r"polys\[4\]: the polygon is not convex"):
        overlap_areas(largest, polys)


_INTERRUPTED = textwrap.dedent(
    """
    import signal
    import sys
    import numpy as np
    from gtslam import _core, overlap_areas

    # Python's own Ctrl-C handler, even when started from a shell that ignores SIGINT in its
    # background jobs (a child inherits the ignored disposition, and Python keeps it).
    signal.signal(signal.SIGINT, signal.default_int_handler)

    rng = np.random.default_rng(0)
    if sys.argv[1] == "overlap_areas":  # about 4 ms a pair: more than a minute in all
        angles = np.linspace(0.0, 2 * np.pi, 1024, endpoint=False)
        circle = np.column_stack([np.cos(angles), np.sin(angles)])
        polys = np.broadcast_to(circle, (20_000, 1024, 2))
        print("ready", flush=True)
        overlap_areas(circle, polys)
    else:  # 9 * 10^10 Hamming distances: minutes
        query = rng.integers(0, 256, (300_000, 32), dtype=np.uint8)
        train = rng.integers(0, 256, (300_000, 32), dtype=np.uint8)
        print("ready", flush=True)
        _core.match_ratio(query, train, 0.8)
    print("finished", flush=True)
    """
)


@pytest.mark.parametrize("kernel", ["overlap_areas", "match_ratio"])
def test_ctrl_c_interrupts_a_long_batch(kernel: str) -> None:
    process = subprocess.Popen(
        [sys.executable, "-c", _INTERRUPTED, kernel],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert process.stdout is not None
    assert process.stdout.readline().strip() == "ready"
    time.sleep(1.0)  # the batch has begun
    process.send_signal(signal.SIGINT)
    try:
        out, err = process.communicate(timeout=30)  # the whole batch takes minutes
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        pytest.fail(f"{kernel} ignored Ctrl-C")
    assert "KeyboardInterrupt" in err
    assert "finished" not in out
