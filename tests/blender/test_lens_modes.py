"""One lens for the whole shot (cam.tltc.lens_mode) and for every photo of a set (tltc.solve(shared=True)):
a noisy, glitching 200-frame shot solved Per Frame and with a Fixed lens; a Fixed lens keyed constant,
its distortion solved once; a Zoom; refusals; stopping with nothing keyed; undo."""

import importlib
import math
import re

import bpy
import numpy as np
import pytest
from mathutils import Matrix, Vector

from scenes import add_camera, add_mesh, addon, camera_state, fcurves

RENDER = (1280, 720)
LENS_MM = 35.0
TRACKS = 16
GLITCHED = (0, 1, 2)  # tracks that jump by GLITCH_PX on GLITCH_FRAMES frames each
GLITCH_PX = 30.0
GLITCH_FRAMES = 5
NOISE_PX = 0.5


def truth_matrix(t):
    """The camera that filmed the shot at t in [0, 1]: a dolly round the set, looking at it."""
    eye = Vector((9.0 * math.sin(0.2 + 0.7 * t), -9.0 * math.cos(0.2 + 0.7 * t), 3.0 + 1.2 * t))
    look = Vector((0.3 * t, 0.0, 0.2))
    rot = (look - eye).to_track_quat("-Z", "Y").to_matrix().to_4x4()
    return Matrix.Translation(eye) @ rot


def make_plate(tmp_path, size=(32, 18)):
    """A one-frame clip the shape of the render (its tracks' markers are frame coordinates)."""
    w, h = size
    img = bpy.data.images.new("Plate", w, h)
    img.pixels.foreach_set(np.ones(w * h * 4, dtype=np.float32))
    img.filepath_raw = str(tmp_path / "plate.png")
    img.file_format = "PNG"
    img.save()
    bpy.data.images.remove(img)
    return bpy.data.movieclips.load(str(tmp_path / "plate.png"))


def build_shot(scene, tmp_path, frames, *, noise=0.0, glitches=False, lens=None, zoom=None, seed=5):
    """A camera whose pins follow tracks of its Clip: the markers are where the true camera (a fixed
    35 mm lens, through the clip's `lens` (model, {name: value}) when given) sees the survey points,
    plus noise and glitches; zoom(t): the lens in mm instead. Returns (camera, clip, truth matrices,
    glitch frames per track)."""
    scene.render.resolution_x, scene.render.resolution_y = RENDER
    scene.frame_start, scene.frame_end = 1, frames
    rng = np.random.default_rng(seed)
    world = rng.uniform(-1.0, 1.0, (TRACKS, 3)) * (3.0, 3.0, 1.5)
    obj = add_mesh("Survey", world)
    cam = add_camera(lens=LENS_MM)
    clip = make_plate(tmp_path)
    cam.tltc.clip = clip
    bridge, plate = addon("bridge"), addon("plate")
    if lens is not None:
        model, values = lens
        clip.tracking.camera.distortion_model = model
        for name, value in values.items():
            setattr(clip.tracking.camera, name, value)
    intr = bridge.camera_data_to_intrinsics(scene.render, cam.data)
    distortion = plate.distortion(scene, cam)
    truths = [truth_matrix((f - 1) / max(frames - 1, 1)) for f in range(1, frames + 1)]
    glitch_at = {}
    if glitches:
        glitch_at = {k: sorted(rng.choice(np.arange(3, frames - 3), GLITCH_FRAMES, replace=False)) for k in GLITCHED}
    tracks = []
    for k in range(TRACKS):
        pin = cam.tltc.pins.add()
        pin.name, pin.object, pin.vertex, pin.track = f"T{k}", obj, k, f"T{k}"
        tracks.append(clip.tracking.tracks.new(name=pin.track, frame=1))
    for f, M in enumerate(truths, start=1):
        if zoom is not None:
            cam.data.lens = zoom((f - 1) / max(frames - 1, 1))
            intr = bridge.camera_data_to_intrinsics(scene.render, cam.data)
        camera = bridge.with_distortion(bridge.world_to_core(M, intr), distortion)
        px = camera.project(world) + rng.normal(0.0, noise, (TRACKS, 2)) * (noise > 0)
        if glitches:
            for k, at in glitch_at.items():
                if f in at:
                    angle = rng.uniform(0, 2 * math.pi)
                    px[k] += GLITCH_PX * np.array([math.cos(angle), math.sin(angle)])
        xy = bridge.pixels_to_frame(intr, px)
        for track, co in zip(tracks, xy, strict=True):
            track.markers.insert_frame(f, co=tuple(co))
    if lens is not None:  # the run starts from a pinhole clip: the lens is what it solves
        for name in values:
            setattr(clip.tracking.camera, name, 0.0)
    # The camera starts off its first frame's pose and lens.
    cam.matrix_world = Matrix.Translation((0.4, -0.3, 0.2)) @ truths[0]
    cam.data.lens = LENS_MM * 1.1
    bpy.context.view_layer.update()
    return cam, clip, truths, (glitch_at if glitches else {})


