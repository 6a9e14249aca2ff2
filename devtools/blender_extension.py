"""Build the extension zip with Blender's own tool and install it into the running bpy."""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXTENSION_ID = "tltc"


def isolate_user_folder() -> str:
    """Point Blender at a throw-away user folder; call before `import bpy`."""
    path = tempfile.mkdtemp(prefix="tltc-blender-user-")
    os.environ["BLENDER_USER_RESOURCES"] = path
    return path


def build(out_dir: Path) -> Path:
    """dist zip via Blender's extension CLI, run with this interpreter (the bpy wheel carries it)."""
    import bpy

    cli = Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    if not cli.exists():
        raise RuntimeError(f"Blender's extension tool is missing from this bpy: {cli}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for old in out_dir.glob(f"{EXTENSION_ID}-*.zip"):
        old.unlink()
    subprocess.run(
        [sys.executable, str(cli), "build", "--source-dir", str(ROOT), "--output-dir", str(out_dir)],
        check=True,
        capture_output=True,
    )
    (zip_path,) = out_dir.glob(f"{EXTENSION_ID}-*.zip")
    return zip_path


def install(zip_path: Path):
    """Install and enable the zip as a user extension (the package is bl_ext.user_default.tltc)."""
    import bpy

    result = bpy.ops.extensions.package_install_files(
        filepath=str(zip_path), repo="user_default", enable_on_install=True
    )
    if result != {"FINISHED"} or not hasattr(bpy.types.Object, "tltc"):
        raise RuntimeError(f"installing {zip_path} failed: {result}")
