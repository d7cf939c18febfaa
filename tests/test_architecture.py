"""The architecture holds: imports point one way (lbm -> frames file -> vision -> pipelines).

The import graph is built from the package sources (module-level and
function-level imports alike), so a lazy import inside a function counts
as much as one at the top of a file.
"""

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("lbtrack", "lbm", "vision", "pipelines", "benchmarks")


def _modules() -> dict:
    mods = {}
    for package in PACKAGES:
        for f in (ROOT / package).rglob("*.py"):
            name = ".".join(f.relative_to(ROOT).with_suffix("").parts)
            mods[name.removesuffix(".__init__")] = f
    return mods


def _imports(name: str, path: pathlib.Path, known) -> set:
    """Project modules (and external top-level packages) that module ``name`` imports anywhere."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = name.split(".")
                keep = len(parts) - node.level + (1 if path.name == "__init__.py" else 0)
                base = ".".join(parts[:keep] + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for t in targets:
            m = t
            while m and m not in known:
                m = m.rpartition(".")[0]
            out.add(m or t.split(".")[0])
    out.discard(name)
    return out


@pytest.fixture(scope="module")
def graph():
    mods = _modules()
    edges = {m: _imports(m, f, mods) for m, f in mods.items()}
    # a package re-exporting its children is not a circle: drop parent -> child edges
    return {m: {d for d in e if not d.startswith(m + ".")} for m, e in edges.items()}


def _reachable(graph, start) -> set:
    seen, todo = set(), [start]
    while todo:
        for d in graph.get(todo.pop(), ()):
            if d not in seen:
                seen.add(d)
                todo.append(d)
    return seen


def test_the_import_graph_has_no_cycle(graph):
    cycles = sorted(m for m in graph if m in _reachable(graph, m))
    assert cycles == [], f"modules on an import cycle: {cycles}"


def test_lbm_and_vision_never_import_each_other(graph):
    for m, deps in graph.items():
        top = m.split(".")[0]
        other = {"lbm": "vision", "vision": "lbm"}.get(top)
        if other:
            assert not [d for d in deps if d.split(".")[0] == other], f"{m} imports {other}"


def test_the_solver_imports_no_network_or_image_library(graph):
    for m, deps in graph.items():
        if m.split(".")[0] == "lbm":
            assert not {d.split(".")[0] for d in deps} & {"torch", "cv2", "onnxruntime", "vision", "pipelines"}, m


def test_detector_inference_reaches_no_training_code(graph):
    for m in ("vision.detect.detector", "vision.detect.evaluate", "vision.detect.export"):
        assert not [d for d in _reachable(graph, m) if d.startswith("vision.detect.training")], m


def test_vision_and_the_solver_reach_no_pipeline(graph):
    for m in graph:
        if m.split(".")[0] in ("lbm", "vision"):
            assert not [d for d in _reachable(graph, m) if d.startswith("pipelines")], m


@pytest.mark.parametrize(
    "module, absent",
    [
        ("pipelines.sources", "torch"),  # reading frames needs no network library
        ("vision.conventions", "torch"),
        ("vision.options", "torch"),
        ("lbm.solver", "torch"),
        ("vision.detect.detector", "vision.detect.training"),
    ],
)
def test_importing_a_module_does_not_load(module, absent):
    code = f"import sys, {module}; print({absent!r} in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False"  # after Taichi's banner, if it printed one