def keyed(id_data, path, index, frames):
    """(n,) the values keyed on `path`[index] at `frames` (NaN where there is no key)."""
    for fc in fcurves(id_data):
        if fc.data_path == path and fc.array_index == index:
            co = np.empty(2 * len(fc.keyframe_points))
            fc.keyframe_points.foreach_get("co", co)
            table = dict(zip(co[0::2].round(6), co[1::2], strict=True))
            return np.array([table.get(float(f), np.nan) for f in frames])
    return np.full(len(frames), np.nan)


def keyed_positions(cam, frames):
    return np.stack([keyed(cam, "location", i, frames) for i in range(3)], axis=1)


def jitter(positions):
    """The rms second difference of position from frame to frame."""
    d2 = positions[:-2] - 2.0 * positions[1:-1] + positions[2:]
    return float(np.sqrt(np.mean(np.sum(d2 * d2, axis=1))))


def actions_poor_fit():
    return addon("actions").POOR_FIT_PX


def run(lens_mode, frames, **kw):
    return addon("runs").solve_animation(bpy.context, frame_start=1, frame_end=frames, lens_mode=lens_mode, **kw)


def test_a_fixed_lens_beats_per_frame_on_a_noisy_glitching_shot(empty_scene, tmp_path):
    scene = empty_scene
    n = 200
    cam, clip, truths, glitch_at = build_shot(scene, tmp_path, n, noise=NOISE_PX, glitches=True)
    frames = np.arange(1, n + 1)
    true_positions = np.array([tuple(M.translation) for M in truths])
    assert cam.tltc.lens_mode == "AUTO" and cam.tltc.robust

    per_frame = run("PER_FRAME", n)
    assert per_frame.ok and not per_frame.failures, per_frame.message
    lens_pf = keyed(cam.data, "lens", 0, frames)
    jitter_pf = jitter(keyed_positions(cam, frames))
    assert all(p.outlier_frames == 0 for p in cam.tltc.pins)

    cam.tltc.smoothing = 1.0
    fixed = run(None, n)  # AUTO: footage, so one Fixed lens
    assert fixed.ok and not fixed.failures, fixed.message
    assert "with a Fixed lens" in fixed.message
    assert cam.tltc.auto_lens == "FIXED" and cam.tltc.auto_lens_reason.startswith("a zoom fits no better")
    lens_fx = keyed(cam.data, "lens", 0, frames)
    assert np.all(lens_fx == lens_fx[0])  # one focal length, keyed constant over the range
    positions = keyed_positions(cam, frames)
    jitter_fx = jitter(positions)

    err_pf = float(np.median(np.abs(lens_pf - LENS_MM)))
    err_fx = abs(float(lens_fx[0]) - LENS_MM)
    print(f"focal error: per frame median {err_pf:.4f} mm, fixed {err_fx:.4f} mm; "
          f"jitter: per frame {jitter_pf:.2e}, fixed {jitter_fx:.2e}, truth {jitter(true_positions):.2e}")  # fmt: skip
    assert 5.0 * err_fx <= err_pf
    assert 3.0 * jitter_fx <= jitter_pf
    assert np.abs(positions - true_positions).max() < 0.05

    # The glitches are found, on their frames only, reported and drawn there.
    counts = {p.name: p.outlier_frames for p in cam.tltc.pins}
    assert counts == {f"T{k}": (GLITCH_FRAMES if k in GLITCHED else 0) for k in range(TRACKS)}
    pins = addon("pins")
    for k, at in glitch_at.items():
        pin = cam.tltc.pins[k]
        assert pins.text_to_frames(pin.outlier_frame_list) == [int(f) for f in at]
        free = next(f for f in range(1, n + 1) if f not in at)
        assert pins.outlier_at(pin, int(at[0])) and not pins.outlier_at(pin, free)
    assert "3 pins left out as outliers" in fixed.message and "Pin 'T0' on 5 frames" in fixed.message
    assert all(0.0 < p.error < 2.0 for p in cam.tltc.pins)  # over the frames where each counted


