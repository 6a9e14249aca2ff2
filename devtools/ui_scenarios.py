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
from mathutils import Vector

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
    """A generator: each yield is the seconds to wait for Blender to process what was sent."""
    win, area, region = view3d()
    yield 1.0
    win.event_simulate(type="ESC", value="PRESS")  # close the splash screen
    win.event_simulate(type="ESC", value="RELEASE")
    yield 0.5
    scene, cam, cube = setup()
    yield 1.0
    if os.environ.get("TLTC_UI_ONLY") == "lines":  # TLTC_UI_ONLY=lines make ui-test: only the lines scenario
        yield from lines_scenario()
        return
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

    # --- the panel, then the animation solve's modal run: Esc keeps the frames solved so far ------
    yield from panel_screenshot()
    yield from animation_scenario()
    yield from edit_mode_scenario()
    yield from lens_scenario()
    yield from lines_scenario()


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
    with open(os.path.join(OUT, "results.json"), "w") as f:
        json.dump(results, f, indent=2)
    print(f"ui scenarios: {len(results['checks']) - results['failed']} passed, {results['failed']} failed", flush=True)
    os._exit(1 if results["failed"] or code else 0)


main()
