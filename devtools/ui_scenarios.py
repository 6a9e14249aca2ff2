"""Real-window scenarios for the Through-the-Lens tool, run inside a real Blender under Xvfb:

    xvfb-run blender --factory-startup --enable-event-simulate --python ui_scenarios.py -- ZIP OUT

Installs the extension zip, looks through the camera, activates the tool and feeds the window
simulated mouse and keys (window.event_simulate), checking after each scenario what the scene
holds. Writes OUT/results.json and screenshots OUT/*.png; exits non-zero when a check fails.
"""

import json
import math
import os
import subprocess
import sys
import traceback

import bpy
from bpy_extras import view3d_utils
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Euler, Vector

ZIP, OUT = sys.argv[sys.argv.index("--") + 1 :][:2]
os.makedirs(OUT, exist_ok=True)
results = {"checks": [], "failed": 0}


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


def setup():
    bpy.ops.extensions.package_install_files(filepath=ZIP, repo="user_default", enable_on_install=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 1280, 720
    cube = bpy.data.objects["Cube"]
    cam = scene.camera
    cam.location = (6.5, -5.5, 4.2)
    cam.rotation_euler = (math.radians(63), 0.0, math.radians(50))
    cam.data.lens = 40.0
    bpy.context.view_layer.update()
    for i in (0, 4, 6):  # three pins: fewer than it takes to fix the camera
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = f"Cube:{i}", cube, i
        v = world_to_camera_view(scene, cam, cube.matrix_world @ cube.data.vertices[i].co)
        pin.target = (v.x, v.y)
    win, area, region = view3d()
    space = area.spaces.active
    space.region_3d.view_perspective = "CAMERA"
    space.shading.type = "SOLID"
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.view3d.view_center_camera()
        bpy.ops.wm.tool_set_by_id(name="tltc.pin_tool")
        bpy.ops.ed.undo_push(message="Scenario set-up")
    return scene, cam, cube


def region_of_world(region, rv3d, world):
    p = view3d_utils.location_3d_to_region_2d(region, rv3d, world)
    return None if p is None else (p.x, p.y)


def pin_region_position(scene, cam, pin):
    """Where the pin's vertex projects now, in region pixels."""
    win, area, region = view3d()
    world = pin.object.matrix_world @ pin.object.data.vertices[pin.vertex].co
    return region_of_world(region, area.spaces.active.region_3d, world)


def camera_bits(cam):
    return (tuple(cam.location), tuple(cam.rotation_euler), cam.data.lens)


def frame_errors_px(scene, cam):
    out = []
    for pin in cam.tltc.pins:
        world = pin.object.matrix_world @ pin.object.data.vertices[pin.vertex].co
        v = world_to_camera_view(scene, cam, world)
        out.append(math.hypot((v.x - pin.target[0]) * 1280, (v.y - pin.target[1]) * 720))
    return out


def scenarios():
    """A generator: each yield is the seconds to wait for Blender to process what was sent. Runs every
    group of GROUPS in order, or those named in TLTC_UI_ONLY (comma-separated: TLTC_UI_ONLY=loupe,lock_view
    make ui-test)."""
    win, area, region = view3d()
    yield 1.0
    win.event_simulate(type="ESC", value="PRESS")  # close the splash screen
    win.event_simulate(type="ESC", value="RELEASE")
    yield 0.5
    setup()
    yield 1.0
    only = [name.strip() for name in os.environ.get("TLTC_UI_ONLY", "").split(",") if name.strip()]
    unknown = [name for name in only if name not in GROUPS]
    if unknown:
        check("TLTC_UI_ONLY names groups", False, f"no group {unknown}; the groups: {', '.join(GROUPS)}")
        return
    for name in only or GROUPS:
        print(f"--- ui group {name}", flush=True)
        yield from GROUPS[name]()


def drag_scenario():
    """The tool on three pins: the overlay, a drag and its undo, Esc, a click that adds a pin."""
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    win, area, region = view3d()
    tool = bpy.context.workspace.tools.from_space_view3d_mode("OBJECT", create=False)
    check("tool active", tool is not None and tool.idname == "tltc.pin_tool", tool.idname if tool else "none")
    screenshot("01_tool_active.png")

    def to_window(p):
        return int(round(region.x + p[0])), int(round(region.y + p[1]))

    def move(p):
        x, y = to_window(p)
        win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)

    # --- the overlay: pixels of the pin colour at a pin's ring ---------------------------------
    pin0 = cam.tltc.pins[0]
    p0 = pin_region_position(scene, cam, pin0)
    move((p0[0] + 60, p0[1] + 60))
    yield 0.5
    shot = screenshot("02_overlay.png")
    img = bpy.data.images.load(shot)
    w, h = img.size
    px = img.pixels[:]
    wx, wy = to_window(p0)
    # The screenshot's rows are bottom-up in Blender's pixel buffer, window y is bottom-up too.
    greenish = 0
    for dy in range(-12, 13):
        for dx in range(-12, 13):
            x, y = wx + dx, wy + dy
            if 0 <= x < w and 0 <= y < h:
                k = 4 * (y * w + x)
                r, g, b = px[k], px[k + 1], px[k + 2]
                greenish += g > 0.6 and r < 0.5 and b < 0.5
    bpy.data.images.remove(img)
    check("overlay drawn at the pin", greenish >= 10, f"{greenish} green pixels within 12 px of the pin")

    # --- drag a pin: it ends under the mouse, the others hold ----------------------------------
    before = camera_bits(cam)
    start = pin_region_position(scene, cam, pin0)
    move(start)
    yield 0.2
    x, y = to_window(start)
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    yield 0.2
    end = (start[0] + 70.0, start[1] - 40.0)
    for k in range(1, 11):
        move((start[0] + 7.0 * k, start[1] - 4.0 * k))
        yield 0.05
    screenshot("03_dragging.png")
    x, y = to_window(end)
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
    yield 0.5
    bpy.context.view_layer.update()
    now = pin_region_position(scene, cam, pin0)
    off = math.hypot(now[0] - to_window(end)[0] + region.x, now[1] - to_window(end)[1] + region.y)
    check("dragged pin ends under the mouse (within 1 px)", off <= 1.0, f"{off:.3f} px")
    errs = frame_errors_px(scene, cam)
    check("other pins hold", max(errs[1:]) < 0.05, f"errors {['%.4f' % e for e in errs]}")
    check("camera moved", camera_bits(cam) != before)
    screenshot("04_after_drag.png")
    after_drag = camera_bits(cam)

    # --- undo the confirmed drag ---------------------------------------------------------------
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.ed.undo()
    yield 0.5
    cam = bpy.context.scene.camera
    scene = bpy.context.scene
    undone = camera_bits(cam)
    close = all(abs(a - b) < 1e-6 for a, b in zip(sum(map(list, undone[:2]), []) + [undone[2]],
                                                   sum(map(list, before[:2]), []) + [before[2]], strict=False))
    check("undo after a confirmed drag restores the camera", close, f"{undone} vs {before}")
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.ed.redo()
    yield 0.5
    cam = bpy.context.scene.camera
    scene = bpy.context.scene
    check("redo puts the drag back", all(abs(a - b) < 1e-6 for a, b in zip(cam.location, after_drag[0], strict=False)))

    # --- cancel with Esc: bit for bit ----------------------------------------------------------
    win, area, region = view3d()
    pin1 = cam.tltc.pins[1]
    before = camera_bits(cam)
    target_before = tuple(pin1.target)
    start = pin_region_position(scene, cam, pin1)
    move(start)
    yield 0.2
    x, y = to_window(start)
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    yield 0.2
    for k in range(1, 6):
        move((start[0] - 9.0 * k, start[1] + 5.0 * k))
        yield 0.05
    moved = camera_bits(cam) != before
    win.event_simulate(type="ESC", value="PRESS")
    yield 0.1
    win.event_simulate(type="ESC", value="RELEASE")
    x, y = to_window((start[0] - 45.0, start[1] + 25.0))
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
    yield 0.5
    check("the drag moved the camera before Esc", moved)
    check("Esc restores the camera bit for bit", camera_bits(cam) == before, f"{camera_bits(cam)} vs {before}")
    check("Esc restores the target", tuple(pin1.target) == target_before)

    # --- click a vertex with no pin: a pin is added there, the camera does not move ------------
    n = len(cam.tltc.pins)
    before = camera_bits(cam)
    free_vertex = 2
    p = region_of_world(region, area.spaces.active.region_3d, cube.matrix_world @ cube.data.vertices[free_vertex].co)
    move(p)
    yield 0.2
    x, y = to_window(p)
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
    yield 0.5
    added = len(cam.tltc.pins) == n + 1
    check("a click on a vertex adds a pin", added, f"{len(cam.tltc.pins)} pins")
    if added:
        new = cam.tltc.pins[-1]
        check("the new pin is that vertex", new.object == cube and new.vertex == free_vertex, f"{new.name}")
        check("adding a pin does not move the camera", camera_bits(cam) == before)
    screenshot("05_pin_added.png")


def edit_mode_scenario():
    """The tool in Edit Mode: a click pins a vertex, a drag moves the camera."""
    scene = bpy.context.scene
    win, area, region = view3d()
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    if cam.animation_data:
        cam.animation_data_clear()  # the animation run's keys would fight the drag
    cam.tltc.pins.clear()
    scene.frame_set(1)
    bpy.context.view_layer.objects.active = cube
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.object.mode_set(mode="EDIT")
        bpy.ops.wm.tool_set_by_id(name="tltc.pin_tool")
    yield 0.5
    tool = bpy.context.workspace.tools.from_space_view3d_mode("EDIT_MESH", create=False)
    check("tool active in Edit Mode", tool is not None and tool.idname == "tltc.pin_tool")
    rv3d = area.spaces.active.region_3d

    def to_window(p):
        return int(round(region.x + p[0])), int(round(region.y + p[1]))

    p = region_of_world(region, rv3d, cube.matrix_world @ cube.data.vertices[6].co)
    x, y = to_window(p)
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    yield 0.2
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
    yield 0.5
    pins = cam.tltc.pins
    check("a click in Edit Mode pins the vertex", len(pins) == 1 and pins[0].vertex == 6, f"{[q.name for q in pins]}")
    if len(pins) != 1:
        return
    before = camera_bits(cam)
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    yield 0.2
    for k in range(1, 6):
        win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x + 6 * k, y=y + 3 * k)
        yield 0.05
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x + 30, y=y + 15)
    yield 0.5
    now = region_of_world(region, rv3d, cube.matrix_world @ cube.data.vertices[6].co)
    off = math.hypot(region.x + now[0] - (x + 30), region.y + now[1] - (y + 15))
    check("a drag in Edit Mode moves the camera", camera_bits(cam) != before)
    check("and the pin ends under the mouse (within 1 px)", off <= 1.0, f"{off:.3f} px")
    screenshot("07_edit_mode.png")
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.object.mode_set(mode="OBJECT")