def test_fixed_lens_solves_the_distortion_once(empty_scene, tmp_path):
    scene = empty_scene
    n = 24
    lens = ("POLYNOMIAL", {"k1": -0.08})
    cam, clip, truths, _ = build_shot(scene, tmp_path, n, lens=lens)
    cam.tltc.solve_distortion = "K1"
    cam.tltc.robust = False
    # Per Frame keeps refusing to solve the lens; a Zoom is refused with its own sentence.
    before = repr(camera_state(cam)), clip.tracking.camera.k1
    for mode, code in (("PER_FRAME", "animation_distortion"), ("ZOOM", "zoom_distortion")):
        outcome = run(mode, n)
        assert not outcome.ok and outcome.code == code, outcome.message
        assert (repr(camera_state(cam)), clip.tracking.camera.k1) == before
    cam.tltc.lens_mode = "ZOOM"
    with pytest.raises(RuntimeError, match="A Zoom lens cannot solve lens distortion"):
        bpy.ops.tltc.solve_animation(frame_start=1, frame_end=n)
    cam.tltc.lens_mode, cam.tltc.solve_shift = "FIXED", True
    assert bpy.ops.tltc.solve_animation(frame_start=1, frame_end=n) == {"FINISHED"}, cam.tltc.last_message
    assert clip.tracking.camera.k1 == pytest.approx(-0.08, rel=1e-4)
    frames = np.arange(1, n + 1)
    assert np.all(keyed(cam.data, "lens", 0, frames) == pytest.approx(LENS_MM, rel=1e-5))
    for axis in ("shift_x", "shift_y"):  # one principal point for the run too, keyed constant
        shift = keyed(cam.data, axis, 0, frames)
        assert np.all(shift == shift[0]) and abs(shift[0]) < 1e-5
    for f in (1, 12, 24):
        scene.frame_set(f)
        assert np.abs(np.array(cam.matrix_world) - np.array(truths[f - 1])).max() < 1e-4
    assert cam.tltc.last_rms < 1e-2
    assert cam.tltc.last_sigma_distortion[0] >= 0.0


def test_zoom_follows_a_zooming_lens_and_keys_outside_the_range_stay(empty_scene, tmp_path):
    scene = empty_scene
    n = 30

    def zoom(t):
        return 30.0 + 12.0 * t

    cam, clip, truths, _ = build_shot(scene, tmp_path, n, zoom=zoom)
    for f, x in ((0, 50.0), (40, 70.0)):
        cam.data.lens = x
        cam.data.keyframe_insert("lens", frame=f)
    cam.tltc.lens_mode, cam.tltc.focal_smoothing = "ZOOM", 1.0
    outcome = addon("runs").solve_animation(bpy.context, frame_start=2, frame_end=n - 1)
    assert outcome.ok and "with a Zoom lens" in outcome.message, outcome.message
    lens = keyed(cam.data, "lens", 0, np.arange(0, n + 11))
    assert lens[0] == 50.0 and lens[40] == 70.0 and np.isnan(lens[1]) and np.isnan(lens[n])
    want = [zoom((f - 1) / (n - 1)) for f in range(2, n)]
    assert lens[2:n] == pytest.approx(want, rel=1e-4)  # a zoom at constant speed: no second difference to smooth
    # A Fixed lens cannot follow it.
    cam.tltc.robust = False
    outcome = addon("runs").solve_animation(bpy.context, frame_start=2, frame_end=n - 1, lens_mode="FIXED")
    assert cam.tltc.last_rms > actions_poor_fit()  # noise-free tracks: a lens that cannot zoom misses them
    assert outcome.ok and outcome.level == "WARNING" and outcome.code == "poor_fit"
    assert outcome.message.startswith("The pins cannot all be matched (a zooming lens? set the Lens to Zoom)")


