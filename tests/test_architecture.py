"""The package's shape: no import cycles, methods only as data, a small facade, light imports."""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from gtslam import Config, Dataset, MapError, Slam
from gtslam.cli import main
from gtslam.evaluation.names import label
from gtslam.graph import PoseGraph
from gtslam.methods import METHODS, Method, method
from gtslam.signals import NoSignal, SignalData, SignalTracker
from numpy.typing import NDArray

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "gtslam"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(path): path for path in PACKAGE.rglob("*.py")}
#: Modules that exist without a Python file (the Rust extension).
EXTENSIONS = {"gtslam._core"}


def _is_package(name: str) -> bool:
    return MODULES.get(name, Path()).name == "__init__.py"


def import_edges(name: str, tree: ast.AST) -> Iterator[str]:
    """Every gtslam module ``name`` imports, wherever the import stands (module level, inside
    functions, under ``TYPE_CHECKING``): ``from P import x`` is an edge to ``P.x`` when that is
    a module, else to ``P``."""
    known = MODULES.keys() | EXTENSIONS
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            targets = [
                f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in known else node.module
                for a in node.names
            ]
        else:
            continue
        yield from (t for t in targets if t in known and t != name)


def import_graph() -> dict[str, set[str]]:
    """The package's import graph, without a package's edges to its own submodules (a
    package ``__init__`` re-exporting them is not a cycle)."""
    graph: dict[str, set[str]] = {}
    for name, path in MODULES.items():
        edges = set(import_edges(name, ast.parse(path.read_text(encoding="utf-8"))))
        if _is_package(name):
            edges = {e for e in edges if not e.startswith(name + ".")}
        graph[name] = edges
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a path that starts and ends at the same module, or ``None``."""
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for succ in sorted(graph.get(node, ())):
            if state.get(succ) == 1:
                return [*stack[stack.index(succ) :], succ]
            if succ not in state and (cycle := visit(succ)) is not None:
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)) is not None:
            return cycle
    return None


def test_the_package_has_no_import_cycle() -> None:
    graph = import_graph()
    assert len(graph) > 50
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph) or [])


def test_the_cycle_finder_finds_cycles_of_every_kind_of_import() -> None:
    source = {
        "a": "from __future__ import annotations\nfrom gtslam import slam\n",
        "b": "def f():\n    import gtslam.records\n",
        "c": "if TYPE_CHECKING:\n    from gtslam.slam import Slam\n",
    }
    edges = {key: set(import_edges("x", ast.parse(text))) for key, text in source.items()}
    assert edges == {"a": {"gtslam.slam"}, "b": {"gtslam.records"}, "c": {"gtslam.slam"}}
    assert find_cycle({"p": {"q"}, "q": {"r"}, "r": {"p"}}) == ["p", "q", "r", "p"]
    assert find_cycle({"p": {"q"}, "q": set()}) is None


def _method_name_comparisons(tree: ast.AST) -> Iterator[int]:
    names = set(METHODS)

    def strings(node: ast.AST) -> Iterator[str]:
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            yield node.value
        elif isinstance(node, ast.Tuple | ast.List | ast.Set):
            for element in node.elts:
                yield from strings(element)

    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
            if any(text in names for operand in operands for text in strings(operand)):
                yield node.lineno


def test_no_module_but_the_method_table_compares_a_method_name() -> None:
    offenders = [
        f"{name}:{line}"
        for name, path in MODULES.items()
        if name != "gtslam.methods"
        for line in _method_name_comparisons(ast.parse(path.read_text(encoding="utf-8")))
    ]
    assert offenders == []
    assert list(_method_name_comparisons(ast.parse("m = x == 'kld' or y in ('jih', 1)"))) == [1, 1]


def test_the_facade_stays_small() -> None:
    # Wiring and one short method per public operation (400 until issue 16's localize).
    lines = (PACKAGE / "slam.py").read_text(encoding="utf-8").count("\n")
    assert lines <= 420, f"slam.py has {lines} lines"


def test_the_method_table_and_the_cli_parser_import_neither_opencv_nor_gtsam() -> None:
    code = (
        "import sys, gtslam.methods, gtslam.cli\n"
        "gtslam.cli.build_parser()\n"
        "print(sorted(m for m in ('cv2', 'gtsam') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    assert out.stdout.strip() == "[]"


def test_every_method_comes_from_the_table() -> None:
    assert tuple(METHODS) == (
        "odometry",
        "original-single",
        "original-many",
        "kld",
        "kld-gray",
        "overlap",
        "jih",
        "kld-overlap",
    )
    assert [m.name for m in METHODS.values() if not m.closes_loops] == ["odometry"]
    assert method("kld-gray").table_label == "KLD (Grayscale)"
    with pytest.raises(ValueError, match="unknown method 'nope'; choose one of odometry"):
        method("nope")


class _BrightnessTracker(SignalTracker):
    """The toy signal's state: a frame's score is its mean gray level / 255, and a loop's
    covariance is scaled by 1 + the score."""

    def add_frame(self, session: int, data: SignalData) -> float:
        counts = data[0]
        assert counts is not None
        levels = np.arange(256)
        return float((counts[0] * levels).sum() / counts[0].sum() / 255.0)

    def cov_scale(
        self, frame: int, session: int, candidate: int, cand_session: int, score: float
    ) -> float:
        return 1.0 + score


@dataclass(frozen=True, slots=True)
class _BrightnessSignal(NoSignal):
    @property
    def scores_frames(self) -> bool:
        return True

    def observe(self, image: NDArray[np.uint8]) -> SignalData:
        from gtslam.texture import histogram_counts

        return histogram_counts(image[:, :, :1].copy()), None

    def tracker(self, texture: object) -> SignalTracker:
        return _BrightnessTracker()


@pytest.fixture
def toy_method(monkeypatch: pytest.MonkeyPatch) -> Method:
    toy = Method("toy", "Toy", "Toy brightness", _BrightnessSignal())
    monkeypatch.setitem(METHODS, "toy", toy)
    return toy


def test_a_ninth_method_is_one_entry_and_one_signal_class(
    toy_method: Method, tiny_dataset: Dataset, tmp_path: Path
) -> None:
    config = Config.default("toy")
    assert config.policy is toy_method
    assert label("toy") == "Toy"
    assert label("toy@paper", table=True) == "Toy brightness [paper]"
    slam = Slam(config, tiny_dataset.camera)
    slam.new_session(0)
    session = tiny_dataset.sessions[0]
    for frame in session:
        slam.insert_frame(frame.image(), prior=frame.pose if frame.index == 0 else None)
    expected = [float(f.image()[:, :, 0].mean() / 255.0) for f in session]
    np.testing.assert_allclose([r.kld for r in slam.frames()], expected, rtol=1e-12)
    assert (
        main(["run", str(tiny_dataset.root), "--method", "toy", "--out", str(tmp_path / "r")]) == 0
    )
    assert (tmp_path / "r" / "poses.csv").read_text(encoding="utf-8").count("\n") == 37


#: The project's design notes outside the repository, which nothing in it may cite.
OUTSIDE_DOCS = ("ecosystem.md", "house-style.md", "synthetic-floors.md", "paper.tex")


def _tracked_text_files() -> list[Path]:
    root = PACKAGE.parents[1]
    names = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=root,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split()
    suffixes = {".py", ".pyi", ".rs", ".md", ".toml", ".cff", ".sh"}
    return [root / n for n in names if Path(n).suffix in suffixes and (root / n).is_file()]


def test_every_cited_section_of_the_method_resolves_to_a_heading() -> None:
    import re

    spec = (PACKAGE.parents[1] / "docs" / "method.md").read_text(encoding="utf-8")
    headings = set(re.findall(r"^#{2,3} (§[0-9.]+) ", spec, flags=re.MULTILINE))
    assert {"§1", "§4", "§6.1", "§6.2", "§8.1", "§9"} <= headings
    unresolved = []
    outside = []
    for path in _tracked_text_files():
        text = path.read_text(encoding="utf-8", errors="replace")
        for match in re.finditer(r"method\.md((?:,? ?§[0-9]+(?:\.[0-9]+)*)+)", text):
            if not text[: match.start()].endswith("docs/"):
                outside.append(f"{path.name}: {match.group(0)}")
            for section in re.findall(r"§[0-9]+(?:\.[0-9]+)*", match.group(1)):
                if section not in headings:
                    unresolved.append(f"{path.name}: {section}")
        for name in OUTSIDE_DOCS:
            if name in text and path.name != "test_architecture.py":
                outside.append(f"{path.name}: {name}")
    assert outside == []
    assert unresolved == []


@pytest.mark.parametrize(
    ("raised", "expected"), [(TypeError("a bug"), TypeError), (ValueError("bad data"), MapError)]
)
def test_replay_turns_only_stored_data_errors_into_map_errors(
    raised: Exception,
    expected: type[Exception],
    tiny_dataset: Dataset,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    path = tmp_path / "map.db"
    with Slam.create(path, Config.default("kld"), tiny_dataset.camera) as slam:
        slam.new_session(0)
        for frame in tiny_dataset.sessions[0][:3]:
            slam.insert_frame(frame.image(), prior=frame.pose if frame.index == 0 else None)

    def fail(self: PoseGraph, op: object) -> None:
        raise raised

    monkeypatch.setattr(PoseGraph, "apply", fail)
    with pytest.raises(expected) as caught:
        Slam.open(path, readonly=True)
    if expected is MapError:
        assert "frame 0 cannot be replayed: bad data" in str(caught.value)
    else:
        assert caught.value is raised