def panel_screenshot():
    win, area, region = view3d()
    space = area.spaces.active
    space.show_region_ui = True
    yield 0.3
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.solve(keyframe=False)
    sidebar = next(r for r in area.regions if r.type == "UI")
    try:  # Blender 4.2+: pick the tab
        sidebar.active_panel_category = "TTL Camera"
    except (AttributeError, TypeError):
        pass
    yield 0.5
    screenshot("06_panel.png")


N_FRAMES = 240


def animation_scenario():
    scene = bpy.context.scene
    win, area, region = view3d()
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    cam.tltc.pins.clear()
    scene.frame_start, scene.frame_end = 1, N_FRAMES

    def truth(f):
        s = (f - 1) / (N_FRAMES - 1)
        return 35 + 10 * s, Vector((6.5 + s, -5.5 + 2 * s, 4.2)), (math.radians(63), 0.0, math.radians(50) + 0.3 * s)

    def set_cam(lens, loc, rot):
        cam.data.lens, cam.location, cam.rotation_euler = lens, loc, rot
        bpy.context.view_layer.update()

    for i in range(8):
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = f"Cube:{i}", cube, i
    for f in range(1, N_FRAMES + 1):
        set_cam(*truth(f))
        for pin in cam.tltc.pins:
            v = world_to_camera_view(scene, cam, cube.matrix_world @ cube.data.vertices[pin.vertex].co)
            pin.target = (v.x, v.y)
            pin.keyframe_insert("target", frame=f)
    scene.frame_set(1)
    set_cam(*truth(1))
    bpy.types.TLTC_OT_solve_animation._STEP_SECONDS = 0.02
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.ed.undo_push(message="Animation set-up")
        result = bpy.ops.tltc.solve_animation("INVOKE_DEFAULT")
    check("the animation solve runs modal", result == {"RUNNING_MODAL"}, str(result))
    yield 0.3
    win.event_simulate(type="ESC", value="PRESS")
    win.event_simulate(type="ESC", value="RELEASE")
    yield 0.5
    keys = location_keys(cam)
    message = cam.tltc.last_message
    check(
        "Esc stops the run and keeps the frames solved so far",
        0 < len(keys) < N_FRAMES and keys == [float(f) for f in range(1, len(keys) + 1)],
        f"{len(keys)} frames keyed; {message}",
    )
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.solve_animation("INVOKE_DEFAULT")
    for _ in range(300):
        yield 0.1
        if len(location_keys(cam)) == N_FRAMES and not cam.tltc.last_message.startswith("Stopped"):
            break
    yield 0.3
    check("a full modal run keys every frame", len(location_keys(cam)) == N_FRAMES, cam.tltc.last_message)
    scene.frame_set(N_FRAMES // 2)
    lens, loc, _rot = truth(N_FRAMES // 2)
    check(
        "and recovers the true camera",
        (cam.location - loc).length < 1e-3 and abs(cam.data.lens - lens) < 1e-2,
        f"{(cam.location - loc).length:.2e} from the true location, lens {cam.data.lens:.4f} vs {lens:.4f}",
    )
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.ed.undo()
    yield 0.5
    cam = bpy.context.scene.camera
    check("undo takes the run back", len(location_keys(cam)) < N_FRAMES, f"{len(location_keys(cam))} keys")


LENS = ("POLYNOMIAL", (-0.15, 0.04, 0.0))
MAGENTA = (1.0, 0.0, 1.0)


def plate_image(path, marks_px, core, distortion, focal, principal, size=(1280, 720)):
    """A plate as the lens made it: a grid of straight (pinhole) lines every 80 px, bent by the
    lens, and a magenta disc at each mark (core pixels, where the lens puts the marks)."""
    import numpy as np

    w, h = size
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    plate = np.stack([u.ravel(), v.ravel()], axis=1)
    straight = distortion.undistort(plate, focal, principal)
    near = np.min(np.abs((straight + 40.0) % 80.0 - 40.0), axis=1) < 1.2
    rgb = np.full((h * w, 3), 0.18)
    rgb[near] = 0.55
    for m in marks_px:
        rgb[np.hypot(*(plate - m).T) < 16.0] = MAGENTA
    img = np.ones((h, w, 4), dtype=np.float32)
    img[..., :3] = rgb.reshape(h, w, 3)[::-1]  # Blender's rows run bottom-up
    image = bpy.data.images.new("Plate", w, h)
    image.pixels.foreach_set(img.ravel())
    image.filepath_raw = path
    image.file_format = "PNG"
    image.save()
    bpy.data.images.remove(image)


def magenta_centroids(shot, points, radius=20):
    """Per region point (window pixels), the centroid of the magenta pixels within radius."""
    img = bpy.data.images.load(shot)
    w, h = img.size
    import numpy as np

    px = np.array(img.pixels[:], dtype=np.float32).reshape(h, w, 4)
    bpy.data.images.remove(img)
    out = []
    for x, y in points:
        xi, yi = int(round(x)), int(round(y))
        patch = px[max(0, yi - radius) : yi + radius + 1, max(0, xi - radius) : xi + radius + 1]
        mask = (patch[..., 0] > 0.6) & (patch[..., 2] > 0.6) & (patch[..., 1] < 0.3)
        if mask.sum() < 20:
            out.append(None)
            continue
        ys, xs = np.nonzero(mask)
        out.append((max(0, xi - radius) + xs.mean(), max(0, yi - radius) + ys.mean()))
    return out


def lens_scenario():
    """A photo through a lens: the camera's Clip with a POLYNOMIAL lens, a plate whose marks are
    where the lens put them. After Solve Camera the overlay's dots sit on the marks; with the
    background undistorted (Blender's own undistortion, through the clip camera the solve wrote)
    the dots, drawn undistorted, sit on the undistorted marks."""
    import importlib

    import numpy as np

    core = importlib.import_module("bl_ext.user_default.tltc.core")
    bridge = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.bridge")
    viewport = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.viewport")
    scene = bpy.context.scene
    scene.view_settings.view_transform = "Standard"
    win, area, region = view3d()
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    if cam.animation_data:
        cam.animation_data_clear()
    if cam.data.animation_data:
        cam.data.animation_data_clear()
    cam.tltc.pins.clear()
    scene.frame_set(1)
    cube.hide_set(True)
    cam.location, cam.rotation_euler, cam.data.lens = (6.5, -5.5, 4.2), (math.radians(63), 0.0, math.radians(50)), 30.0
    bpy.context.view_layer.update()
    intr = bridge.camera_data_to_intrinsics(scene.render, cam.data)
    truth = bridge.world_to_core(cam.matrix_world, intr)
    u, v = np.meshgrid(np.linspace(0.07, 0.93, 6) * intr.width, np.linspace(0.1, 0.9, 4) * intr.height)
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    depth = np.linspace(6.0, 11.0, len(uv))
    x_cv = np.stack([(uv[:, 0] - intr.principal_point[0]) / intr.focal * depth,
                     (uv[:, 1] - intr.principal_point[1]) / intr.focal * depth, depth], axis=1)  # fmt: skip
    M = np.array(cam.matrix_world)
    world = (x_cv * (1.0, -1.0, -1.0)) @ M[:3, :3].T + M[:3, 3]
    mesh = bpy.data.meshes.new("Marks")
    mesh.from_pydata([tuple(p) for p in world], [], [])
    marks = bpy.data.objects.new("Marks", mesh)
    scene.collection.objects.link(marks)
    lens = core.Distortion(LENS[0], LENS[1], (intr.width, intr.height))
    on_plate = truth.replace(distortion=lens).project(world)
    path = os.path.join(OUT, "plate.png")
    plate_image(path, on_plate, core, lens, intr.focal, intr.principal_point)
    clip = bpy.data.movieclips.load(path)
    clip.tracking.camera.distortion_model = LENS[0]
    for name, value in zip(("k1", "k2", "k3"), LENS[1], strict=True):
        setattr(clip.tracking.camera, name, value)
    cam.tltc.clip = clip
    cam.data.show_background_images = True
    bg = cam.data.background_images.new()
    bg.source, bg.clip, bg.alpha = "MOVIE_CLIP", clip, 1.0
    bg.frame_method = "STRETCH"
    xy = bridge.pixels_to_frame(intr, on_plate)
    for i, t in enumerate(xy):
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex, pin.target = f"Mark {i}", marks, i, tuple(t)
    cam.data.lens = 34.0  # off: the solve puts it back
    cam.rotation_euler.z += math.radians(2.0)
    cam.tltc.solve_distortion, cam.tltc.robust = "NONE", False
    bpy.context.view_layer.update()
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.solve(keyframe=False)
    yield 0.8
    check("lens: Solve Camera through the clip's lens finds the lens", abs(cam.data.lens - 30.0) < 1e-3,
          f"{cam.data.lens:.5f} mm; {cam.tltc.last_message}")  # fmt: skip
    tc = clip.tracking.camera
    check("lens: the clip camera agrees in pixels",
          abs(tc.focal_length_pixels - 30.0 / 36.0 * 1280.0) < 1e-2 and
          abs(tc.principal_point_pixels[0] - 640.0) < 1e-3 and abs(tc.principal_point_pixels[1] - 360.0) < 1e-3,
          f"{tc.focal_length_pixels:.3f} px, {tuple(tc.principal_point_pixels)}")  # fmt: skip

    area.spaces.active.show_region_ui = False  # the sidebar would cover part of the frame
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.view3d.view_center_camera()
    yield 0.5

    def plate_only(show):
        """Hide (show=False) the tool's overlay, Blender's overlays and gizmos, to see the plate alone."""
        win, area, region = view3d()
        space = area.spaces.active
        space.show_gizmo = show  # Blender's overlays stay on: the camera background is one of them
        view_settings = getattr(bpy.context.window_manager, "tltc_view", None)
        if view_settings is not None:  # the pins are drawn in any camera view, with or without the tool
            view_settings.show_overlay = show
        for name in ("show_text", "show_floor", "show_axis_x", "show_axis_y", "show_cursor"):
            setattr(space.overlay, name, show)
        with bpy.context.temp_override(window=win, area=area, region=region):
            bpy.ops.wm.tool_set_by_id(name="tltc.pin_tool" if show else "builtin.select_box")

    def dots_and_marks(name):
        """(gaps, rect): the screen distance from each overlay dot to its mark's centroid on the plate
        as Blender draws it (a screenshot of the plate alone), then a screenshot with the overlay."""
        win, area, region = view3d()
        rv3d = area.spaces.active.region_3d
        rect = viewport.frame_rect(scene, cam, region, rv3d)
        dots, _rings, _errors = viewport.pin_marks(scene, cam, bpy.context.evaluated_depsgraph_get(), rect,
                                                   list(cam.tltc.pins))  # fmt: skip
        at = [(region.x + d[0], region.y + d[1]) for d in dots]
        found = magenta_centroids(screenshot("plate_" + name), at)
        gaps = [math.hypot(a[0] - f[0], a[1] - f[1]) for a, f in zip(at, found, strict=True) if f]
        return gaps or [math.inf], rect

    plate_only(False)
    yield 0.5
    gaps, rect = dots_and_marks("08_lens_plate.png")
    plate_only(True)
    yield 0.5
    screenshot("08_lens_plate.png")
    scale = (rect.right - rect.left) / 1280.0
    check("lens: the overlay's dots sit on the plate's marks (within 1.5 px of the screen)",
          max(gaps) <= 1.5 and len(gaps) == 24,
          f"{len(gaps)} of 24 marks seen, worst {max(gaps):.2f} px, {scale:.2f} screen px per image px")  # fmt: skip
    bg.clip_user.use_render_undistorted = True
    plate_only(False)
    yield 0.8
    gaps, _ = dots_and_marks("09_lens_undistorted.png")
    plate_only(True)
    yield 0.5
    screenshot("09_lens_undistorted.png")
    check("lens: undistorted background, undistorted dots on its marks (Blender's own undistortion)",
          max(gaps) <= 1.5 and len(gaps) == 24, f"{len(gaps)} of 24 marks seen, worst {max(gaps):.2f} px")  # fmt: skip
    # The panel with the clip's lens shown under Solve, after a solve of k1.
    win, area, region = view3d()
    cam.tltc.solve_distortion = "K1"
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.solve(keyframe=False)
    area.spaces.active.show_region_ui = True
    yield 0.5
    sidebar = next(r for r in area.regions if r.type == "UI")
    with bpy.context.temp_override(window=win, area=area, region=sidebar):
        for _ in range(3):
            bpy.ops.view2d.scroll_down(page=True)  # down to Solve: Clip, Distortion and the clip's lens
    yield 0.8
    screenshot("10_lens_panel.png")
    check("lens: solving k1 keeps the lens", abs(clip.tracking.camera.k1 - LENS[1][0]) < 1e-4,
          f"k1 {clip.tracking.camera.k1:.6f}, σ {tuple(cam.tltc.last_sigma_distortion)}")  # fmt: skip


# --- Lines as pins (issue 12): the photo-only workflow on a synthetic photo -------------------------

PHOTO_EYE, PHOTO_AIM, PHOTO_LENS = (4.2, -4.6, 2.7), (1.0, 1.0, 0.8), 22.0
# Segments along visible edges of a 2 m box from the origin (inset from its corners), by axis.
PHOTO_LINES = {
    "X": [((0.2, 0, 2), (1.8, 0, 2)), ((0.2, 0, 0), (1.8, 0, 0))],
    "Y": [((2, 0.2, 2), (2, 1.8, 2)), ((2, 0.2, 0), (2, 1.8, 0))],
    "Z": [((0, 0, 0.2), (0, 0, 1.8)), ((2, 2, 0.2), (2, 2, 1.8))],
}
PHOTO_CTRL_DRAG = ((0.5, -1, 0), (3.5, -1, 0))  # a floor tile's edge along X, drawn with Ctrl-drag


def _aim(cam, eye, target, roll=0.0):
    from mathutils import Matrix

    direction = Vector(target) - Vector(eye)
    rot = direction.to_track_quat("-Z", "Y").to_matrix().to_4x4() @ Matrix.Rotation(roll, 4, "Z")
    cam.matrix_world = Matrix.Translation(eye) @ rot
    bpy.context.view_layer.update()


def paint_photo(scene, cam, path):
    """A synthetic photo of a 2 m box on a tiled floor, as `cam` sees it (flat-shaded polygons
    painted with numpy, far to near), saved as a PNG."""
    import numpy as np

    W, H = scene.render.resolution_x, scene.render.resolution_y
    img = np.empty((H, W, 3))
    img[:] = (0.62, 0.72, 0.85)  # sky
    ys, xs = np.mgrid[0:H, 0:W] + 0.5

    def fill(corners, colour):
        pts = []
        for p in corners:
            v = world_to_camera_view(scene, cam, Vector(p))
            if v.z <= 0.0:
                return
            pts.append((v.x * W, (1.0 - v.y) * H))
        pts = np.array(pts)
        inside = np.ones((H, W), bool)
        area = 0.0
        for k in range(len(pts)):
            a, b = pts[k], pts[(k + 1) % len(pts)]
            area += a[0] * b[1] - b[0] * a[1]
        sign = 1.0 if area > 0 else -1.0
        for k in range(len(pts)):
            a, b = pts[k], pts[(k + 1) % len(pts)]
            inside &= sign * ((b[0] - a[0]) * (ys - a[1]) - (b[1] - a[1]) * (xs - a[0])) >= 0.0
        img[inside] = colour

    for i in range(-4, 7):
        for j in range(-4, 7):
            tone = 0.55 if (i + j) % 2 else 0.42
            fill([(i, j, 0), (i + 1, j, 0), (i + 1, j + 1, 0), (i, j + 1, 0)], (tone, tone * 0.97, tone * 0.9))
    fill([(0, 0, 0), (2, 0, 0), (2, 0, 2), (0, 0, 2)], (0.78, 0.42, 0.30))  # y = 0, facing the camera
    fill([(2, 0, 0), (2, 2, 0), (2, 2, 2), (2, 0, 2)], (0.62, 0.32, 0.24))  # x = 2
    fill([(0, 0, 2), (2, 0, 2), (2, 2, 2), (0, 2, 2)], (0.92, 0.62, 0.48))  # the top
    image = bpy.data.images.new("photo", W, H)
    rgba = np.concatenate([img[::-1], np.ones((H, W, 1))], axis=2).astype(np.float32)
    image.pixels.foreach_set(rgba.ravel())
    image.filepath_raw = path
    image.file_format = "PNG"
    image.save()
    bpy.data.images.remove(image)
    return path


def lines_scenario():
    """The photo-only workflow in the window: a photo of a box as the camera's clip and background,
    three direction lines of two segments each along its edges, pins on two empties (the origin and
    2 m along X); a Ctrl-drag draws a third vertical, Solve Camera recovers the photo's camera, a
    line's end is dragged (the camera follows) and Esc puts it back."""
    import importlib

    viewport = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.viewport")
    scene = bpy.context.scene
    win, area, region = view3d()
    if bpy.context.object is not None and bpy.context.object.mode != "OBJECT":
        with bpy.context.temp_override(window=win, area=area, region=region):
            bpy.ops.object.mode_set(mode="OBJECT")
    cam = scene.camera
    if cam.animation_data:
        cam.animation_data_clear()
    if cam.data.animation_data:
        cam.data.animation_data_clear()
    scene.frame_set(1)
    for obj in [o for o in scene.objects if o.type not in ("CAMERA", "LIGHT")]:  # no model: only the photo
        bpy.data.objects.remove(obj)
    cam.tltc.pins.clear()
    cam.tltc.lines.clear()
    cam.tltc.solve_distortion, cam.tltc.solve_shift = "NONE", False  # as an earlier scenario may leave them
    cam.tltc.robust = True
    cam.data.shift_x = cam.data.shift_y = 0.0
    cam.data.background_images.clear()
    cam.data.lens = PHOTO_LENS
    cam.data.sensor_fit = "AUTO"
    _aim(cam, PHOTO_EYE, PHOTO_AIM)
    truth = (cam.matrix_world.copy(), cam.data.lens)
    path = paint_photo(scene, cam, os.path.join(OUT, "box_photo.png"))
    clip = bpy.data.movieclips.load(path)
    cam.tltc.clip = clip
    cam.data.show_background_images = True
    bg = cam.data.background_images.new()
    bg.source, bg.clip, bg.use_camera_clip, bg.alpha = "MOVIE_CLIP", clip, False, 1.0

    def frame_xy(p):
        v = world_to_camera_view(scene, cam, Vector(p))
        return (v.x, v.y)

    for axis, segments in PHOTO_LINES.items():
        for k, (a, b) in enumerate(segments):
            line = cam.tltc.lines.add()
            line.kind, line.axis, line.name = "DIRECTION", axis, f"{axis}.{k + 1}"
            line.start, line.end = frame_xy(a), frame_xy(b)
    ctrl_drag = [frame_xy(p) for p in PHOTO_CTRL_DRAG]
    for name, where in (("Origin", (0, 0, 0)), ("Scale", (2, 0, 0))):
        empty = bpy.data.objects.new(name, None)
        empty.location = where
        empty.empty_display_size = 0.2
        scene.collection.objects.link(empty)
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex, pin.target = name, empty, -1, frame_xy(where)
    # The camera before solving: 5 degrees off, a metre away and a longer lens.
    _aim(cam, (4.9, -4.1, 3.1), (1.2, 0.8, 1.0), roll=math.radians(3))
    cam.data.lens = PHOTO_LENS * 1.15
    space = area.spaces.active
    space.show_region_ui = True
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.view3d.view_center_camera()
        bpy.ops.wm.tool_set_by_id(name="tltc.pin_tool")
        bpy.ops.ed.undo_push(message="Lines set-up")
    yield 0.5
    sidebar = next(r for r in area.regions if r.type == "UI")
    try:  # Blender 4.2+: pick the tab
        sidebar.active_panel_category = "TTL Camera"
    except (AttributeError, TypeError):
        pass
    rv3d = space.region_3d
    rv3d.view_camera_zoom = float(os.environ.get("TLTC_UI_ZOOM", "10"))
    rv3d.view_camera_offset = (float(os.environ.get("TLTC_UI_OFFSET", "0.1")), 0.0)
    yield 1.0
    win, area, region = view3d()
    rv3d = area.spaces.active.region_3d
    rect = viewport.frame_rect(scene, scene.camera, region, rv3d)
    print(f"lines scenario: region {region.width}x{region.height}, frame {rect}", flush=True)
    screenshot("08_lines_before.png")

    def to_window(xy):
        rect = viewport.frame_rect(scene, scene.camera, region, rv3d)
        p = rect.to_region(*xy)
        return int(round(region.x + p[0])), int(round(region.y + p[1]))

    # --- Solve Camera: the photo's camera, from three directions and two points ----------------------
    def recovered():
        cam = scene.camera
        R = truth[0].to_3x3().transposed() @ cam.matrix_world.to_3x3()
        angle = math.degrees(R.to_quaternion().angle)
        angle = min(angle, 360.0 - angle)
        dist = (cam.matrix_world.translation - truth[0].translation).length / truth[0].translation.length
        return angle, abs(cam.data.lens / truth[1] - 1), dist, (
            f"{angle:.4f} deg, lens {cam.data.lens:.3f} vs {truth[1]:.3f}, position {dist:.2e}; "
            f"{cam.tltc.last_message}")  # fmt: skip

    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.solve()
    yield 0.5
    cam = scene.camera
    angle, lens_off, dist, detail = recovered()
    check("Solve Camera recovers the photo's camera from lines and two points (0.1 deg, 0.5%)",
          angle < 0.1 and lens_off < 0.005 and dist < 0.005, detail)  # fmt: skip

    # --- Ctrl-drag in empty space: a new segment for the active direction (an X line is active) -----
    cam.tltc.active_line_index = 0
    n = len(cam.tltc.lines)
    (x0, y0), (x1, y1) = to_window(ctrl_drag[0]), to_window(ctrl_drag[1])
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x0, y=y0)
    yield 0.2
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x0, y=y0, ctrl=True)
    yield 0.2
    for k in range(1, 9):
        win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x0 + (x1 - x0) * k // 8, y=y0 + (y1 - y0) * k // 8)
        yield 0.05
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x1, y=y1)
    yield 0.5
    added = len(cam.tltc.lines) == n + 1
    check("Ctrl-drag draws a segment for the active direction", added and cam.tltc.lines[-1].axis == "X",
          f"{len(cam.tltc.lines)} lines")  # fmt: skip
    if added:
        new = cam.tltc.lines[-1]
        gap = max(math.hypot((a - b[0]) * 1280, (c - b[1]) * 720)
                  for (a, c), b in ((tuple(new.start), ctrl_drag[0]), (tuple(new.end), ctrl_drag[1])))  # fmt: skip
        check("its ends where the mouse pressed and let go (within 2 px)", gap < 2.0, f"{gap:.2f} px")
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.ed.undo()
    yield 0.5
    undone = len(bpy.context.scene.camera.tltc.lines)
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.ed.redo()
    yield 0.5
    scene = bpy.context.scene
    cam = scene.camera
    check("undo takes the drawn segment back, redo puts it back (one step)",
          undone == n and len(cam.tltc.lines) == n + 1, f"{undone} then {len(cam.tltc.lines)} lines")  # fmt: skip

    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.solve()
    yield 0.5
    cam = scene.camera
    angle, lens_off, dist, detail = recovered()
    # The Ctrl-drawn segment's ends are on whole mouse pixels (about 2 render pixels each here).
    check("and again with the Ctrl-drawn segment (whole mouse pixels: 0.3 deg, 2%)",
          angle < 0.3 and lens_off < 0.02 and dist < 0.02, detail)  # fmt: skip
    check("each line's error after the solve is below 0.5 px",
          all(0.0 <= ln.error < 0.5 for ln in cam.tltc.lines),
          f"{[round(ln.error, 3) for ln in cam.tltc.lines]}")  # fmt: skip
    yield 0.5
    shot = screenshot("09_lines.png")
    img = bpy.data.images.load(shot)
    w, h = img.size
    px = img.pixels[:]
    red = 0
    sx, sy = to_window(tuple(cam.tltc.lines[0].start))
    ex, ey = to_window(tuple(cam.tltc.lines[0].end))
    for k in range(10, 91, 5):  # along the first X segment: Blender's X red
        x, y = sx + (ex - sx) * k // 100, sy + (ey - sy) * k // 100
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                i = ((y + dy) * w + (x + dx)) * 4
                r, g, b = px[i], px[i + 1], px[i + 2]
                if r > 0.8 and g < 0.45 and b < 0.5:
                    red += 1
                    break
            else:
                continue
            break
    check("the X segments are drawn red over the photo", red >= 12, f"{red} of 17 samples red")

    # --- drag a line's end: the camera follows; Esc puts it back bit for bit ---------------------------
    before = camera_bits(cam)
    line = cam.tltc.lines[2]  # Y.1
    n_pins = len(cam.tltc.pins)
    end_before = tuple(line.end)
    x, y = to_window(end_before)
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    yield 0.2
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    yield 0.2
    for k in range(1, 6):
        win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y + 6 * k)
        yield 0.05
    moved = camera_bits(cam) != before
    end_moved = tuple(line.end) != end_before
    win.event_simulate(type="ESC", value="PRESS")
    yield 0.1
    win.event_simulate(type="ESC", value="RELEASE")
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y + 30)
    yield 0.5
    check("dragging a line's end moves it and the camera follows", moved and end_moved and len(cam.tltc.pins) == n_pins)
    check("Esc puts the camera and the line back bit for bit",
          camera_bits(cam) == before and tuple(line.end) == end_before)  # fmt: skip