def zoom_40_49(t):
    """The issue's zoom: 40 to 49 mm over the shot."""
    return 40.0 + 9.0 * t


def track_errors(scene, cam, clip, frames):
    """(frames, tracks) the pixel distance, by Blender's own projection after frame_set, of each
    survey point from its track's marker (its target) at each frame."""
    from bpy_extras.object_utils import world_to_camera_view

    obj = bpy.data.objects["Survey"]
    W, H = scene.render.resolution_x, scene.render.resolution_y
    out = []
    for f in frames:
        scene.frame_set(int(f))
        dg = bpy.context.evaluated_depsgraph_get()
        ev = obj.evaluated_get(dg)
        row = []
        for k, pin in enumerate(cam.tltc.pins):
            v = world_to_camera_view(scene, cam.evaluated_get(dg), ev.matrix_world @ ev.data.vertices[k].co)
            co = clip.tracking.tracks[pin.track].markers.find_frame(int(f), exact=True).co
            row.append(math.hypot((v.x - co[0]) * W, (v.y - co[1]) * H))
        out.append(row)
    return np.array(out)


def test_auto_takes_a_zoom_when_the_tracks_zoom_and_records_why(empty_scene, tmp_path):
    """24 frames zooming 40 -> 49 mm, tracked with 0.3 px of noise: one focal length leaves 2.4 px
    (the lens up to 5 mm off), a zoom 0.37 px; Auto tests the two (F at 99%) and takes the zoom."""
    scene = empty_scene
    n = 24
    cam, clip, truths, _ = build_shot(scene, tmp_path, n, noise=0.3, zoom=zoom_40_49)
    assert cam.tltc.lens_mode == "AUTO"
    outcome = run(None, n)
    assert outcome.ok and outcome.level == "INFO", outcome.message
    assert "with a Zoom lens" in outcome.message and "Auto chose a zoom: one focal length leaves" in outcome.message
    assert cam.tltc.auto_lens == "ZOOM" and cam.tltc.auto_lens_reason.startswith("a zoom fits better: one focal")
    frames = np.arange(1, n + 1)
    lens = []
    for f in frames:
        scene.frame_set(int(f))
        lens.append(cam.data.lens)
    lens_error = np.abs(np.array(lens) - [zoom_40_49((f - 1) / (n - 1)) for f in frames])
    errors = track_errors(scene, cam, clip, frames)
    rms = float(np.sqrt(np.mean(errors**2)))
    print(f"Auto on a zoom: lens off by {lens_error.max():.3f} mm at most, tracks {rms:.3f} px rms")
    assert lens_error.max() < 0.5 and rms < 0.6  # the noise is 0.42 px rms (0.3 per coordinate)


def test_a_fixed_run_the_data_reject_is_a_warning_with_the_evidence(empty_scene, tmp_path):
    scene = empty_scene
    n = 24
    cam, clip, truths, _ = build_shot(scene, tmp_path, n, noise=0.3, zoom=zoom_40_49)
    outcome = run("FIXED", n)
    assert outcome.ok and outcome.level == "WARNING" and outcome.code == "zoom_fits_better", outcome.message
    assert re.search(r"one focal length leaves [0-9.]+ px, a zoom 0\.3[0-9]* px", outcome.message), outcome.message
    assert not outcome.message.startswith("Solved") and "set the Lens to Zoom" in outcome.message
    errors = track_errors(scene, cam, clip, np.arange(1, n + 1))
    assert float(np.sqrt(np.mean(errors**2))) > 1.5  # keyed as asked: one focal length, which misses the tracks
    assert cam.tltc.auto_lens == ""  # not an Auto run


