"""Real-window scenario for Match Photo, run inside a real Blender under Xvfb:

    xvfb-run blender --factory-startup --python ui_photo.py -- ZIP OUT PHOTOS

PHOTOS is a folder holding copies of two of ../shared/external/exif-samples (gps_DSCN0021.jpg, a
landscape with a 35 mm equivalent, and hdr_canon_hdr_NO.jpg, stored sideways). Checks that the
button's file browser opens (and Esc leaves the scene alone), matches both photos to cameras (the
second through the file browser, then undone and redone: one undo step), switches between them in
the window (Make Active, and the scene camera set directly), pins a ground
rectangle on the first photo, solves it with the photo's focal length kept, and takes a screenshot
of the matched photo with its pins. Writes OUT/photo_results.json and OUT/08_match_photo.png.
"""

import json
import math
import os
import subprocess
import sys
import traceback

import bpy
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

ZIP, OUT, PHOTOS = sys.argv[sys.argv.index("--") + 1 :][:3]
os.makedirs(OUT, exist_ok=True)
results = {"checks": [], "failed": 0}

# A 3 m x 2 m rectangle on the gravel in front of the bench, seen from eye height: its pins' targets are
# where it projects from there (the scenario places them; they are not measured in the photo), and the
# camera is then knocked off and solved back with the photo's focal length kept.
GROUND = ((-1.5, 0.0, 0.0), (0.5, 0.0, 0.0), (0.5, 3.0, 0.0), (-1.5, 3.0, 0.0))
EYE, PITCH_DEG = (0.0, -8.0, 1.6), 85.0


def check(name, ok, detail=""):
    results["checks"].append({"name": name, "ok": bool(ok), "detail": detail})
    if not ok:
        results["failed"] += 1
    print(("PASS " if ok else "FAIL ") + name + (f": {detail}" if detail else ""), flush=True)