def location_keys(cam):
    import importlib

    versions = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.versions")
    fc = next((c for c in versions.fcurves(cam) if c.data_path == "location" and c.array_index == 0), None)
    return [] if fc is None else [k.co[0] for k in fc.keyframe_points]


# --- Issue 24: the viewport as artists expect ---------------------------------------------------------


def addon(name):
    import importlib

    return importlib.import_module(f"bl_ext.user_default.tltc.tltc_addon.{name}")


def fresh(camera="scenario", tool=True):
    """A new file (File > New > General: the default cube, camera and light), looking through its camera
    with the tool on; camera="scenario" aims it as setup() does, at 1280 x 720; "default" keeps Blender's
    own (11 m from the cube, lens 50 mm, 1920 x 1080)."""
    bpy.ops.wm.read_homefile()
    yield 0.8
    scene = bpy.context.scene
    cam = scene.camera
    if camera == "scenario":
        scene.render.resolution_x, scene.render.resolution_y = 1280, 720
        cam.location = (6.5, -5.5, 4.2)
        cam.rotation_euler = (math.radians(63), 0.0, math.radians(50))
        cam.data.lens = 40.0
    bpy.context.view_layer.update()
    win, area, region = view3d()
    space = area.spaces.active
    space.region_3d.view_perspective = "CAMERA"
    space.shading.type = "SOLID"
    space.show_region_ui = False
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.view3d.view_center_camera()
        if tool:
            bpy.ops.wm.tool_set_by_id(name="tltc.pin_tool")
        bpy.ops.ed.undo_push(message="Scenario set-up")
    yield 0.5