def test_auto_keeps_one_focal_length_when_a_zoom_fits_no_better(empty_scene, tmp_path):
    scene = empty_scene
    n = 24
    for seed in range(3):
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        cam, clip, truths, _ = build_shot(scene, tmp_path, n, noise=NOISE_PX, seed=seed)
        cam.tltc.smoothing = float(seed)
        outcome = run(None, n)
        assert outcome.ok and outcome.level == "INFO" and "with a Fixed lens" in outcome.message, outcome.message
        assert cam.tltc.auto_lens == "FIXED" and cam.tltc.auto_lens_reason.startswith("a zoom fits no better")
        assert cam.data.lens == pytest.approx(LENS_MM, abs=0.1)


class Labels:
    """A layout that records the labels and properties a panel draws."""

    def __init__(self, log=None):
        self.log = [] if log is None else log
        self.active = self.enabled = True

    def row(self, **_):
        return Labels(self.log)

    column = row

    def separator(self, **_):
        pass

    def label(self, text="", **_):
        self.log.append(("label", text))

    def prop(self, data, name, **_):
        self.log.append((name, None))

    def texts(self):
        return [t for kind, t in self.log if kind == "label"]


def test_auto_on_an_orthographic_camera_says_why_and_the_run_names_its_lens(empty_scene, tmp_path):
    scene = empty_scene
    n = 6
    cam, clip, truths, _ = build_shot(scene, tmp_path, n)
    cam.data.type, cam.data.ortho_scale = "ORTHO", 8.0
    layout = Labels()
    assert not addon("panel")._draw_lens_mode(layout, cam, bpy.context)
    assert layout.texts() == ["Per Frame: the camera is orthographic"]  # the pins follow tracks: not the reason
    outcome = run(None, n)
    assert outcome.ok or outcome.level == "WARNING", outcome.message
    assert "with a Per Frame lens (Auto: the camera is orthographic" in outcome.message, outcome.message


def test_the_panel_shows_what_auto_chose_and_never_fits(empty_scene, tmp_path, monkeypatch):
    scene = empty_scene
    n = 24
    cam, clip, truths, _ = build_shot(scene, tmp_path, n, noise=0.3, zoom=zoom_40_49)
    panel, core = addon("panel"), importlib.import_module("bl_ext.user_default.tltc.core")
    layout = Labels()
    assert panel._draw_lens_mode(layout, cam, bpy.context)
    assert layout.texts() == ["Fixed or Zoom: pins follow tracks, the run tests for a zoom"]
    assert run(None, n).ok
    with monkeypatch.context() as m:  # drawing solves nothing
        for name in ("solve", "solve_views"):
            m.setattr(core, name, lambda *a, **k: pytest.fail("the panel solved"))
        layout = Labels()
        assert panel._draw_lens_mode(layout, cam, bpy.context)
    shown = " ".join(layout.texts()[1:])
    assert shown.startswith("Last run: Zoom, a zoom fits better: one focal length leaves"), shown
    # The panel's Auto is the run's, over the run's pins: a pin whose Enabled is keyed takes part.
    for k, pin in enumerate(cam.tltc.pins):
        pin.track = "T0" if k == 0 else ""
    pin = cam.tltc.pins[0]
    pin.enabled = False
    pin.keyframe_insert("enabled", frame=1)
    pin.enabled = True
    pin.keyframe_insert("enabled", frame=10)
    scene.frame_set(1)
    assert not cam.tltc.pins[0].enabled
    assert panel._draw_lens_mode(Labels(), cam, bpy.context)
    setup = addon("solve_setup").build(bpy.context, keyframe=True, rows=addon("pins").taking_part(cam.tltc),
                                       read_targets=False)  # fmt: skip
    assert addon("animation").resolve_lens_mode("AUTO", setup) == "FIXED"


