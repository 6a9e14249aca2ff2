"""The trust matrix (issue 19): scene features by solve paths. Each cell builds a small scene (a
mesh of box points, a camera on a known path whose pins' targets are keyed where that camera sees
them, on frames 1-4), adds one feature, runs one path, and checks the result with Blender's own
projection (world_to_camera_view after frame_set, the pinned vertices read from the mesh as the
user made it), never with the add-on's numbers. Every cell must be:
- right: on every frame concerned, Blender's camera puts each pin where the add-on says it does
  (a run: on its targets, the shot being exact);
- refused: the outcome not ok, every camera and its keys exactly as they were;
- a warning that names the cause: the frames kept right, those not kept with their keys as they
  were (a run), or the result right as it shows now (written without a key).
Anything else is WRONG and fails the test. A row is one line of ROWS, a column one line of COLUMNS."""

import math
from dataclasses import dataclass

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view

from scenes import add_camera, add_mesh, addon, aim, box_points, camera_state, fcurve_groups, fcurves, nudge_camera

FRAMES = (1, 4)
PINNED = range(2, 10)  # vertices 0 and 1 are the ones a Mask modifier removes
RENDER = (1280, 720)  # the base scene's render: under overscan, the plate
RIGHT_PX = 0.06  # Blender's error and the add-on's may differ by the write tolerance (0.05 px)


def truth_eye(frame):
    return (7.0 + 0.3 * (frame - 1), -6.0 + 0.2 * (frame - 1), 4.0 + 0.1 * (frame - 1))


def pin_world(obj, index):
    """Where the pinned vertex is: the mesh as the user made it, placed where Blender evaluates the object."""
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    return ev.matrix_world @ obj.data.vertices[index].co


def blender_errors(scene, cam, targets=None):
    """(m,) each enabled pin's distance to its target (or `targets`), pixels, by Blender's projection,
    in the camera's own frame: its matched photo's size where it has one (as Make Active shows it)."""
    r = scene.render
    saved = r.resolution_x, r.resolution_y
    if min(cam.tltc.photo_resolution) > 0:
        r.resolution_x, r.resolution_y = cam.tltc.photo_resolution
    try:
        s = r.resolution_percentage / 100.0
        W, H = r.resolution_x * s, r.resolution_y * s
        ox, oy = cam.tltc.overscan_frame[2:]  # an overscan render: the pins live on its plate, the base's render
        pw, ph = RENDER[0] * s, RENDER[1] * s
        ev = cam.evaluated_get(bpy.context.evaluated_depsgraph_get())
        bridge, lens = addon("bridge"), addon("plate").distortion(scene, cam)
        if lens is not None:
            intr = bridge.camera_data_to_intrinsics(r, ev.data)
            lensed = bridge.with_distortion(bridge.world_to_core(ev.matrix_world, intr), lens)
        out = []
        for k, pin in enumerate(p for p in cam.tltc.pins if p.enabled):
            v = world_to_camera_view(scene, ev, pin_world(pin.object, pin.vertex))
            x, y, sw, sh = v.x, v.y, W, H
            if lens is not None:  # through the clip's lens (core.Distortion: Blender's, test_distortion_compositor)
                x, y = bridge.frame_through_lens(intr, lensed, [(x, y)])[0]
            if cam.tltc.overscan > 0:  # render pixels to the plate's, by the overscan frame's offset
                x, y = (v.x * W - ox * s) / pw, 1.0 - ((1.0 - v.y) * H - oy * s) / ph
                sw, sh = pw, ph
            t = pin.target if targets is None else targets[k]
            out.append(math.hypot((x - t[0]) * sw, (y - t[1]) * sh) if v.z > 0 else math.inf)
    finally:
        r.resolution_x, r.resolution_y = saved
    return np.array(out)


def keys_state(cam):
    """Every key of the camera (or a tracked object) and its data, every property that a key has, and
    their groups."""
    out = []
    for id_data in (cam, cam.data) if cam.data is not None else (cam,):
        out.append(("groups", id_data.name, 0, tuple(sorted(fcurve_groups(id_data)))))
        for fc in fcurves(id_data):
            points = tuple((tuple(k.co), tuple(k.handle_left), tuple(k.handle_right), k.interpolation,
                            k.handle_left_type, k.handle_right_type) for k in fc.keyframe_points)  # fmt: skip
            out.append((fc.data_path, fc.array_index, len(fc.modifiers), points))
    return sorted(out)


