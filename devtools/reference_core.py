"""The core of an earlier commit, loaded from git as a package of its own: the reference that the
engine's regression test compares against (tests/test_same_optimum.py) and that `make bench`
times beside today's core in the same run (benchmarks/bench_engine.py).

load() extracts `git archive <commit> core` into a temporary folder and imports it as the package
`core_<commit>`; it returns None (with the reason in `why`) when git, the repository's history or
the commit is not there (a tarball of the sources), so that a test can skip with that reason.
"""

from __future__ import annotations

import importlib
import io
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

REFERENCE = "9ca1863"  # main when issue 20 was filed: the optimum the engine must keep
ROOT = Path(__file__).resolve().parent.parent
_loaded: dict = {}
why = ""


def load(commit: str = REFERENCE):
    """The core package of `commit` (imported once per process), or None (see `why`)."""
    global why
    if commit in _loaded:
        return _loaded[commit]
    given = os.environ.get("TLTC_REFERENCE_CORES")  # a folder holding core_<commit> already extracted
    if given and (Path(given) / f"core_{commit}" / "__init__.py").is_file():  # (make test-latest: no git there)
        sys.path.insert(0, given)
        try:
            _loaded[commit] = importlib.import_module(f"core_{commit}")
        finally:
            sys.path.remove(given)
        return _loaded[commit]
    try:
        data = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", commit, "core"],
                              check=True, capture_output=True, timeout=60).stdout  # fmt: skip
    except (OSError, subprocess.SubprocessError) as e:
        why = f"the core of {commit} is not available from git ({type(e).__name__})"
        _loaded[commit] = None
        return None
    name = f"core_{commit}"
    folder = Path(tempfile.mkdtemp(prefix="tltc-reference-"))
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(folder, filter="data")
    (folder / "core").rename(folder / name)
    sys.path.insert(0, str(folder))
    try:
        module = importlib.import_module(name)
    finally:
        sys.path.remove(str(folder))
    _loaded[commit] = module
    return module


def camera_in(module, camera):
    """`camera` (any core's Camera) as `module`'s Camera, with the same fields (and lens)."""
    d = camera.distortion
    lens = None if d is None else module.distortion.Distortion(d.model, d.coefficients, d.image_size)
    return module.Camera(camera.focal, camera.principal_point, camera.rotation, camera.position, camera.aspect,
                         camera.projection, lens)  # fmt: skip


def load_or_why(commit: str = REFERENCE) -> tuple:
    """(load(commit), why): the package, or None and the reason it could not be loaded."""
    module = load(commit)
    return module, ("" if module is not None else why)
