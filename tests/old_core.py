"""The core of an earlier commit for tests that compare today's results with it
(devtools.reference_core: loaded from git as its own package); the test is skipped with the reason
where git or the commit is not available (a fresh clone has the history)."""

from __future__ import annotations

import pytest

from devtools.reference_core import load_or_why as _load


def load(commit: str):
    module, why = _load(commit)
    if module is None:
        pytest.skip(why)
    return module