def keyed_at(cam, frame):
    """The keys of the camera and its data on one frame (and of its tracked object, when it solves it)."""
    out = [(path, index, [p for p in points if abs(p[0][0] - frame) < 1e-3])
           for obj in watched(cam) for path, index, _mods, points in keys_state(obj) if path != "groups"]  # fmt: skip
    return sorted(o for o in out if o[2])


def watched(cam):
    """The camera, and the tracked object it solves (Solve For Object, issue 21)."""
    obj = cam.tltc.tracked_object
    return [cam] + ([obj] if obj is not None and cam.tltc.solve_for != "CAMERA" else [])


def state(obj):
    """camera_state() of a camera; of a tracked object, its transform and whether it has an action."""
    if obj.type == "CAMERA":
        return camera_state(obj)
    acted = obj.animation_data is not None and obj.animation_data.action is not None
    return (tuple(obj.location), tuple(obj.rotation_euler), tuple(obj.rotation_quaternion), tuple(obj.scale),
            tuple(map(tuple, obj.matrix_world)), acted)


def frame_to(scene, frame):
    whole = math.floor(frame)
    scene.frame_set(int(whole), subframe=frame - whole)


def base(shared=False, frames=FRAMES):
    """The scene every row starts from: the camera at a pose near frame 1's truth, unkeyed; its
    pins' targets keyed on every frame of `frames` where the truth sees them; with `shared`, a
    second camera on the same camera data with its own pins."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = RENDER
    scene.frame_start, scene.frame_end = frames
    rng = np.random.default_rng(7)
    mesh = add_mesh("Set", box_points(rng, 12))
    cam = add_camera(lens=35.0)
    for i in PINNED:
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = f"Set:{i}", mesh, i
    for f in range(frames[0], frames[1] + 1):
        scene.frame_set(f)
        aim(cam, truth_eye(f))
        for pin in cam.tltc.pins:
            v = world_to_camera_view(scene, cam, pin_world(mesh, pin.vertex))
            pin.target = (v.x, v.y)
            pin.keyframe_insert("target", frame=f)
    scene.frame_set(1)
    aim(cam, truth_eye(1))
    nudge_camera(cam, degrees=3.0, move=0.2, lens_factor=1.1)
    cameras = [cam]
    if shared:
        other = bpy.data.objects.new("Other", cam.data)
        scene.collection.objects.link(other)
        saved = cam.data.lens
        cam.data.lens = 35.0
        aim(other, (-6.0, -7.0, 4.5))
        for i in PINNED:
            pin = other.tltc.pins.add()
            pin.name, pin.object, pin.vertex = f"Set:{i}", mesh, i
            v = world_to_camera_view(scene, other, pin_world(mesh, i))
            pin.target = (v.x, v.y)
        cam.data.lens = saved
        other.rotation_euler.z += 0.03
        cameras.append(other)
    bpy.context.view_layer.update()
    return scene, cam, mesh, cameras


# The features: each adds one thing to the base scene (at frame 1, the camera at its start) --------


def plain(scene, cam, mesh):
    pass


def handed_off(scene, obj, where):
    """A rig hand-off of obj: Copy Location onto an empty at `where`, its influence keyed 0 at frame 1, 1 at
    the last."""
    rig = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(rig)
    rig.location = where
    c = obj.constraints.new("COPY_LOCATION")
    c.target = rig
    c.influence = 0.0
    c.keyframe_insert("influence", frame=1)
    c.influence = 1.0
    c.keyframe_insert("influence", frame=scene.frame_end)
    scene.frame_set(1)


def noisy_keys(scene, obj):
    """obj's location keyed at frame 1 with a Noise modifier on each of its F-curves."""
    obj.keyframe_insert("location", frame=1)
    for fc in fcurves(obj):
        if fc.data_path == "location":
            fc.modifiers.new("NOISE").strength = 0.2
    scene.frame_set(1)


def keyed_influence(scene, cam, mesh):
    """A rig hand-off: Copy Location onto an empty, its influence keyed 0 at frame 1, 1 at the last."""
    handed_off(scene, cam, (6.5, -6.5, 4.5))