def view3d():
    win = bpy.context.window_manager.windows[0]
    area = max((a for a in win.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "WINDOW")
    return win, area, region


def screenshot(name):
    path = os.path.join(OUT, name)
    subprocess.run(["import", "-window", "root", path], check=True)
    return path


def render_state(scene):
    r = scene.render
    return (r.resolution_x, r.resolution_y, scene.camera.name if scene.camera else None, len(bpy.data.movieclips))


def scenarios():
    win, area, region = view3d()
    yield 1.0
    win.event_simulate(type="ESC", value="PRESS")  # close the splash screen
    win.event_simulate(type="ESC", value="RELEASE")
    yield 0.5
    installed = bpy.ops.extensions.package_install_files(filepath=ZIP, repo="user_default", enable_on_install=True)
    check("the extension installs", installed == {"FINISHED"} and hasattr(bpy.ops.tltc, "match_photo"), str(installed))
    scene = bpy.context.scene
    bpy.data.objects.remove(bpy.data.objects["Cube"])
    yield 0.5

    # The button's way in: a file browser (filtered to images); Esc cancels and nothing changes.
    before = render_state(scene)
    win, area, region = view3d()
    with bpy.context.temp_override(window=win, area=area, region=region):
        result = bpy.ops.tltc.match_photo("INVOKE_DEFAULT")
    yield 1.0
    browsers = [a for w in bpy.context.window_manager.windows for a in w.screen.areas if a.type == "FILE_BROWSER"]
    params = browsers[0].spaces.active.params if browsers else None
    check("Match Photo opens a file browser", result == {"RUNNING_MODAL"} and bool(browsers), str(result))
    check("filtered to images", params is not None and params.use_filter and params.use_filter_image,
          str(params and (params.use_filter, params.use_filter_image)))
    target = next((w for w in bpy.context.window_manager.windows if w != win), win)
    target.event_simulate(type="ESC", value="PRESS")
    target.event_simulate(type="ESC", value="RELEASE")
    yield 1.0
    check("Esc in the file browser changes nothing", render_state(scene) == before, str(render_state(scene)))

    # Two photos, two cameras.
    win, area, region = view3d()
    portrait = os.path.join(PHOTOS, "hdr_canon_hdr_NO.jpg")
    landscape = os.path.join(PHOTOS, "gps_DSCN0021.jpg")
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.match_photo(filepath=portrait)
        bpy.ops.ed.undo_push(message="Portrait matched")
    yield 0.5
    # The landscape as an artist does it: the New Camera button's file browser, the file picked, Enter.
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.match_photo("INVOKE_DEFAULT", new_camera=True)
    yield 1.0
    browser_win, browser = next(
        (w, a) for w in bpy.context.window_manager.windows for a in w.screen.areas if a.type == "FILE_BROWSER"
    )
    params = browser.spaces.active.params
    params.directory = PHOTOS.encode() if isinstance(params.directory, bytes) else PHOTOS
    params.filename = os.path.basename(landscape)
    yield 0.5
    main = next(r for r in browser.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=browser_win, area=browser, region=main):
        bpy.ops.file.execute()
    yield 1.0
    after = render_state(bpy.context.scene)
    check("the file browser's pick matches the photo to a new camera", after[:3] == (640, 480, "gps_DSCN0021"),
          str(after))
    win, area, region = view3d()
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.ed.undo()
    yield 0.5
    check("one undo takes that Match Photo back (the new camera and its size)",
          render_state(bpy.context.scene)[:3] == (1536, 2048, "Camera") and "gps_DSCN0021" not in bpy.data.objects,
          str(render_state(bpy.context.scene)))
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.ed.redo()
    yield 0.5
    scene = bpy.context.scene
    check("redo puts it back", render_state(scene) == after, f"{render_state(scene)} vs {after}")
    tall, cam = bpy.data.objects["Camera"], scene.camera
    check("the landscape photo is matched", render_state(scene)[:2] == (640, 480) and cam.data.lens > 16.5,
          f"{render_state(scene)}, lens {cam.data.lens:.3f}")
    check("the sideways photo came in upright", tuple(tall.tltc.photo_resolution) == (1536, 2048)
          and tall.tltc.clip.filepath.endswith("hdr_canon_hdr_NO.upright.png"), tall.tltc.clip.filepath)
    scene.camera = tall  # as the Outliner or Ctrl Numpad 0 would
    yield 0.5
    check("setting the scene camera in the window brings its photo's size back",
          render_state(scene)[:2] == (1536, 2048), str(render_state(scene)))
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.make_active(camera=cam.name)
    yield 0.5
    check("Make Active brings the other one's back", render_state(scene)[:3] == (640, 480, cam.name),
          str(render_state(scene)))

    # Pins on the photo: a ground rectangle, solved with the photo's focal length kept.
    mesh = bpy.data.meshes.new("Ground")
    mesh.from_pydata(GROUND, [(0, 1), (1, 2), (2, 3), (3, 0)], [(0, 1, 2, 3)])
    ground = bpy.data.objects.new("Ground", mesh)
    ground.display_type = "WIRE"  # the photo shows through
    scene.collection.objects.link(ground)
    cam.location = EYE
    cam.rotation_euler = (math.radians(PITCH_DEG), 0.0, 0.0)
    bpy.context.view_layer.update()
    for i, corner in enumerate(GROUND):
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = f"Ground:{i}", ground, i
        v = world_to_camera_view(scene, cam, ground.matrix_world @ Vector(corner))
        pin.target = (v.x, v.y)
    cam.location = (EYE[0] + 0.4, EYE[1] - 0.5, EYE[2] + 0.3)
    cam.rotation_euler = (math.radians(PITCH_DEG + 4.0), 0.0, math.radians(3.0))
    cam.tltc.solve_focal = False
    lens = cam.data.lens
    win, area, region = view3d()
    space = area.spaces.active
    space.region_3d.view_perspective = "CAMERA"
    space.shading.type = "SOLID"
    space.show_region_ui = True
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.solve(keyframe=False)
        bpy.ops.view3d.view_center_camera()
        bpy.ops.wm.tool_set_by_id(name="tltc.pin_tool")
    check("solved on the photo with its focal length kept",
          0 <= cam.tltc.last_rms < 0.1 and cam.data.lens == lens and (cam.location - Vector(EYE)).length < 1e-3,
          cam.tltc.last_message)
    sidebar = next(r for r in area.regions if r.type == "UI")
    for _ in range(5):
        yield 0.5
        try:  # Blender 4.2+: pick the tab
            sidebar.active_panel_category = "TTL Camera"
        except (AttributeError, TypeError) as e:
            print("sidebar tab:", e, flush=True)
        area.tag_redraw()
        if getattr(sidebar, "active_panel_category", "") == "TTL Camera":
            break
    yield 1.0
    shot = screenshot("08_match_photo.png")
    img = bpy.data.images.load(shot, check_existing=False)
    w, h = img.size
    import numpy as np

    px = np.array(img.pixels[:], dtype=np.float32).reshape(h, w, 4)[..., :3]
    bpy.data.images.remove(img)
    # The camera frame is in the middle of the viewport: the photo makes it far from the flat grey.
    middle = px[h // 3 : 2 * h // 3, w // 4 : w // 2]
    check("the photo shows in the camera view", float(middle.std()) > 0.08, f"std {middle.std():.3f}")


def main():
    gen = scenarios()

    def tick():
        try:
            return next(gen)
        except StopIteration:
            finish(0)
        except Exception:
            traceback.print_exc()
            check("scenario ran to the end", False, traceback.format_exc().splitlines()[-1])
            finish(1)
        return None

    bpy.app.timers.register(tick, first_interval=1.0)


def finish(code):
    with open(os.path.join(OUT, "photo_results.json"), "w") as f:
        json.dump(results, f, indent=2)
    print(f"ui photo: {len(results['checks']) - results['failed']} passed, {results['failed']} failed", flush=True)
    os._exit(1 if results["failed"] or code else 0)


main()
