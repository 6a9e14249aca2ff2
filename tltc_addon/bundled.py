"""Libraries the extension bundles as wheels (blender_manifest.toml `wheels`).

Installed as an extension, Blender unpacks each wheel into its site-packages and a plain import
finds it. Run from the source tree (the tests, a script that loads the add-on's pure modules),
the same pinned wheel file in `wheels/` is put on sys.path: a wheel is a zip, and Python imports
pure modules from a zip. Nothing is ever downloaded.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

WHEELS = Path(__file__).resolve().parents[1] / "wheels"


def load(name: str, wheel_prefix: str):
    """The module `name`, imported as installed, else from the bundled wheel `wheel_prefix-*.whl`."""
    try:
        return importlib.import_module(name)
    except ImportError:
        pass
    wheels = sorted(WHEELS.glob(f"{wheel_prefix}-*-py3-none-any.whl"))
    if not wheels:
        raise ImportError(f"{name} is neither installed nor bundled in {WHEELS}")
    path = str(wheels[-1])
    if path not in sys.path:
        sys.path.append(path)
    return importlib.import_module(name)


def exifread():
    """ExifRead, the photo metadata reader (pinned by the wheel in `wheels/`)."""
    return load("exifread", "exifread")