def child_of_camera(scene, cam, mesh):
    """The pinned mesh follows the camera: a Child Of constraint targeting it (set where it is)."""
    c = mesh.constraints.new("CHILD_OF")
    c.target = cam
    c.inverse_matrix = cam.matrix_world.inverted()
    bpy.context.view_layer.update()


def driven_by_lens(scene, cam, mesh):
    """The pinned mesh's location driven by the camera's lens (zero where the lens is now)."""
    fc = mesh.driver_add("location", 0)
    var = fc.driver.variables.new()
    var.name, var.type = "lens", "SINGLE_PROP"
    var.targets[0].id_type = "CAMERA"
    var.targets[0].id = cam.data
    var.targets[0].data_path = "lens"
    fc.driver.expression = f"(lens - {cam.data.lens:.6f}) * 0.05"
    bpy.context.view_layer.update()


def noise_on_keys(scene, cam, mesh):
    """The camera's location keyed at frame 1 with a Noise modifier on each of its F-curves."""
    noisy_keys(scene, cam)


def keyed_camera(scene, cam, mesh):
    """The camera keyed at frame 1 (location, rotation, lens)."""
    cam.keyframe_insert("location", frame=1)
    cam.keyframe_insert("rotation_euler", frame=1)
    cam.data.keyframe_insert("lens", frame=1)


def keyed_twice(scene, cam, mesh):
    """The camera keyed at frames 1 and 2, apart: a solve at 1.5 keyed at 1 would miss there."""
    keyed_camera(scene, cam, mesh)
    cam.location.x += 0.3
    cam.data.lens *= 1.05
    cam.keyframe_insert("location", frame=2)
    cam.data.keyframe_insert("lens", frame=2)
    scene.frame_set(1)


def tracked(scene, cam, mesh):
    """Issue 21: the pinned mesh is the camera's tracked object, and the pins solve it (the camera held)."""
    cam.tltc.tracked_object = mesh
    cam.tltc.solve_for = "OBJECT"


def tracked_influence(scene, cam, mesh):
    """The tracked object handed to an empty: Copy Location, its influence keyed 0 at frame 1, 1 at the last."""
    tracked(scene, cam, mesh)
    handed_off(scene, mesh, (0.5, -0.4, 0.3))


def tracked_noise(scene, cam, mesh):
    """The tracked object's location keyed at frame 1 with a Noise modifier on each of its F-curves."""
    tracked(scene, cam, mesh)
    noisy_keys(scene, mesh)


def tracked_keyed(scene, cam, mesh):
    """The tracked object keyed at frame 1 (location, rotation)."""
    tracked(scene, cam, mesh)
    mesh.keyframe_insert("location", frame=1)
    mesh.keyframe_insert("rotation_euler", frame=1)


def tracked_both(scene, cam, mesh):
    """Issue 21, Solve For Both: the pinned mesh is the tracked object, and a static 'Wall' with pins of its
    own (targets keyed where the truth sees them) solves the camera; one problem, one lens."""
    start = cam.matrix_world.copy(), cam.data.lens
    wall = add_mesh("Wall", [(-3.0, 4.0, -1.0), (3.0, 4.0, -1.0), (3.0, 4.0, 2.0), (-3.0, 4.0, 2.0), (0.0, 5.0, 0.5),
                             (-2.0, 3.0, 1.5)])  # fmt: skip
    for i in range(6):
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex = f"Wall:{i}", wall, i
    for f in range(FRAMES[0], FRAMES[1] + 1):
        scene.frame_set(f)
        aim(cam, truth_eye(f))
        cam.data.lens = 35.0
        bpy.context.view_layer.update()
        for pin in cam.tltc.pins[len(PINNED):]:
            v = world_to_camera_view(scene, cam, pin_world(wall, pin.vertex))
            pin.target = (v.x, v.y)
            pin.keyframe_insert("target", frame=f)
    scene.frame_set(1)
    cam.matrix_world, cam.data.lens = start
    cam.tltc.tracked_object = mesh
    cam.tltc.solve_for = "BOTH"
    bpy.context.view_layer.update()


def mask(scene, cam, mesh):
    """A Mask modifier on the pinned mesh removes vertices 0 and 1: the evaluated mesh's vertex 2
    is the mesh's vertex 4."""
    group = mesh.vertex_groups.new(name="Keep")
    group.add(list(range(2, 12)), 1.0, "REPLACE")
    mesh.modifiers.new("Mask", "MASK").vertex_group = "Keep"
    bpy.context.view_layer.update()


