"""The README's background-script example, run as written on Blender's default scene."""

import re
from pathlib import Path

import bpy
import pytest

README = Path(__file__).resolve().parents[2] / "README.md"


def example():
    text = README.read_text()
    section = text[text.index("## Background scripts") :]
    return re.search(r"```python\n(import bpy\n.*?)```", section, re.S).group(1)


def test_the_readme_example_solves_the_default_cube(installed, capsys):
    bpy.ops.wm.read_homefile(use_factory_startup=True)
    assert hasattr(bpy.types.Object, "tltc"), "the extension stays enabled"
    exec(compile(example(), "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "not solved" not in out and "Solved 'Camera'" in out
    cam = bpy.context.scene.camera
    assert cam.data.lens == pytest.approx(35.0, abs=0.1)
    assert cam.tltc.last_rms < 1.0 and max(p.error for p in cam.tltc.pins) < 2.0
