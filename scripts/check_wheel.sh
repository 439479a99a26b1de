#!/usr/bin/env bash
# Builds the release wheel, installs it into a fresh virtual environment with no Rust toolchain
# reachable (cargo/rustc off PATH, CARGO_HOME/RUSTUP_HOME pointing nowhere) and calls every
# kernel once from outside the source tree.
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(mktemp -d)
python3 -m venv "$out/build"
"$out/build/bin/pip" install --quiet "maturin==1.16.0"
"$out/build/bin/maturin" build --release --out "$out/dist"
python=$(python3 -c 'import sys; print(sys.executable)')
clean_env=(env -i HOME="$HOME" PATH=/usr/bin:/bin CARGO_HOME=/nonexistent RUSTUP_HOME=/nonexistent)
"${clean_env[@]}" "$python" -m venv "$out/venv"
if "${clean_env[@]}" PATH="$out/venv/bin:/usr/bin:/bin" bash -c 'command -v cargo || command -v rustc'; then
    echo "a Rust toolchain is still reachable; the check would prove nothing" >&2
    exit 1
fi
"${clean_env[@]}" "$out/venv/bin/pip" install --quiet "$out"/dist/gtslam-*.whl
cd "$out"
"${clean_env[@]}" "$out/venv/bin/python" - <<'PY'
import numpy as np
import gtslam

rng = np.random.default_rng(0)
image = rng.integers(0, 256, (711, 1266, 3), dtype=np.uint8)
assert gtslam.histograms(image).shape == (3, 256)
acc = gtslam.HistogramAccumulator()
acc.add(image)
assert abs(gtslam.kld_score(image, acc)) < 1e-12
assert 0.5 <= gtslam.jih_score(image[..., 0], image[..., 1]) <= 1.0
K = np.array([[920.0, 0, 633], [0, 920, 355.5], [0, 0, 1]])
T_RC = np.eye(4)
T_RC[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
T_RC[2, 3] = 0.72
poly = gtslam.footprint(K, T_RC, 1266, 711)
assert abs(gtslam.overlap_area(poly, poly) - 0.99 * 0.556) < 0.01
points = rng.normal(size=(100, 2))
est = gtslam.estimate_transform(points, points)
assert np.allclose(est.pose, 0.0, atol=1e-12)
print("wheel OK:", gtslam.__file__, gtslam.__version__)
PY