def add_pins(cam, obj, indices):
    scene = bpy.context.scene
    for i in indices:
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = f"{obj.name}:{i}", obj, i
        v = world_to_camera_view(scene, cam, obj.matrix_world @ obj.data.vertices[i].co)
        pin.target = (v.x, v.y)
    return list(cam.tltc.pins)


def window_xy(region, p):
    return int(round(region.x + p[0])), int(round(region.y + p[1]))


def vertex_window_xy(obj, index):
    win, area, region = view3d()
    p = region_of_world(region, area.spaces.active.region_3d, obj.matrix_world @ obj.data.vertices[index].co)
    return window_xy(region, p)


def press_drag_release(win, start, delta, steps=10, shift=False, hold=None):
    """A left-button drag in window pixels from `start` by `delta`; `hold(k)` is called after move k (a
    screenshot mid-drag)."""
    x, y = start
    move_mouse(win, x, y)
    yield 0.2
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y, shift=shift)
    yield 0.2
    for k in range(1, steps + 1):
        win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=int(round(x + delta[0] * k / steps)),
                           y=int(round(y + delta[1] * k / steps)), shift=shift)  # fmt: skip
        yield 0.06
        if hold is not None:
            yield from hold(k)
    ex, ey = int(round(x + delta[0])), int(round(y + delta[1]))
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=ex, y=ey, shift=shift)
    yield 0.5


def click(win, xy):
    move_mouse(win, *xy)
    yield 0.2
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=xy[0], y=xy[1])
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=xy[0], y=xy[1])
    yield 0.5


_mouse = [(0, 0)]  # where the simulated mouse is: key events are sent there (an editor's keys go to it)


def key(win, name, ctrl=False, shift=False):
    """A key press and release at the mouse, with Ctrl and Shift held as a person holds them."""
    x, y = _mouse[0]
    if ctrl:
        win.event_simulate(type="LEFT_CTRL", value="PRESS", x=x, y=y)
    if shift:
        win.event_simulate(type="LEFT_SHIFT", value="PRESS", x=x, y=y)
    win.event_simulate(type=name, value="PRESS", x=x, y=y, ctrl=ctrl, shift=shift)
    win.event_simulate(type=name, value="RELEASE", x=x, y=y, ctrl=ctrl, shift=shift)
    if shift:
        win.event_simulate(type="LEFT_SHIFT", value="RELEASE", x=x, y=y)
    if ctrl:
        win.event_simulate(type="LEFT_CTRL", value="RELEASE", x=x, y=y)
    yield 0.6


def move_mouse(win, x, y):
    _mouse[0] = (int(x), int(y))
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=int(x), y=int(y))