def test_stop_keys_nothing_and_the_whole_run_is_one_undo_step(empty_scene, tmp_path):
    scene = empty_scene
    n = 20
    cam, clip, truths, _ = build_shot(scene, tmp_path, n, noise=NOISE_PX)
    scene.frame_set(7)
    before = repr(camera_state(cam))
    run_ = addon("runs").prepare(bpy.context, frame_start=1, frame_end=n)
    assert run_.lens_mode == "FIXED"
    for _ in range(12):
        assert run_.step(bpy.context)
    assert run_.progress_line() == f"tltc: read frame 12 (12/{n})"
    outcome = run_.finish(stopped=True)
    assert not outcome.ok and outcome.stopped and outcome.code == "stopped"
    assert "Stopped at frame 12" in outcome.message and "nothing keyed" in outcome.message
    assert repr(camera_state(cam)) == before and scene.frame_current == 7
    assert not fcurves(cam) and not fcurves(cam.data)

    bpy.ops.ed.undo_push(message="before the run")
    assert bpy.ops.tltc.solve_animation(frame_start=1, frame_end=n) == {"FINISHED"}
    assert fcurves(cam) and cam.data.lens == pytest.approx(LENS_MM, rel=2e-3)
    bpy.ops.ed.undo_push(message="after the run")
    bpy.ops.ed.undo()
    cam = bpy.data.objects["Camera"]
    assert not fcurves(cam) and not fcurves(cam.data)
    assert cam.data.lens == pytest.approx(LENS_MM * 1.1)


def test_joint_runs_refuse_what_they_cannot_do(empty_scene, tmp_path):
    scene = empty_scene
    cam, clip, truths, _ = build_shot(scene, tmp_path, 6)
    # a focal prior is taken by the joint solve (core.solve_views' priors), on the shared focal
    cam.tltc.use_focal_prior, cam.tltc.focal_prior, cam.tltc.focal_prior_sigma = True, LENS_MM, 0.5
    outcome = run("FIXED", 6)
    assert outcome.ok, outcome.message
    assert cam.data.lens == pytest.approx(LENS_MM, rel=2e-3)
    cam.tltc.use_focal_prior = False
    line = cam.tltc.lines.add()
    line.kind, line.axis, line.start, line.end = "DIRECTION", "X", (0.2, 0.3), (0.6, 0.35)
    outcome = run("FIXED", 6)
    assert not outcome.ok and outcome.code == "joint_lines", outcome.message
    cam.tltc.lines.clear()
    cam.data.type = "ORTHO"
    outcome = run("FIXED", 6)
    assert not outcome.ok and outcome.code == "joint_orthographic", outcome.message
    cam.data.type = "PERSP"
    # A frame with too few pins for its pose keeps the previous frame's camera and is reported.
    for track in clip.tracking.tracks[2:]:
        track.markers.find_frame(4, exact=True).mute = True
    outcome = run("FIXED", 6)
    assert outcome.ok and [f for f, _ in outcome.failures] == [4], outcome.message
    assert "frame 4: 2 pins active, a frame's pose needs 3" in outcome.message
    loc = keyed_positions(cam, np.arange(1, 7))
    assert loc[3] == pytest.approx(loc[2])


# -- Photos of one set: every camera using one camera data, one lens ----------------------------------

SET_LENS = 42.0
EYES = ((8.0, -6.0, 3.0), (-7.0, -7.5, 4.0), (2.0, -10.0, 1.5))


