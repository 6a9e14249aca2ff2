"""The core package: numpy only, relative imports only, an import graph without cycles, and no
import inside a function (nothing deferred to dodge a cycle)."""

import ast
from pathlib import Path

from import_graph import assert_no_cycle

CORE = Path(__file__).resolve().parent.parent / "core"


def module_imports():
    graph, nested, absolute = {}, [], []
    for path in sorted(CORE.glob("*.py")):
        name = path.stem
        tree = ast.parse(path.read_text())
        deps = set()
        top = set(map(id, tree.body))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                if node.level == 0:
                    if node.module not in ("__future__", "typing", "dataclasses", "functools"):
                        absolute.append((name, node.module))
                elif node.module:
                    deps.add(node.module.split(".")[0])
                else:
                    deps.update(a.name for a in node.names)
            elif isinstance(node, ast.Import):
                absolute.extend((name, a.name) for a in node.names if a.name not in ("math", "numpy", "dataclasses"))
            else:
                continue
            if id(node) not in top:
                nested.append((name, node.lineno))
        graph[name] = deps
    return graph, nested, absolute


def test_no_import_inside_a_function_and_only_numpy_from_outside():
    _, nested, absolute = module_imports()
    assert nested == []
    assert absolute == []


def test_the_import_graph_has_no_cycle():
    graph, _, _ = module_imports()
    graph.pop("__init__")
    assert_no_cycle(graph)
    # robust depends on the solvers and the refinement, never the other way (PoseLib's layout).
    for low in ("refine", "restart", "start", "diagnostics", "uncertainty", "solution", "problem"):
        assert "robust" not in graph[low] and "solver" not in graph[low]