def over_viewport(win):
    _win, _area, region = view3d()
    move_mouse(win, region.x + region.width // 3, region.y + region.height // 5)
    yield 0.1


def reports():
    """Blender's reports (what Info logs) as lines, read through an Info editor: the timeline turned
    into one for a moment, every report selected and copied."""
    win = bpy.context.window_manager.windows[0]
    area = next(a for a in win.screen.areas if a.type == "DOPESHEET_EDITOR")
    ui_type = area.ui_type
    area.type = "INFO"
    try:
        region = next(r for r in area.regions if r.type == "WINDOW")
        with bpy.context.temp_override(window=win, area=area, region=region):
            bpy.ops.info.select_all(action="SELECT")
            bpy.ops.info.report_copy()
        return bpy.context.window_manager.clipboard.splitlines()
    finally:
        area.type = "DOPESHEET_EDITOR"
        area.ui_type = ui_type


def matrix_bits(obj):
    return tuple(tuple(row) for row in obj.matrix_world)


def pixels_near(shot, points, radius, test):
    """Per window point, how many pixels within radius of it pass test(r, g, b)."""
    img = bpy.data.images.load(shot)
    w, h = img.size
    import numpy as np

    px = np.array(img.pixels[:], dtype=np.float32).reshape(h, w, 4)
    bpy.data.images.remove(img)
    out = []
    for x, y in points:
        patch = px[max(0, y - radius) : y + radius + 1, max(0, x - radius) : x + radius + 1]
        out.append(int(np.count_nonzero(test(patch[..., 0], patch[..., 1], patch[..., 2]))))
    return out


def greenish(r, g, b):
    return (g > 0.6) & (r < 0.5) & (b < 0.5)


def show_tab(area, name="TTL Camera"):
    """Open the sidebar on a tab, clicking down its tab strip (a tab cannot be picked from Python in 4.3)."""
    win = bpy.context.window_manager.windows[0]
    area.spaces.active.show_region_ui = True
    yield 0.4
    sidebar = next(r for r in area.regions if r.type == "UI")
    x = sidebar.x + sidebar.width - 9
    for y in range(sidebar.y + sidebar.height - 15, sidebar.y + 20, -12):
        if sidebar.active_panel_category == name:
            break
        move_mouse(win, x, y)
        win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
        win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
        yield 0.15
    yield 0.3


def scroll_sidebar(area, steps):
    """Scroll the sidebar down with the mouse wheel, `steps` notches."""
    sidebar = next(r for r in area.regions if r.type == "UI")
    win = bpy.context.window_manager.windows[0]
    x, y = sidebar.x + sidebar.width // 2, sidebar.y + sidebar.height // 2
    move_mouse(win, x, y)
    yield 0.2
    for _ in range(steps):
        win.event_simulate(type="WHEELDOWNMOUSE", value="PRESS", x=x, y=y)
        yield 0.05
    yield 0.5


def missed_drag_scenario():
    """A drag that starts on no pin moves nothing (it used to tweak-move the Cube); outside the camera view
    the tool says so; the model never moves."""
    yield from fresh()
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    add_pins(cam, cube, (0, 4, 6))
    win, area, region = view3d()
    rv3d = area.spaces.active.region_3d
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.ed.undo_push(message="Pins")
    yield 0.3
    model, camera = matrix_bits(cube), camera_bits(cam)
    # 17 px from pin 0's dot, towards the cube's middle: on its face, near no vertex.
    p = region_of_world(region, rv3d, cube.matrix_world @ cube.data.vertices[0].co)
    mid = region_of_world(region, rv3d, cube.matrix_world.translation)
    d = math.hypot(mid[0] - p[0], mid[1] - p[1])
    on_face = window_xy(region, (p[0] + 17.0 * (mid[0] - p[0]) / d, p[1] + 17.0 * (mid[1] - p[1]) / d))
    yield from press_drag_release(win, on_face, (60, 40))
    screenshot("24_missed_drag.png")
    check("a drag 17 px off a pin, on the model, leaves the model bit for bit", matrix_bits(cube) == model,
          f"Cube at {tuple(round(c, 4) for c in cube.location)}")  # fmt: skip
    check("and the camera bit for bit", camera_bits(cam) == camera)
    check("and says why nothing moved", any("Nothing moved" in line for line in reports()), str(reports()[-2:]))
    corner = window_xy(region, viewport_frame_point(scene, cam, region, rv3d, (0.08, 0.9)))
    yield from press_drag_release(win, corner, (-50, -30))
    check("a drag in empty space moves nothing", matrix_bits(cube) == model and camera_bits(cam) == camera)
    rv3d.view_perspective = "PERSP"
    yield 0.5
    centre = window_xy(region, region_of_world(region, rv3d, cube.matrix_world.translation))
    yield from press_drag_release(win, centre, (60, 40))
    screenshot("24_outside_camera_view.png")
    check("outside the camera view a drag on the model moves nothing", matrix_bits(cube) == model,
          f"Cube at {tuple(round(c, 4) for c in cube.location)}")  # fmt: skip
    check("and the tool says: Look through the camera (Numpad 0)",
          any("Look through the camera (Numpad 0)" in line for line in reports()), str(reports()[-2:]))  # fmt: skip
    rv3d.view_perspective = "CAMERA"
    yield 0.3


def viewport_frame_point(scene, cam, region, rv3d, xy):
    viewport = addon("viewport")
    return viewport.frame_rect(scene, cam, region, rv3d).to_region(*xy)


def edit_undo_scenario():
    """Ctrl+Z and Ctrl+Shift+Z in Edit Mode take back and put back a pin click, a drag and Solve Camera."""
    yield from fresh()
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    add_pins(cam, cube, (0, 1, 4, 6, 2))
    cam.rotation_euler.z += math.radians(2.0)  # off its shot: the solve puts it back
    cam.data.lens = 44.0
    win, area, region = view3d()
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.ed.undo_push(message="Pins, camera off its shot")
    bpy.context.view_layer.objects.active = cube
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.object.mode_set("EXEC_DEFAULT", True, mode="EDIT")  # with its undo step, as Tab does
        bpy.ops.wm.tool_set_by_id(name="tltc.pin_tool")
    yield 0.5
    check("in Edit Mode", bpy.context.mode == "EDIT_MESH", bpy.context.mode)
    yield 0.3

    def state():
        c = bpy.context.scene.camera
        return camera_bits(c), len(c.tltc.pins)

    def round_trip(what):
        """Ctrl+Z, then Ctrl+Shift+Z, after `what` was done: the states seen."""
        done = state()
        yield from over_viewport(win)
        yield from key(win, "Z", ctrl=True)
        undone = state()
        mode_after_undo = bpy.context.mode
        yield from key(win, "Z", ctrl=True, shift=True)
        redone = state()
        yield 0.2
        return done, undone, redone, mode_after_undo

    # Solve Camera, as its button runs it (with an undo step).
    before = state()
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.solve("EXEC_DEFAULT", True)
    yield 0.5
    done, undone, redone, mode = yield from round_trip("solve")
    check("Solve Camera in Edit Mode moved the camera", done[0] != before[0],
          bpy.context.scene.camera.tltc.last_message)  # fmt: skip
    check("Ctrl+Z in Edit Mode takes Solve Camera back (the camera bit for bit, still in Edit Mode)",
          undone == before and mode == "EDIT_MESH", f"{undone[0]} vs {before[0]}, {mode}")  # fmt: skip
    check("Ctrl+Shift+Z puts it back", redone == done, f"{redone[0]} vs {done[0]}")
    # A click on a vertex with no pin.
    before = state()
    yield from click(win, vertex_window_xy(bpy.data.objects["Cube"], 7))
    done, undone, redone, mode = yield from round_trip("click")
    check("a click in Edit Mode pins the vertex", done[1] == before[1] + 1, f"{before[1]} -> {done[1]} pins")
    check("Ctrl+Z in Edit Mode takes the pin back", undone == before and mode == "EDIT_MESH",
          f"{undone[1]} pins, {mode}")  # fmt: skip
    check("Ctrl+Shift+Z puts it back", redone == done)
    # A drag of a pin.
    before = state()
    cam = bpy.context.scene.camera
    cube = bpy.data.objects["Cube"]
    yield from press_drag_release(win, vertex_window_xy(cube, 6), (30, 15), steps=6)
    done, undone, redone, mode = yield from round_trip("drag")
    check("a drag in Edit Mode moves the camera", done[0] != before[0])
    check("Ctrl+Z in Edit Mode takes the drag back (the camera bit for bit)", undone == before and mode == "EDIT_MESH",
          f"{undone[0]} vs {before[0]}")  # fmt: skip
    check("Ctrl+Shift+Z puts it back", redone == done)
    win, area, region = view3d()
    move_mouse(win, region.x + region.width // 2, region.y + 420)
    yield 0.2
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.wm.call_menu(name="TOPBAR_MT_undo_history")
    yield 0.3  # before a tooltip covers it
    screenshot("24_edit_mode_undo_history.png")
    yield from key(win, "ESC")
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.object.mode_set(mode="OBJECT")
    yield 0.3


def units_scenario():
    """The focal prior and its sigma in the camera's lens unit: "50 mm", "2 mm" (they read "50 m", "2 m")."""
    yield from fresh()
    cam = bpy.context.scene.camera
    cam.tltc.use_focal_prior = True
    add_pins(cam, bpy.data.objects["Cube"], (0, 1, 2, 4, 6))
    win, area, region = view3d()
    yield from show_tab(area)
    yield from scroll_sidebar(area, 12)
    screenshot("24_focal_prior_units.png")
    prop = cam.tltc.bl_rna.properties["focal_prior"]
    check("the focal prior is a camera length (shown as Focal Length is, in mm)",
          prop.unit == "CAMERA" and cam.tltc.bl_rna.properties["focal_prior_sigma"].unit == "CAMERA",
          f"{prop.subtype}, {prop.unit}")  # fmt: skip


def missing_scenario():
    """Pins on a deleted object: marked missing in the list and the overlay, and the refusal says so."""
    yield from fresh()
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    add_pins(cam, cube, (0, 4, 6))
    win, area, region = view3d()
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.ed.undo_push(message="Pins")
    dots = [vertex_window_xy(cube, i) for i in (0, 4, 6)]
    for obj in scene.objects:
        obj.select_set(obj == cube)
    bpy.context.view_layer.objects.active = cube
    yield from over_viewport(win)
    yield from key(win, "DEL")  # delete the Cube, as a person does
    check("the Cube is deleted from the scene", scene.objects.get("Cube") is None)
    cam = scene.camera
    yield from show_tab(area)
    yield 0.5
    shot = screenshot("24_missing_pins.png")
    green = pixels_near(shot, dots, 6, greenish)
    check("the overlay no longer draws the pins green at their old places", max(green) < 5, f"green pixels {green}")
    said = ""
    try:
        with bpy.context.temp_override(window=win, area=area, region=region):
            bpy.ops.tltc.solve()
    except RuntimeError as e:  # the refusal: an error report, raised when run from Python
        said = str(e)
    yield 0.3
    check("Solve Camera's refusal says the object is missing", "missing" in said and "Cube" in said, said)
    pins_module = addon("pins")
    check("every pin counts as missing", all(getattr(pins_module, "missing", lambda p, s: False)(p, scene)
                                             for p in cam.tltc.pins))  # fmt: skip


def one_depth_scenario():
    """Blender's default scene, 5 pins on the cube and Focal Length on: a 40 px drag of one pin keeps the
    lens within 5% (it went from 50 to 386 mm)."""
    yield from fresh(camera="default")
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    add_pins(cam, cube, (0, 1, 2, 4, 6))
    lens, distance = cam.data.lens, cam.location.length
    win, area, region = view3d()
    start = vertex_window_xy(cube, 0)

    def mid(k):
        if k == 8:
            screenshot("24_one_depth_drag.png")
        yield 0.0

    yield from press_drag_release(win, start, (32, -24), hold=mid)
    check("a 40 px drag on the default scene keeps the lens within 5%", abs(cam.data.lens / lens - 1) < 0.05,
          f"{lens:.1f} -> {cam.data.lens:.1f} mm, camera {distance:.1f} -> {cam.location.length:.1f} m")  # fmt: skip
    now = vertex_window_xy(cube, 0)
    off = math.hypot(now[0] - start[0] - 32, now[1] - start[1] + 24)
    check("and the pin ends under the mouse (within 1.5 px)", off <= 1.5, f"{off:.2f} px")


def stale_scenario():
    """Pin errors follow the scene: after the model moves (or a Track To turns the camera) they are the
    errors now, not the last solve's 0.00 px."""
    yield from fresh()
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    add_pins(cam, cube, (0, 1, 4, 6, 2))
    win, area, region = view3d()
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.solve()
    yield 0.3
    viewport = addon("viewport")
    live = getattr(viewport, "live_errors", None)
    cube.location.x += 0.3  # the model moved
    bpy.context.view_layer.update()
    yield from show_tab(area)
    yield 0.5
    screenshot("24_errors_after_the_model_moved.png")
    errors = live(bpy.context, cam) if live else []
    check("after the model moved, the pins' errors are the errors now", len(errors) == 5 and min(errors) > 1.0,
          f"{[round(e, 2) for e in errors]}; stored {[round(p.error, 2) for p in cam.tltc.pins]}")  # fmt: skip
    cube.location.x -= 0.3
    track = cam.constraints.new("TRACK_TO")
    target = bpy.data.objects.new("Target", None)
    target.location = (1.5, 0.5, 0.0)
    scene.collection.objects.link(target)
    track.target = target
    bpy.context.view_layer.update()
    yield 0.5
    errors = live(bpy.context, cam) if live else []
    check("after a Track To turned the camera, too", len(errors) == 5 and min(errors) > 1.0,
          f"{[round(e, 2) for e in errors]}")  # fmt: skip
    screenshot("24_errors_after_track_to.png")
    cam.constraints.remove(track)


def checker_plate(path, marks_px, size=(1280, 720)):
    """A plate with detail to magnify: coloured 40 px squares, thin lines every 10 px, magenta discs at
    the marks (core pixels, y down)."""
    import numpy as np

    w, h = size
    v, u = np.mgrid[0:h, 0:w] + 0.5
    cell = (u // 40 + 3 * (v // 40)) % 5
    palette = np.array([(0.2, 0.3, 0.5), (0.5, 0.4, 0.2), (0.3, 0.5, 0.3), (0.45, 0.25, 0.4), (0.35, 0.35, 0.35)])
    rgb = palette[cell.astype(int)]
    rgb[(u % 10 < 1) | (v % 10 < 1)] *= 1.6
    for x, y in marks_px:
        rgb[np.hypot(u - x, v - y) < 6.0] = MAGENTA
    img = np.ones((h, w, 4), dtype=np.float32)
    img[..., :3] = np.clip(rgb, 0, 1)[::-1]
    image = bpy.data.images.new("Plate", w, h)
    image.pixels.foreach_set(img.ravel())
    image.filepath_raw = path
    image.file_format = "PNG"
    image.save()
    bpy.data.images.remove(image)


def loupe_scenario():
    """While a pin is dragged, a loupe: the camera view around the cursor magnified 4 times (the plate and
    the marks), on by default, with a toggle."""
    yield from fresh()
    scene = bpy.context.scene
    scene.view_settings.view_transform = "Standard"
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    pins = add_pins(cam, cube, (0, 4, 6))
    marks = [((p.target[0]) * 1280, (1.0 - p.target[1]) * 720) for p in pins]
    path = os.path.join(OUT, "loupe_plate.png")
    checker_plate(path, marks)
    cube.hide_set(True)  # the plate alone: its pins still count
    cam.data.show_background_images = True
    bg = cam.data.background_images.new()
    bg.image = bpy.data.images.load(path)
    bg.alpha, bg.frame_method = 1.0, "STRETCH"
    win, area, region = view3d()
    view = getattr(bpy.context.window_manager, "tltc_view", None)
    check("the loupe is on by default", view is not None and view.loupe)
    yield 0.6
    start = vertex_window_xy(cube, 0)
    shots = {}

    def hold(k):
        if k == 6:
            shots["loupe"] = screenshot("24_loupe.png" if view is None or view.loupe else "24_loupe_off.png")
        yield 0.0

    if view is not None:
        view.show_overlay = False  # the plate alone in both screenshots
    yield 0.4
    plain = screenshot("plate_24_loupe.png")
    if view is not None:
        view.show_overlay = True
    yield 0.3
    yield from press_drag_release(win, start, (10, 6), steps=6, hold=hold)
    # After 6 moves of (10, 6) / 6 the cursor is at start + (10, 6): the loupe shows the view there magnified.
    centre = (start[0] + 10, start[1] + 6)
    gap, control = loupe_match(plain, shots.get("loupe"), centre)
    check("the loupe shows the camera view around the cursor magnified 4 times", gap < 0.06 and control > 2 * gap,
          f"mean difference {gap:.3f} from the magnified plate, {control:.3f} from the plate unmagnified")  # fmt: skip
    if view is not None:
        view.loupe = False
    shots.clear()
    start = vertex_window_xy(cube, 0)  # where the pin is now: its target, where the first drag let go
    yield from press_drag_release(win, start, (10, 6), steps=6, hold=hold)
    gap, _control = loupe_match(plain, shots.get("loupe"), (start[0] + 10, start[1] + 6))
    check("with Loupe off (Overlays popover), no loupe", gap > 0.08,
          f"mean difference {gap:.3f} from the magnified plate")  # fmt: skip
    if view is not None:
        view.loupe = True


def loupe_match(plain, shot, centre, magnification=4.0):
    """(mean |loupe(c + d) - plate(c + d / 4)|, mean |loupe(c + d) - plate(c + d)|) over a ring of
    offsets d 30-70 px from the cursor c, in window pixels (0 to 1 per channel)."""
    if shot is None:
        return math.inf, 0.0
    import numpy as np

    def load(path):
        img = bpy.data.images.load(path)
        w, h = img.size
        px = np.array(img.pixels[:], dtype=np.float32).reshape(h, w, 4)[..., :3]
        bpy.data.images.remove(img)
        return px

    a, b = load(plain), load(shot)
    cx, cy = centre
    gaps, controls = [], []
    for r in (30.0, 40.0, 50.0, 60.0, 70.0):
        for k in range(36):
            t = 2 * math.pi * k / 36
            dx, dy = r * math.cos(t), r * math.sin(t)
            x, y = int(round(cx + dx)), int(round(cy + dy))
            xs, ys = int(round(cx + dx / magnification)), int(round(cy + dy / magnification))
            gaps.append(float(np.abs(b[y, x] - a[ys, xs]).mean()))
            controls.append(float(np.abs(b[y, x] - a[y, x]).mean()))
    return float(np.median(gaps)), float(np.median(controls))


def lock_view_scenario():
    """Lock View (L with the tool, or the panel): the selected pin stays at the centre of a zoomed camera view
    as the camera moves, so drift shows."""
    yield from fresh()
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    add_pins(cam, cube, (0, 4, 6))
    cam.tltc.active_pin_index = 1
    scene.frame_start, scene.frame_end = 1, 40
    cam.keyframe_insert("location", frame=1)
    cam.keyframe_insert("rotation_euler", frame=1)
    cam.location.x += 1.0
    cam.rotation_euler.z += math.radians(6.0)
    cam.keyframe_insert("location", frame=40)
    cam.keyframe_insert("rotation_euler", frame=40)
    scene.frame_set(1)
    win, area, region = view3d()
    rv3d = area.spaces.active.region_3d
    zoom = rv3d.view_camera_zoom
    yield from over_viewport(win)
    yield from key(win, "L")
    yield 0.8

    def off_centre():
        win, area, region = view3d()
        rv3d = area.spaces.active.region_3d
        c = bpy.context.scene.camera
        pin = c.tltc.pins[c.tltc.active_pin_index]
        world = pin.object.matrix_world @ pin.object.data.vertices[pin.vertex].co
        p = region_of_world(region, rv3d, world)
        return math.hypot(p[0] - region.width / 2, p[1] - region.height / 2), rv3d.view_camera_zoom

    off, zoomed = off_centre()
    view = getattr(bpy.context.window_manager, "tltc_view", None)
    check("L locks the view: on, and zoomed in", view is not None and view.lock_view and zoomed > zoom,
          f"zoom {zoom:.1f} -> {zoomed:.1f}")  # fmt: skip
    check("the selected pin is at the centre (within 1 px)", off <= 1.0, f"{off:.2f} px")
    screenshot("24_lock_view.png")
    for frame in (10, 25, 40):
        scene.frame_set(frame)
        yield 0.4
        off, _ = off_centre()
        check(f"at frame {frame}, as the camera moved, it stays at the centre (within 1 px)", off <= 1.0,
              f"{off:.2f} px")  # fmt: skip
    screenshot("24_lock_view_frame_40.png")
    yield from over_viewport(win)
    yield from key(win, "L")
    _off, back = off_centre()
    check("L again unlocks and puts the zoom back", view is not None and not view.lock_view and back == zoom,
          f"zoom {back:.1f}")  # fmt: skip
    scene.frame_set(1)


def overlay_scenario():
    """Pins drawn whenever the camera view is on, with or without the tool; a toggle in the Overlays popover."""
    yield from fresh()
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    add_pins(cam, cube, (0, 4, 6))
    win, area, region = view3d()
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.wm.tool_set_by_id(name="builtin.select_box")
    yield 0.5
    dots = [vertex_window_xy(cube, i) for i in (0, 4, 6)]
    green = pixels_near(screenshot("24_overlay_without_the_tool.png"), dots, 8, greenish)
    check("the pins are drawn in the camera view without the tool", min(green) >= 5, f"green pixels {green}")
    view = getattr(bpy.context.window_manager, "tltc_view", None)
    if view is not None:
        view.show_overlay = False
    yield 0.5
    green = pixels_near(screenshot("plate_24_overlay_off.png"), dots, 8, greenish)
    check("the Overlays popover's toggle hides them", view is not None and max(green) < 5, f"green pixels {green}")
    if view is not None:
        view.show_overlay = True
    header = next(r for r in area.regions if r.type == "HEADER")
    move_mouse(win, region.x + region.width // 2, region.y + 300)
    yield 0.2
    with bpy.context.temp_override(window=win, area=area, region=header):
        bpy.ops.wm.call_panel(name="VIEW3D_PT_overlay", keep_open=True)
    yield 0.8
    screenshot("24_overlays_popover.png")
    yield from key(win, "ESC")


def toolbar_scenario():
    """The tool in Edit Mode's toolbar where it is seen (after the transform tools), with its own icon."""
    from bl_ui.space_toolsystem_common import ToolSelectPanelHelper

    yield from fresh()
    win, area, region = view3d()
    bpy.context.view_layer.objects.active = bpy.data.objects["Cube"]
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.object.mode_set(mode="EDIT")
        bpy.ops.wm.tool_set_by_id(name="tltc.pin_tool")
    yield 0.6
    screenshot("24_edit_mode_toolbar.png")
    cls = ToolSelectPanelHelper._tool_class_from_space_type("VIEW_3D")
    for mode in ("EDIT_MESH", "OBJECT"):
        names = [getattr(t, "idname", None) for t in cls._tools_flatten(cls.tools_from_context(bpy.context, mode=mode))]
        names = [n for n in names if n]
        at = names.index("tltc.pin_tool") if "tltc.pin_tool" in names else -1
        before = names.index("builtin.transform") if "builtin.transform" in names else -2
        check(f"{mode}: the tool comes right after the transform tools", at >= 0 and at == before + 1,
              f"{at} of {len(names)}: {names[:10]}")  # fmt: skip
    icon = getattr(addon("tool"), "ICON", "")
    check("its icon is its own", os.path.isfile(icon + ".dat"), icon)
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.object.mode_set(mode="OBJECT")


def progress_scenario():
    """Solve Animation's progress: Blender's progress and a status-bar text (frames done, Esc to stop)."""
    yield from fresh()
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    add_pins(cam, cube, range(8))
    scene.frame_start, scene.frame_end = 1, 200
    for pin in cam.tltc.pins:
        pin.keyframe_insert("target", frame=1)
    bpy.types.TLTC_OT_solve_animation._STEP_SECONDS = 0.01
    win, area, region = view3d()
    yield from show_tab(area)
    yield from open_animation_panel(area)
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.solve_animation("INVOKE_DEFAULT")
    yield 1.5
    screenshot("24_solve_animation_progress.png")
    yield from over_viewport(win)
    yield from key(win, "ESC")
    yield 0.5


def open_animation_panel(area):
    """Scroll the sidebar to its end and open the (closed) Animation sub-panel, the last one, by its header."""
    yield from scroll_sidebar(area, 40)
    win = bpy.context.window_manager.windows[0]
    sidebar = next(r for r in area.regions if r.type == "UI")
    x, y = sidebar.x + 60, sidebar.y + 14
    move_mouse(win, x, y)
    yield 0.2
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
    yield 0.4
    yield from scroll_sidebar(area, 40)


def composite_scenario():
    """Composite Over the Plate in the panel, and found by menu search (F3)."""
    yield from fresh()
    cam = bpy.context.scene.camera
    win, area, region = view3d()
    menu = bpy.types.VIEW3D_MT_view_cameras
    funcs = getattr(menu.draw, "_draw_funcs", [])
    check("the 3D viewport's View > Cameras menu lists the add-on's operators (what F3 searches)",
          any(getattr(f, "__module__", "").endswith("tltc_addon.operators") for f in funcs),
          f"{[getattr(f, '__name__', f) for f in funcs]}")  # fmt: skip
    yield from over_viewport(win)
    yield from key(win, "F3")
    x, y = _mouse[0]
    for ch in "composite":
        win.event_simulate(type=ch.upper(), value="PRESS", x=x, y=y, unicode=ch)
        win.event_simulate(type=ch.upper(), value="RELEASE", x=x, y=y)
        yield 0.05
    yield 0.8
    screenshot("24_f3_composite.png")
    yield from key(win, "ESC")
    yield from key(win, "ESC")
    add_pins(cam, bpy.data.objects["Cube"], (0, 4, 6))
    yield from show_tab(area)
    screenshot("24_panel_composite_button.png")


def new_camera_scenario():
    """New Camera lands where the viewport looks from, not at the origin inside the cube."""
    yield from fresh()
    win, area, region = view3d()
    rv3d = area.spaces.active.region_3d
    rv3d.view_perspective = "PERSP"
    rv3d.view_location = (0.0, 0.0, 0.5)
    rv3d.view_distance = 12.0
    rv3d.view_rotation = Euler((math.radians(70), 0.0, math.radians(35))).to_quaternion()
    yield 0.5
    eye = rv3d.view_matrix.inverted().translation
    path = os.path.join(OUT, "new_camera_plate.png")
    checker_plate(path, [])
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.match_photo("EXEC_DEFAULT", True, filepath=path, new_camera=True)
    yield 0.5
    cam = bpy.context.scene.camera
    check("New Camera lands where the viewport looks from", (cam.matrix_world.translation - eye).length < 1e-3,
          f"at {tuple(round(c, 3) for c in cam.location)}, the viewport's eye at {tuple(round(c, 3) for c in eye)}")
    look = cam.matrix_world.to_3x3() @ Vector((0.0, 0.0, -1.0))
    view_look = rv3d.view_rotation @ Vector((0.0, 0.0, -1.0))
    check("and looks where it looks", look.angle(view_look) < 1e-3, f"{math.degrees(look.angle(view_look)):.3f} deg")
    rv3d.view_perspective = "CAMERA"
    yield 0.5
    screenshot("24_new_camera.png")


def silhouette_scenario():
    """Object Mode: a click just outside the silhouette at a corner vertex pins it."""
    yield from fresh()
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    win, area, region = view3d()
    rv3d = area.spaces.active.region_3d
    where = {i: region_of_world(region, rv3d, cube.matrix_world @ v.co) for i, v in enumerate(cube.data.vertices)}
    mid = region_of_world(region, rv3d, cube.matrix_world.translation)
    corner = min(where, key=lambda i: where[i][0])  # the leftmost: on the silhouette
    p = where[corner]
    d = math.hypot(p[0] - mid[0], p[1] - mid[1])
    outside = window_xy(region, (p[0] + 5.0 * (p[0] - mid[0]) / d, p[1] + 5.0 * (p[1] - mid[1]) / d))
    yield from click(win, outside)
    pins = cam.tltc.pins
    check("a click 5 px outside the silhouette's corner pins that vertex", len(pins) == 1 and pins[0].vertex == corner,
          f"{[q.name for q in pins]} (vertex {corner})")  # fmt: skip
    screenshot("24_silhouette_pin.png")


def words_scenario():
    """The panel's words and numbers: the empty state, a solve's figures, lines and their labels, the
    animation sub-panel; screenshots to read."""
    yield from fresh()
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    win, area, region = view3d()
    yield from show_tab(area)
    screenshot("24_panel_empty.png")
    add_pins(cam, cube, (0, 1, 2, 4, 6))
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.solve()
        for axis in "XYZ":
            bpy.ops.tltc.line_add_direction(axis=axis)  # three new lines at the frame's centre
    yield 0.5
    screenshot("24_panel_solved.png")
    yield from scroll_sidebar(area, 9)
    screenshot("24_panel_solve_figures.png")
    yield from open_animation_panel(area)
    screenshot("24_panel_animation.png")
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.tltc.pin_clear("INVOKE_DEFAULT")
    yield 0.6
    screenshot("24_clear_pins_confirm.png")
    yield from key(win, "ESC")


def long_report_scenario():
    """A long report (a poor fit naming its pins) reads in the status bar as one short sentence, and
    whole in the Info log and the panel (the camera's last message)."""
    yield from fresh()
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    add_pins(cam, cube, range(8))
    cam.tltc.robust = False
    x, y = cam.tltc.pins[3].target
    cam.tltc.pins[3].target = (x + 0.05, y - 0.04)  # 64 px, 29 px off: the pins cannot all be matched
    win, area, region = view3d()
    # Reports reach the status bar and the Info log from operators run by an event, not from Python:
    # Solve Camera on a key for the moment, pressed over the viewport.
    km = bpy.context.window_manager.keyconfigs.addon.keymaps.new(name="3D View", space_type="VIEW_3D")
    item = km.keymap_items.new("tltc.solve", "F9", "PRESS")
    item.properties.keyframe = False
    yield from over_viewport(win)
    yield from key(win, "F9")
    yield 1.0
    km.keymap_items.remove(item)
    whole = cam.tltc.last_message
    lines = [line for line in reports() if line.strip()]
    status = lines[-1] if lines else ""
    check("the long report is long", len(whole) > 120, f"{len(whole)} characters")
    check("the Info log has the whole report", any(whole in line for line in lines), whole[:60])
    check("the status bar's report is one short sentence", len(status) <= 150 and "details in the Info log" in status,
          status)  # fmt: skip
    yield from show_tab(area)
    yield 0.5
    screenshot("24_long_report.png")


def survey_scenario():
    """Unknown points (issue 22): six empties pinned in the scene camera and a second one, the cube's
    corners known; Triangulate in the window puts each empty where the pins say, and the overlay draws
    the empties' pins like pins, in the camera view."""
    yield from fresh(tool=False)
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    other = bpy.data.objects.new("Camera.Side", bpy.data.cameras.new("Camera.Side"))
    scene.collection.objects.link(other)
    other.data.lens = 35.0
    _aim(other, (-7.0, -6.0, 3.5), (0.0, 0.0, 0.3))
    truth = [(1.6, -1.4, 1.8), (-1.5, 1.2, 1.6), (1.8, 1.5, -0.4), (-1.2, -1.7, 0.9), (0.2, 0.1, 2.3), (2.2, 0.0, 0.6)]
    empties = []
    for i, p in enumerate(truth):
        e = bpy.data.objects.new(f"Lamp{i}", None)
        scene.collection.objects.link(e)
        e.empty_display_type, e.empty_display_size = "SPHERE", 0.15
        e.location = p
        e.tltc.solve_position = True
        empties.append(e)
    bpy.context.view_layer.update()
    for c in (cam, other):
        add_pins(c, cube, range(8))
        for e in empties:
            pin = c.tltc.pins.add()
            pin.name, pin.object, pin.vertex = e.name, e, -1
            v = world_to_camera_view(scene, c, e.matrix_world.translation)
            pin.target = (v.x, v.y)
    for e in empties:  # where nobody measured them
        e.location = (0.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    win, area, region = view3d()
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.ed.undo_push(message="Unknown points set-up")
        result = bpy.ops.tltc.triangulate(cameras="ALL")
    yield 0.8
    off = max((e.matrix_world.translation - Vector(p)).length for e, p in zip(empties, truth, strict=False))
    check("Triangulate in the window places every unknown point", result == {"FINISHED"} and off < 1e-3,
          f"{result}, worst {off:.2e} scene units from the truth")  # fmt: skip
    dots = [window_xy(region, region_of_world(region, area.spaces.active.region_3d, e.matrix_world.translation))
            for e in empties]  # fmt: skip
    green = pixels_near(screenshot("22_unknown_points.png"), dots, 8, greenish)
    check("the unknown points' pins are drawn in the camera view", min(green) >= 5, f"green pixels {green}")


def overscan_scenario():
    """Overscan (issue 23): with the render grown around the plate, the pins keep the plate's frame:
    each dot on its vertex (Blender's own projection into the larger render) and green (on its
    target); Solve Camera after a nudge puts them back."""
    yield from fresh()
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    path = os.path.join(OUT, "overscan_plate.png")
    checker_plate(path, [])
    clip = bpy.data.movieclips.load(path)
    cam.tltc.clip = clip
    cam.data.sensor_fit = "HORIZONTAL"
    bpy.context.view_layer.update()
    add_pins(cam, cube, range(8))
    result = bpy.ops.tltc.setup_overscan(margin=60)
    yield 0.8
    check("Set Up Overscan grows the render around the plate", result == {"FINISHED"} and
          scene.render.resolution_x > 1280, f"{result}, render {scene.render.resolution_x}x{scene.render.resolution_y}")
    dots = [vertex_window_xy(cube, i) for i in range(8)]
    green = pixels_near(screenshot("23_overscan_pins.png"), dots, 8, greenish)
    check("under overscan each pin is drawn on its vertex, on its target", min(green) >= 5, f"green pixels {green}")
    cam.location = tuple(cam.location + Vector((0.3, -0.2, 0.1)))
    bpy.context.view_layer.update()
    win, area, region = view3d()
    with bpy.context.temp_override(window=win, area=area, region=region):
        result = bpy.ops.tltc.solve()
    yield 0.8
    dots = [vertex_window_xy(cube, i) for i in range(8)]
    green = pixels_near(screenshot("23_overscan_solved.png"), dots, 8, greenish)
    check("Solve Camera under overscan puts the pins back on their targets",
          result == {"FINISHED"} and min(green) >= 5, f"{result}, green pixels {green}")  # fmt: skip


# --- Issue 21: object tracking through the lens ----------------------------------------------------


def frame_of_window(scene, cam, region, rv3d, xy):
    """A window point in the camera frame (0..1 over the render), from where Blender draws the frame's
    corners (cam.data.view_frame, location_3d_to_region_2d); and the frame's size in region pixels."""
    corners = [view3d_utils.location_3d_to_region_2d(region, rv3d, cam.matrix_world @ c)
               for c in cam.data.view_frame(scene=scene)]  # fmt: skip
    x0, x1 = min(c.x for c in corners), max(c.x for c in corners)
    y0, y1 = min(c.y for c in corners), max(c.y for c in corners)
    u = (xy[0] - region.x - x0) / (x1 - x0)
    v = (xy[1] - region.y - y0) / (y1 - y0)
    return (u, v), (x1 - x0, y1 - y0)


def projections(scene, cam, pins):
    """Blender's own projection (world_to_camera_view) of each pin's vertex, as Blender evaluates it now."""
    bpy.context.view_layer.update()
    out = []
    for pin in pins:
        v = world_to_camera_view(scene, cam, pin.object.matrix_world @ pin.object.data.vertices[pin.vertex].co)
        out.append((v.x, v.y, v.z))
    return out


def object_scenario():
    """Solve For Object (issue 21): the Cube is the tracked object, three pins on it and three on a
    static box; in the camera view a drag of a Cube pin moves the Cube (its pin ends where it was
    dropped), the camera bit for bit where it was and the box's pins where they were; Ctrl+Z takes the
    drag back; Esc during a drag puts the Cube back bit for bit; a drag of a box pin is refused. Focal Length
    is off (the lens held): see the note where it is set."""
    yield from fresh()
    scene = bpy.context.scene
    cam, cube = scene.camera, bpy.data.objects["Cube"]
    box = bpy.data.objects.new("Static", cube.data.copy())
    scene.collection.objects.link(box)
    box.location, box.scale = (1.4, 2.8, -0.4), (0.6, 0.6, 0.6)
    bpy.context.view_layer.update()
    add_pins(cam, cube, (0, 4, 6))  # three pins fix a rigid pose: each stays on its target
    add_pins(cam, box, (0, 4, 6))
    on_cube, on_box = list(cam.tltc.pins)[:3], list(cam.tltc.pins)[3:]  # read after the adds (they reallocate)
    cam.tltc.solve_for = "OBJECT"
    cam.tltc.tracked_object = cube
    # The lens held: with three pins a drag's minimum-norm step would move the focal too (the camera's, so
    # every pin of the static box would move in the image).
    cam.tltc.solve_focal = False
    win, area, region = view3d()
    rv3d = area.spaces.active.region_3d
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.ed.undo_push(message="Solve For Object set-up")
    yield 0.3
    views = projections(scene, cam, on_cube + on_box)
    check("the Cube's and the box's pins are in the camera frame",
          all(0.02 < u < 0.98 and 0.02 < v < 0.98 and z > 0 for u, v, z in views), str(views))  # fmt: skip

    def state():
        s = bpy.context.scene
        cube, box = s.objects["Cube"], s.objects["Static"]
        return matrix_bits(cube), matrix_bits(s.camera), s.camera.data.lens, matrix_bits(box)

    before = state()
    box_before = projections(scene, cam, on_box)
    start = vertex_window_xy(cube, 0)
    delta = (-42, -26)

    def mid(k):
        if k == 6:
            screenshot("21_object_dragging.png")
        yield 0.0

    yield from press_drag_release(win, start, delta, hold=mid)
    dropped = (start[0] + delta[0], start[1] + delta[1])
    cam, cube, box = scene.camera, scene.objects["Cube"], scene.objects["Static"]
    after = state()
    pins = list(cam.tltc.pins)
    check("a drag of a Cube pin moves the Cube (Solve For Object)", after[0] != before[0],
          f"Cube at {tuple(round(c, 4) for c in cube.location)}, {cam.tltc.last_message}")  # fmt: skip
    drop, size = frame_of_window(scene, cam, region, rv3d, dropped)
    u, v, _z = projections(scene, cam, pins[:1])[0]
    off = math.hypot((u - drop[0]) * size[0], (v - drop[1]) * size[1])
    check("the dragged pin projects where it was dropped (world_to_camera_view, within 1 px)", off <= 1.0,
          f"{off:.3f} region px")  # fmt: skip
    check("the camera holds bit for bit (matrix and lens)", after[1:3] == before[1:3],
          f"lens {before[2]} -> {after[2]}")  # fmt: skip
    check("the static box holds bit for bit", after[3] == before[3])
    box_now = projections(scene, cam, pins[3:])
    moved_px = max(math.hypot((a[0] - b[0]) * 1280, (a[1] - b[1]) * 720)
                   for a, b in zip(box_now, box_before, strict=True))  # fmt: skip
    check("the box's pins project where they did", moved_px == 0.0, f"{moved_px:.2e} px")
    errs = frame_errors_px(scene, cam)
    check("the Cube's other pins stay on their targets (within 0.05 px)", max(errs[1:3]) < 0.05,
          f"errors {['%.4f' % e for e in errs]}")  # fmt: skip
    move_mouse(win, dropped[0] + 80, dropped[1] - 60)  # off the pins: the window redraws, the loupe gone
    yield 0.6
    shot = screenshot("21_object_after_drag.png")
    dots = [vertex_window_xy(p.object, p.vertex) for p in pins]
    green = pixels_near(shot, dots, 8, greenish)
    check("the overlay draws every pin on its target", min(green) >= 5, f"green pixels {green}")
    dragged = state()

    # --- Ctrl+Z takes the confirmed drag back, Ctrl+Shift+Z puts it back ------------------------------
    yield from over_viewport(win)
    yield from key(win, "Z", ctrl=True)
    undone = state()
    check("Ctrl+Z after the drag puts the Cube back bit for bit, the camera too", undone == before,
          f"Cube at {tuple(round(c, 4) for c in bpy.context.scene.objects['Cube'].location)}")  # fmt: skip
    yield from key(win, "Z", ctrl=True, shift=True)
    check("Ctrl+Shift+Z puts the drag back", state() == dragged)

    # --- Esc during a second drag: the Cube back bit for bit -----------------------------------------
    scene = bpy.context.scene
    cam, cube = scene.camera, scene.objects["Cube"]
    before = state()
    target_before = tuple(cam.tltc.pins[1].target)
    seen = []

    start = vertex_window_xy(cube, 4)
    delta = (-35, 22)

    def escape(k):
        if k == 5:  # the last move: Esc where the mouse is, then the release
            seen.append(state())
            x, y = start[0] + delta[0], start[1] + delta[1]
            win.event_simulate(type="ESC", value="PRESS", x=x, y=y)
            yield 0.1
            win.event_simulate(type="ESC", value="RELEASE", x=x, y=y)
            yield 0.2

    yield from press_drag_release(win, start, delta, steps=5, hold=escape)
    cam = bpy.context.scene.camera
    check("the second drag moved the Cube before Esc", bool(seen) and seen[0][0] != before[0])
    check("Esc puts the Cube back bit for bit (and the camera, the box)", state() == before)
    check("Esc puts the pin's target back", tuple(cam.tltc.pins[1].target) == target_before)

    # --- a drag of a pin on the static box is refused, with the reason; nothing moves ---------------
    box = bpy.context.scene.objects["Static"]
    yield from press_drag_release(win, vertex_window_xy(box, 4), (30, 20), steps=5)
    said = reports()
    check("a drag of a pin not on the tracked object moves nothing (bit for bit)", state() == before)
    check("and says the pin is not on the tracked object", any("is not on 'Cube'" in line for line in said),
          str(said[-2:]))  # fmt: skip
    screenshot("21_object_refused.png")


GROUPS = {
    "drag": drag_scenario,
    "panel": panel_screenshot,
    "animation": animation_scenario,
    "edit_mode": edit_mode_scenario,
    "lens": lens_scenario,
    "lines": lines_scenario,
    "missed_drag": missed_drag_scenario,
    "edit_undo": edit_undo_scenario,
    "units": units_scenario,
    "missing": missing_scenario,
    "one_depth": one_depth_scenario,
    "stale": stale_scenario,
    "loupe": loupe_scenario,
    "lock_view": lock_view_scenario,
    "overlay": overlay_scenario,
    "toolbar": toolbar_scenario,
    "progress": progress_scenario,
    "composite": composite_scenario,
    "new_camera": new_camera_scenario,
    "silhouette": silhouette_scenario,
    "words": words_scenario,
    "long_report": long_report_scenario,
    "survey": survey_scenario,
    "overscan": overscan_scenario,
    "object": object_scenario,
}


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

    bpy.app.timers.register(tick, first_interval=1.0, persistent=True)  # groups start from File > New


def finish(code):
    with open(os.path.join(OUT, "results.json"), "w") as f:
        json.dump(results, f, indent=2)
    print(f"ui scenarios: {len(results['checks']) - results['failed']} passed, {results['failed']} failed", flush=True)
    os._exit(1 if results["failed"] or code else 0)


main()