def photo_set(scene, rng, noise=0.0):
    """Three camera objects sharing one camera data (one lens, 42 mm), each with its own pins on the
    set at their true projections (plus noise); all then pushed off their shots and the lens to 35 mm."""
    from scenes import aim, nudge_camera, pin_vertices

    scene.render.resolution_x, scene.render.resolution_y = RENDER
    obj = add_mesh("Set", rng.uniform(-1.0, 1.0, (30, 3)) * (3.0, 3.0, 1.5))
    first = add_camera(lens=SET_LENS)
    cams = [first]
    for k in range(1, len(EYES)):
        other = bpy.data.objects.new(f"Photo{k}", first.data)
        scene.collection.objects.link(other)
        cams.append(other)
    truths = []
    for k, (cam, eye) in enumerate(zip(cams, EYES, strict=True)):
        aim(cam, eye, roll=0.05 * k)
        pin_vertices(cam, obj, range(10 * k, 10 * k + 10) if k else range(12))
        for pin in cam.tltc.pins:
            pin.target = tuple(np.array(pin.target) + rng.normal(0.0, noise, 2) / RENDER)
        truths.append(np.array(cam.matrix_world))
    for cam in cams:
        scene.camera = cam
        nudge_camera(cam, degrees=3.0, move=0.3, lens_factor=1.0)
    first.data.lens = 35.0
    scene.camera = first
    bpy.context.view_layer.update()
    return cams, truths


def test_shared_lens_recovers_the_lens_and_every_pose(empty_scene, rng):
    scene = empty_scene
    cams, truths = photo_set(scene, rng)
    assert cams[0].data.users == 3
    names = [c.name for c in cams]
    bpy.ops.ed.undo_push(message="before")
    assert bpy.ops.tltc.solve(shared=True, keyframe=True) == {"FINISHED"}
    cams = [bpy.data.objects[n] for n in names]
    assert cams[0].data.lens == pytest.approx(SET_LENS, rel=1e-5)
    for cam, truth in zip(cams, truths, strict=True):
        assert np.abs(np.array(cam.matrix_world) - truth).max() < 1e-4, cam.name
        assert all(0.0 <= p.error < 1e-2 for p in cam.tltc.pins)  # measured through each camera as written
        assert fcurves(cam)  # each camera keyed
    assert "Solved 3 cameras sharing 'Camera' with one lens 42 mm" in cams[0].tltc.last_message
    bpy.ops.ed.undo_push(message="after")
    bpy.ops.ed.undo()  # one step takes back every camera and the lens
    cams = [bpy.data.objects[n] for n in names]
    assert cams[0].data.lens == pytest.approx(35.0) and not any(fcurves(c) for c in cams)
    assert all(np.abs(np.array(c.matrix_world) - t).max() > 0.1 for c, t in zip(cams, truths, strict=True))


def test_shared_lens_on_noisy_photos_beats_each_alone(empty_scene, rng):
    scene = empty_scene
    cams, truths = photo_set(scene, rng, noise=1.0)
    alone = []
    for cam in cams:
        scene.camera = cam
        cam.data.lens = 35.0
        assert bpy.ops.tltc.solve() == {"FINISHED"}
        alone.append(cam.tltc.last_sigma_lens)
    scene.camera = cams[0]
    cams[0].data.lens = 35.0
    assert bpy.ops.tltc.solve(shared=True) == {"FINISHED"}
    sigma = cams[0].tltc.last_sigma_lens
    assert all(c.tltc.last_sigma_lens == sigma for c in cams)
    assert 0.0 < sigma < min(alone), (sigma, alone)  # the photos together know the lens better than any one
    assert abs(cams[0].data.lens - SET_LENS) < 3.0 * sigma


def test_shared_lens_puts_every_camera_back_when_one_is_written_wrong(empty_scene, rng):
    scene = empty_scene
    cams, truths = photo_set(scene, rng)
    x = cams[2].matrix_world.translation.x
    limit = cams[2].constraints.new("LIMIT_LOCATION")  # binds only where the solved camera goes
    limit.use_min_x = limit.use_max_x = True
    limit.min_x, limit.max_x = x - 1e-3, x + 1e-3
    bpy.context.view_layer.update()
    before = [repr(camera_state(c)) for c in cams]
    outcome = addon("shared_lens").solve_shared(bpy.context, keyframe=False)
    assert not outcome.ok and outcome.code == "written_differs" and "Photo2" in outcome.message, outcome.message
    assert [repr(camera_state(c)) for c in cams] == before
    # A camera of the set without pins keeps its pose and is named.
    cams[2].constraints.remove(limit)
    for pin in cams[2].tltc.pins:
        pin.enabled = False
    bpy.context.view_layer.update()
    pose = np.array(cams[2].matrix_world)
    outcome = addon("shared_lens").solve_shared(bpy.context, keyframe=False)
    assert outcome.ok and "'Photo2' left as it is (no enabled pins)" in outcome.message, outcome.message
    assert cams[0].data.lens == pytest.approx(SET_LENS, rel=1e-5)
    assert np.abs(np.array(cams[2].matrix_world) - pose).max() == 0.0


