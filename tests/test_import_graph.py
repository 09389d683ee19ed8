"""scripts/import_graph.py on the package (issue 30): the sweep a package without an import circle,
the scenes and core importing nothing above them; and the check itself finds a circle, a
function-local import and an upward import in a made-up package."""

import importlib.util
import os

from conftest import ROOT


def _graph():
    spec = importlib.util.spec_from_file_location("import_graph", os.path.join(ROOT, "scripts", "import_graph.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_sweep_has_no_circle_and_scenes_and_core_import_nothing_above_them():
    g = _graph()
    known = g.modules()
    graph = {n: g.imports(n, p, known) for n, p in known.items()}
    sweep = {n: {t for t in ts if t.startswith("taichi_mps.studies.sweep")} for n, ts in graph.items()}
    sweep = {n: ts for n, ts in sweep.items() if n.startswith("taichi_mps.studies.sweep")}
    assert len(sweep) >= 9 and g.circles(sweep) == []
    assert "taichi_mps.studies.sweep.worker" in sweep["taichi_mps.studies.sweep.engine"]
    up = [(a, b) for a, b in g.upward(graph) if a.startswith(("taichi_mps.scenes", "taichi_mps.core."))]
    assert up == []
    assert graph["taichi_mps.scenes.slosh"] >= {"taichi_mps.core.forcing", "taichi_mps.output.probes"}


def test_the_check_finds_circles_local_imports_and_upward_imports():
    g = _graph()
    graph = {
        "taichi_mps.core.a": {"taichi_mps.output.b"},  # upward
        "taichi_mps.output.b": {"taichi_mps.output.c"},
        "taichi_mps.output.c": {"taichi_mps.output.b"},  # a circle
        "taichi_mps.scenes.s": {"taichi_mps.studies.x"},  # scenes above output only beside it
        "taichi_mps.studies.x": {"taichi_mps.core.a", "taichi_mps.theory"},
        "taichi_mps.theory": set(),
    }
    assert g.circles(graph) == [["taichi_mps.output.b", "taichi_mps.output.c"]]
    assert g.upward(graph) == [
        ("taichi_mps.core.a", "taichi_mps.output.b"),
        ("taichi_mps.scenes.s", "taichi_mps.studies.x"),
    ]


def test_a_function_local_import_is_an_edge(tmp_path):
    g = _graph()
    path = tmp_path / "m.py"
    path.write_text("def f():\n    from ..output import runner\n    from . import grid\n")
    known = {"taichi_mps.core.m", "taichi_mps.core.grid", "taichi_mps.output", "taichi_mps.output.runner"}
    assert g.imports("taichi_mps.core.m", str(path), known) == {"taichi_mps.core.grid", "taichi_mps.output.runner"}