def zooming(scene, cam, mesh):
    """The truth zooms over the shot, 30 to 45 mm: its pins' targets keyed again where it sees them."""
    start = cam.matrix_world.copy(), cam.data.lens
    for f in range(FRAMES[0], FRAMES[1] + 1):
        scene.frame_set(f)
        aim(cam, truth_eye(f))
        cam.data.lens = 30.0 + 15.0 * (f - FRAMES[0]) / (FRAMES[1] - FRAMES[0])
        bpy.context.view_layer.update()
        for pin in cam.tltc.pins:
            v = world_to_camera_view(scene, cam, pin_world(mesh, pin.vertex))
            pin.target = (v.x, v.y)
            pin.keyframe_insert("target", frame=f)
    scene.frame_set(1)
    cam.matrix_world, cam.data.lens = start
    bpy.context.view_layer.update()


def portrait_photo(scene, cam, mesh):
    """Every other camera on the camera's data is a matched portrait photo (720 x 1280) beside the
    landscape render (1280 x 720): its targets are where it sees its pins in its own frame."""
    r = scene.render
    for other in (o for o in scene.objects if o.type == "CAMERA" and o != cam and o.data == cam.data):
        other.tltc.photo_resolution = (720, 1280)
        saved = r.resolution_x, r.resolution_y, cam.data.lens
        r.resolution_x, r.resolution_y, cam.data.lens = 720, 1280, 35.0
        turned = other.rotation_euler.z
        other.rotation_euler.z -= 0.03  # where the base put it
        bpy.context.view_layer.update()
        for pin in other.tltc.pins:
            v = world_to_camera_view(scene, other, pin_world(mesh, pin.vertex))
            pin.target = (v.x, v.y)
        other.rotation_euler.z = turned
        r.resolution_x, r.resolution_y, cam.data.lens = saved
    bpy.context.view_layer.update()


def overscan(scene, cam, mesh):
    """The camera's Clip is the plate (a pinhole lens), and Set Up Overscan grew the render around it
    by 24 px: the pins' targets stay on the plate (issue 23)."""
    import os
    import tempfile

    image = bpy.data.images.new("plate", *RENDER)
    image.filepath_raw, image.file_format = os.path.join(tempfile.mkdtemp(), "plate.png"), "PNG"
    image.save()
    cam.tltc.clip = bpy.data.movieclips.load(image.filepath_raw)
    bpy.data.images.remove(image)
    assert addon("lens_export").setup_overscan(scene, 24).margin == 24
    bpy.context.view_layer.update()


def through_a_lens(scene, cam, mesh):
    """The camera's Clip is the plate, shot through a POLYNOMIAL lens (k1 -0.08, k2 0.01): the pins'
    targets keyed where the truth sees them through it (every path solves through the lens it holds)."""
    import os
    import tempfile

    image = bpy.data.images.new("plate", *RENDER)
    image.filepath_raw, image.file_format = os.path.join(tempfile.mkdtemp(), "plate.png"), "PNG"
    image.save()
    clip = cam.tltc.clip = bpy.data.movieclips.load(image.filepath_raw)
    bpy.data.images.remove(image)
    clip.tracking.camera.distortion_model = "POLYNOMIAL"
    clip.tracking.camera.k1, clip.tracking.camera.k2 = -0.08, 0.01
    bridge, lens = addon("bridge"), addon("plate").distortion(scene, cam)
    start = cam.matrix_world.copy()
    for f in range(FRAMES[0], FRAMES[1] + 1):
        scene.frame_set(f)
        aim(cam, truth_eye(f))
        bpy.context.view_layer.update()
        intr = bridge.camera_data_to_intrinsics(scene.render, cam.data)
        lensed = bridge.with_distortion(bridge.world_to_core(cam.matrix_world, intr), lens)
        for pin in cam.tltc.pins:
            v = world_to_camera_view(scene, cam, pin_world(mesh, pin.vertex))
            pin.target = tuple(bridge.frame_through_lens(intr, lensed, [(v.x, v.y)])[0])
            pin.keyframe_insert("target", frame=f)
    scene.frame_set(1)
    cam.matrix_world = start
    bpy.context.view_layer.update()


