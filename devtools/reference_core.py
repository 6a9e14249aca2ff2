"""The core of an earlier commit, loaded from git as its own package (core_<commit>), for the tests
and benchmarks that compare today's results or speed with it: `git archive <commit> core` unpacked
into a temporary folder and imported under another name (core's imports are relative, so it is
whole on its own)."""

from __future__ import annotations

import importlib.util
import io
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def load(commit: str):
    """(the package core as it was at `commit`, imported once per process, or None; why not, or "")."""
    name = f"core_{commit}"
    if name in sys.modules:
        return sys.modules[name], ""
    if shutil.which("git") is None:
        return None, "git is not available to load the reference core"
    try:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit, "core"], capture_output=True,
                                 check=True).stdout  # fmt: skip
    except (subprocess.CalledProcessError, OSError):
        return None, f"commit {commit} is not in this clone: cannot load the reference core"
    folder = Path(tempfile.mkdtemp(prefix=f"tltc-{name}-"))
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        try:
            tar.extractall(folder, filter="data")  # Python 3.12+'s safe extraction (3.11.4+ has it too)
        except TypeError:
            tar.extractall(folder)
    (folder / "core").rename(folder / name)
    spec = importlib.util.spec_from_file_location(name, folder / name / "__init__.py",
                                                  submodule_search_locations=[str(folder / name)])  # fmt: skip
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module, ""
