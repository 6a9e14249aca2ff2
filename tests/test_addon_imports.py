"""The add-on's modules: an import graph without cycles (imports inside functions count: none may
dodge a cycle), the settings importing no behaviour, and the vocabulary on the lowest floor."""

import ast
from pathlib import Path

from import_graph import assert_no_cycle

ADDON = Path(__file__).resolve().parent.parent / "tltc_addon"
# What the settings and the vocabulary may import of the add-on: values, never behaviour.
LOWEST = {"modes": set(), "changes": set(), "refusal": set(), "properties": {"changes", "modes"}}


def module_imports():
    """{module: {add-on modules it imports, anywhere in it}}; __init__ is the package's door."""
    graph = {}
    for path in sorted(ADDON.glob("*.py")):
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                deps.update([node.module.split(".")[0]] if node.module else [a.name for a in node.names])
        graph[path.stem] = deps
    return graph


def test_the_import_graph_has_no_cycle():
    graph = module_imports()
    graph.pop("__init__")
    assert_no_cycle(graph)


def test_the_settings_and_the_vocabulary_import_no_behaviour():
    graph = module_imports()
    for name, allowed in LOWEST.items():
        assert graph[name] <= allowed, f"{name} imports {sorted(graph[name] - allowed)}"


def test_the_runs_sit_above_both_kinds_of_run():
    graph = module_imports()
    assert "shot" not in graph["animation"] and "runs" not in graph["animation"] | graph["shot"]
    assert {"animation", "shot"} <= graph["runs"]