@dataclass
class Row:
    name: str
    build: object  # (scene, cam, mesh) -> None
    names: tuple = ()  # what a warning (or a refusal) must name
    keyframe: bool = True  # single-frame paths: key the result
    frame: float = 1.0  # single-frame paths: the frame solved
    exact: bool = True  # every path can fit the pins exactly (else a warning's run is at its best fit)
    bites: bool = True  # refused or warned about on some path (else right on every path when done right)


ROWS = [
    Row("plain", plain),
    Row("Copy Location, influence keyed", keyed_influence, ("Copy Location",)),
    Row("pinned mesh Child Of the camera", child_of_camera, ("Child Of",)),
    Row("pinned mesh driven by the lens", driven_by_lens, ("driver",)),
    Row("Noise on the camera's keys", noise_on_keys, ("Noise",)),
    Row("keyed camera, not keying", keyed_camera, ("not stored until it is keyed",), keyframe=False),
    Row("keyed camera, keying", keyed_camera),
    Row("subframe 1.5, keys at 1 and 2", keyed_twice, frame=1.5),
    Row("Mask on the pinned mesh", mask, ("Mask",)),
    Row("the lens zooms, 30 to 45 mm", zooming, ("a zoom",), exact=False),
    Row("a portrait photo beside", portrait_photo, bites=False),
    Row("set up for an overscan render", overscan, bites=False),
    Row("through the clip's lens", through_a_lens, bites=False),
    Row("a tracked object solved", tracked),
    Row("tracked object, Copy Location keyed", tracked_influence, ("Copy Location",)),
    Row("Noise on the tracked object's keys", tracked_noise, ("Noise",)),
    Row("tracked object keyed, not keying", tracked_keyed, ("not stored until it is keyed",), keyframe=False),
    Row("camera and tracked object together", tracked_both),
]


# The paths: each runs one solve and returns its outcome ------------------------------------------


def solve_camera(row):
    return addon("solves").solve(bpy.context, keyframe=row.keyframe)


def run(lens_mode):
    def path(row):
        return addon("runs").solve_animation(bpy.context, frame_start=FRAMES[0], frame_end=FRAMES[1],
                                                  lens_mode=lens_mode)  # fmt: skip

    return path


def shared(row):
    return addon("solves").solve(bpy.context, keyframe=row.keyframe, shared=True)


def drag(row):
    """A drag of the first pin by 13 px, released (DragSession, as the modal operator drives it)."""
    refusal = addon("refusals").Refusal
    cam = bpy.context.scene.camera
    try:
        session = addon("drag").DragSession(bpy.context, cam.tltc.pins[0])
    except refusal as e:
        return addon("actions").Outcome.refused(e)
    x, y = cam.tltc.pins[0].target
    session.move_to((x + 0.01, y + 0.005))
    return session.confirm(bpy.context, keyframe=row.keyframe)


@dataclass
class Column:
    name: str
    run: object  # (row) -> Outcome
    frames: bool = False  # a run over FRAMES (else one frame, the row's)
    shared: bool = False  # the scene has a second camera on the same camera data


COLUMNS = [
    Column("Solve Camera", solve_camera),
    Column("Per Frame", run("PER_FRAME"), frames=True),
    Column("Fixed", run("FIXED"), frames=True),
    Column("Zoom", run("ZOOM"), frames=True),
    Column("Auto", run("AUTO"), frames=True),
    Column("Shared Lens", shared, shared=True),
    Column("Drag", drag),
]


