"""Blender tests: build the extension zip with Blender's own tool, install it into a throw-away
user folder and enable it, then drive the operators headless with the bpy module."""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_USER = tempfile.mkdtemp(prefix="tltc-blender-user-")
os.environ["BLENDER_USER_RESOURCES"] = _USER  # before bpy is imported

import bpy  # noqa: E402

EXTENSION_ID = "tltc"


def build_extension(out_dir: Path) -> Path:
    """dist zip via Blender's extension CLI, run with this interpreter (the bpy wheel carries it)."""
    version = "{}.{}".format(*bpy.app.version[:2])
    cli = Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    assert cli.exists(), f"Blender's extension tool is missing from bpy {version}: {cli}"
    out_dir.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        [sys.executable, str(cli), "build", "--source-dir", str(ROOT), "--output-dir", str(out_dir)],
        check=True,
        capture_output=True,
    )
    (zip_path,) = out_dir.glob(f"{EXTENSION_ID}-*.zip")
    return zip_path


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory):
    return build_extension(tmp_path_factory.mktemp("dist"))


@pytest.fixture(scope="session")
def installed(extension_zip):
    result = bpy.ops.extensions.package_install_files(
        filepath=str(extension_zip), repo="user_default", enable_on_install=True
    )
    assert result == {"FINISHED"}
    assert hasattr(bpy.ops.tltc, "solve") and hasattr(bpy.types.Object, "tltc")
    return extension_zip


@pytest.fixture
def empty_scene(installed):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 1280, 720
    return scene
