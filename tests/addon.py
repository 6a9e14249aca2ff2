"""The add-on's modules that need no Blender, imported without it.

The repository root is the extension package (its `__init__.py` imports nothing at module
level), and `tltc_addon` reaches the core as `..core`; so the root is loaded here as a package
named `tltc`, and its pure modules are imported from there as Blender would import them."""

import importlib
import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "tltc"


def module(name: str):
    """tltc_addon.<name>, e.g. module("bridge"), without bpy."""
    if PACKAGE not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            PACKAGE, ROOT / "__init__.py", submodule_search_locations=[str(ROOT)]
        )
        package = importlib.util.module_from_spec(spec)
        sys.modules[PACKAGE] = package
        spec.loader.exec_module(package)
    return importlib.import_module(f"{PACKAGE}.tltc_addon.{name}")