def verdict(row, column):
    """One cell: (outcome word, detail)."""
    scene, cam, mesh, cameras = base(column.shared)
    row.build(scene, cam, mesh)
    frame_to(scene, row.frame)
    objects = cameras + watched(cam)[1:]
    before = [(repr(state(c)), keys_state(c)) for c in objects]
    frames = range(FRAMES[0], FRAMES[1] + 1) if column.frames else [row.frame]
    keyed_before = {f: keyed_at(cam, f) for f in frames}
    outcome = column.run(row)
    shown = {c.name: [tuple(p.target) for p in c.tltc.pins] for c in cameras}  # the targets as the path left them
    if not outcome.ok:
        unchanged = [(repr(state(c)), keys_state(c)) for c in objects] == before
        if not unchanged:
            return "WRONG", f"refused, but the scene changed: {outcome.message}"
        return "refused", outcome.message
    named = outcome.level == "WARNING" and any(n in outcome.message for n in row.names)
    undone = {u.frame for u in getattr(outcome, "undone", [])}
    worst = 0.0
    fitted = []  # a run at its best fit (a warning of a row not every path can fit): Blender's errors
    for f in frames:
        if f in undone:
            frame_to(scene, f)
            if keyed_at(cam, f) != keyed_before[f]:
                return "WRONG", f"frame {f} not kept, but its keys changed: {outcome.message}"
            continue
        if outcome.code == "not_keyed":
            bpy.context.view_layer.update()  # as it shows now: the warning says a frame change loses it
        else:
            frame_to(scene, f)
        for c in cameras:
            if column.frames and not row.exact and named:  # at its best fit: measured below
                fitted.append(blender_errors(scene, c))
            elif column.frames:  # the shot is exact: on target
                worst = max(worst, float(blender_errors(scene, c).max()))
            else:  # where the add-on says each pin is
                blender = blender_errors(scene, c, shown[c.name])
                reported = np.array([p.error for p in c.tltc.pins if p.enabled])
                worst = max(worst, float(np.max(np.abs(blender - reported))))
    if fitted:  # the run's reported rms is Blender's, over every pin and frame kept
        blender_rms = float(np.sqrt(np.mean(np.concatenate(fitted) ** 2)))
        worst = abs(blender_rms - cam.tltc.last_rms)
    if not worst <= RIGHT_PX:
        return "WRONG", f"{outcome.level} '{outcome.message}', Blender's camera {worst:.3g} px off"
    if named:
        return "warning", outcome.message
    if undone:
        return "WRONG", f"frames not kept, but the warning names no cause: {outcome.message}"
    return "right", outcome.message


def table(cells) -> str:
    width = max(len(r.name) for r in ROWS)
    head = " " * width + " | " + " | ".join(f"{c.name:^12}" for c in COLUMNS)
    lines = [head, "-" * len(head)]
    for r in ROWS:
        lines.append(f"{r.name:<{width}} | " + " | ".join(f"{cells[r.name, c.name][0]:^12}" for c in COLUMNS))
    return "\n".join(lines)


def test_every_cell_is_right_refused_or_a_warning_naming_the_cause(installed, capsys):
    cells = {(r.name, c.name): verdict(r, c) for r in ROWS for c in COLUMNS}
    with capsys.disabled():
        print(f"\nTrust matrix, Blender {bpy.app.version_string}:\n{table(cells)}")
    wrong = {k: v[1] for k, v in cells.items() if v[0] == "WRONG"}
    assert not wrong, "\n".join(f"{r} x {c}: {why}" for (r, c), why in wrong.items())
    assert all(cells["plain", c.name][0] == "right" for c in COLUMNS), table(cells)
    # Issue 21: a tracked object is solved right on every path that solves one camera's pins; the shared
    # lens solves the cameras of one camera data and refuses it.
    assert all(cells["a tracked object solved", c.name][0] == ("refused" if c.shared else "right")
               for c in COLUMNS), table(cells)  # fmt: skip
    assert all(cells["camera and tracked object together", c.name][0] == ("refused" if c.shared else "right")
               for c in COLUMNS), table(cells)  # fmt: skip
    # Through a clip's lens (core.refine's rows through the lens it holds) every path that solves one camera is
    # right, measured through the lens; the shared lens refuses it.
    assert all(cells["through the clip's lens", c.name][0] == ("refused" if c.shared else "right")
               for c in COLUMNS), table(cells)  # fmt: skip


@pytest.mark.parametrize("row", ROWS[1:], ids=[r.name for r in ROWS[1:]])
def test_the_matrix_rows_each_bite_somewhere(installed, row):
    """A feature of the matrix that changes nothing on any path would test nothing: each row's
    feature is seen (refused or warned about) on at least one path, except keying and subframes,
    which are right when done right."""
    if row.build in (keyed_camera, keyed_twice) and row.keyframe:
        pytest.skip("right on every path when keyed")
    if not row.bites:
        pytest.skip("right on every path when each camera is solved in its own photo's frame")
    outcomes = [verdict(row, c)[0] for c in COLUMNS]
    assert any(o in ("refused", "warning") for o in outcomes), outcomes