def test_panel_shows_the_lens_mode_and_the_shared_lens_button(empty_scene, rng, tmp_path):
    from test_distortion_addon import Layout

    scene = empty_scene
    panel = addon("panel")
    cams, _ = photo_set(scene, rng)
    assert panel.shares_lens(scene, cams[0]) and panel.shares_lens(scene, cams[1])
    layout = Layout()
    assert not panel._draw_lens_mode(layout, cams[0])  # Auto without tracks: Per Frame
    assert [name for name, _ in layout.log] == ["lens_mode", "smoothing", "focal_smoothing"]
    cams[0].tltc.pins[0].track = "T0"
    assert panel._draw_lens_mode(Layout(), cams[0])  # Auto with a track: Fixed
    cams[0].tltc.lens_mode = "ZOOM"
    assert panel._draw_lens_mode(Layout(), cams[0])
    cams[0].tltc.lens_mode = "PER_FRAME"
    assert not panel._draw_lens_mode(Layout(), cams[0])
    lone = add_camera()
    assert not panel.shares_lens(scene, lone)


def test_joint_runs_and_the_shared_lens_refuse_what_every_solve_refuses(empty_scene, rng):
    """The one set-up: a Fixed run and Solve Shared Lens refuse each bad set-up of test_one_setup
    with Solve Camera's code and sentence, the camera left as it was."""
    from test_one_setup import BAD

    from scenes import pinned_rig

    scene = empty_scene
    actions, animation, refusals, shared_lens = (addon(n) for n in ("actions", "animation", "refusals",
                                                                     "shared_lens"))  # fmt: skip
    for code, make_bad in sorted(BAD.items()):
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.render.resolution_x, scene.render.resolution_y = RENDER
        obj, cam = pinned_rig(rng, 8)
        scene.tool_settings.use_keyframe_insert_auto = True
        make_bad(scene, obj, cam)
        bpy.context.view_layer.update()
        before = repr(camera_state(cam))
        outcome = actions.solve_camera(bpy.context, keyframe=True)
        assert not outcome.ok and outcome.code == code, (code, outcome.message)
        for mode in ("FIXED", "ZOOM"):
            with pytest.raises(refusals.Refusal) as refused:
                addon("runs").prepare(bpy.context, frame_start=1, frame_end=5, lens_mode=mode)
            assert (refused.value.code, refused.value.message) == (code, outcome.message)
        shared = shared_lens.solve_shared(bpy.context, keyframe=True)
        assert (shared.ok, shared.code, shared.message) == (False, code, outcome.message)
        assert repr(camera_state(cam)) == before, code


def test_a_fixed_lens_the_tracks_cannot_see_is_warned_as_in_a_single_solve(empty_scene, tmp_path):
    """K1 and K2 solved from tracks that stay near the frame's centre: the corners' bend is a guess,
    and the run says so with the single solve's code and sentence."""
    scene = empty_scene
    n = 24
    cam, clip, truths, _ = build_shot(scene, tmp_path, n, noise=0.3, lens=("POLYNOMIAL", {"k1": -0.05, "k2": 0.03}))
    cam.tltc.solve_distortion, cam.tltc.lens_mode = "K1_K2", "FIXED"
    outcome = run(None, n)
    assert outcome.ok and outcome.level == "WARNING", outcome.message
    assert "the pins cannot tell the lens distortion (k1, k2) apart from the focal length and pose" in outcome.message
    assert "distortion_unconstrained" in [w.code for w in cam.tltc.warnings]
    print(f"k2 {clip.tracking.camera.k2:.3f} +- {cam.tltc.last_sigma_distortion[1]:.3f} (true 0.03)")
    assert cam.tltc.last_sigma_distortion[1] > 0.03
