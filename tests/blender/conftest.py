"""Blender tests: build the extension zip with Blender's own tool, install it into a throw-away
user folder and enable it, then drive the operators headless with the bpy module."""

import pytest

from devtools import blender_extension

blender_extension.isolate_user_folder()  # before bpy is imported

import bpy  # noqa: E402


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory):
    return blender_extension.build(tmp_path_factory.mktemp("dist"))


@pytest.fixture(scope="session")
def installed(extension_zip):
    blender_extension.install(extension_zip)
    assert hasattr(bpy.ops.tltc, "solve")
    return extension_zip


@pytest.fixture
def empty_scene(installed):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 1280, 720
    return scene
