"""The one place a solve is set up: from the scene, the camera, its pins and whether it will be
keyed, to what is solved, the start camera, the points, targets and weights, and the key paths of
the solved channels, or a Refusal with its sentence. Solve Camera, the panel's warnings, the drag
and the animation run all start here, so they refuse the same things in the same words."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .. import core
from . import bridge, channels, keyframes, line_pins, modes, pins, plate, refusals, rig
from .channels import Solved
from .refusals import Refusal

# cam.tltc.solve_distortion -> the coefficients core solves (core's names, in the model's order).
DISTORTION = {"NONE": (), "K1": ("k1",), "K1_K2": ("k1", "k2")}


def solved_from(settings) -> Solved:
    """What cam.tltc lets a solve change, and how stiffly."""
    return Solved(
        focal=settings.solve_focal,
        location=settings.solve_location,
        rotation=settings.solve_rotation,
        shift=settings.solve_shift,
        stiffness=(
            settings.stiffness_focal,
            settings.stiffness_location,
            settings.stiffness_rotation,
            settings.stiffness_shift,
        ),
        distortion=DISTORTION[settings.solve_distortion],
    )


@dataclass
class SolveSetup:
    """A solve, ready to run: `solve()` calls core.solve with everything it needs."""

    scene: object
    cam: object
    pins: pins.PinSet
    solved: Solved
    paths: list  # data paths of the solved channels: what is written, and keyed
    intr: bridge.Intrinsics
    start: core.Camera  # with the clip's lens distortion, when the camera has a clip
    space: np.ndarray  # parent_space(): world = space @ basis
    points: np.ndarray  # (m, 3) world
    weights: np.ndarray  # (m,)
    targets: np.ndarray | None  # (m, 2) core pixels, None when each frame brings its own
    keyframe: bool
    lines: line_pins.LineSet = None  # the lines taking part (cam.tltc.lines)
    line_arrays: line_pins.LineArrays = None  # their edges and directions as core takes them
    render: object = None  # the frame the camera is solved in: render_of()
    from_clip: dict = dataclasses.field(default_factory=dict)  # camera data values its clip's calibration sets
    from_clip_note: str = ""  # what they change, for the report ("" when nothing)
    rig: rig.Rig = None  # what the solve moves: the camera, or its tracked object (issue 21)
    pose: rig.Pose = None  # what the frame's channels are written through, read when set up
    left_out: int = 0  # pins (and lines) not on the tracked object, left out of an object's solve

    @property
    def mover(self):
        """The object whose location and rotation the solve writes: the camera, or its tracked object."""
        return self.cam if self.rig is None else self.rig.mover

    @property
    def settings(self):
        return self.cam.tltc

    @property
    def distortion(self):
        """The clip's lens distortion (a core.Distortion, in render pixels), or None."""
        return getattr(self.start, "distortion", None)

    def solve(self, targets=None, start=None, weights=None, points=None, lines=None, solved=None,
              **options) -> core.Solution:  # fmt: skip
        """core.solve on this set-up (any of its arrays, its lines (a line_pins.LineArrays), the start
        or what is solved (a channels.Solved) replaced); options: initialize, restart, robust,
        threshold, max_iterations."""
        lines = self.line_arrays if lines is None else lines
        return core.solve(
            self.points if points is None else points,
            self.targets if targets is None else targets,
            self.start if start is None else start,
            weights=self.weights if weights is None else weights,
            **(self.solved if solved is None else solved).core_options(),
            **(lines.options() if lines is not None else {}),
            **options,
        )

    def own_start(self, robust: bool, threshold: float) -> core.Camera:
        """Where this set-up starts in a joint solve (a photo set's shared lens, Solve For Both): its own
        solve from anywhere (its camera, or its pins alone) when that gives a sane camera, else the
        camera as it is."""
        try:
            sol = self.solve(robust=robust, threshold=threshold)
            if sol.degenerate is None and sol.converged and not sol.behind:
                return sol.camera
        except ValueError:
            pass
        return self.start

    def focal_spread(self, weights=None, lines=None, noise: float = 1.0) -> core.FocalSpread:
        """How well the pins determine the focal length at the start camera: its standard deviation in
        pixels at `noise` pixels of pin noise, and the redundancy (core.focal_spread; sigma inf when they
        cannot, 0 when it is not solved or the camera is orthographic)."""
        if self.intr.orthographic or "focal" in self.solved.lock:
            return core.FocalSpread(0.0, 0)
        lines = self.line_arrays if lines is None else lines
        try:
            return core.focal_spread(
                self.points, self.targets, self.start, noise=noise,
                weights=self.weights if weights is None else weights, **self.solved.core_options(),
                **(lines.options() if lines is not None else {}),
            )  # fmt: skip
        except ValueError:
            return core.FocalSpread(float("inf"), 0)

    def read_lines(self, context, xy=None, weights=None) -> line_pins.LineArrays:
        """The set-up's lines read again from the scene as it is now (an animation's frame): their
        ends where the frame puts them, their start and end (or `xy`) as keyed there."""
        return line_pins.read(context.evaluated_depsgraph_get(), self.lines, self.intr, self.cam, xy, weights)

    def intrinsics_now(self) -> bridge.Intrinsics:
        """The camera's intrinsics as the scene has them now (an animation's frame), in the frame it
        is solved in, with the values its clip's calibration sets (from_clip)."""
        return self.intrinsics_of(self.cam.data, self.from_clip)

    def intrinsics_of(self, data, values=None) -> bridge.Intrinsics:
        """The intrinsics of camera data `data` (the camera's now, or as evaluated) in the frame the
        pins live in (plate.solve_frame: the plate's under overscan), with `values` replaced."""
        render, data = plate.solve_frame(self.scene, self.cam, self.render, data)
        return bridge.camera_data_to_intrinsics(render, bridge.CameraData.of(data, **(values or {})))

    @property
    def frame_render(self):
        """The frame the pins live in, in the shape of scene.render (plate.solve_frame's)."""
        return plate.solve_frame(self.scene, self.cam, self.render)[0]

    @property
    def clip_parts(self) -> tuple:
        """What a solve writes into the camera's clip from the camera (plate.written_parts)."""
        return plate.written_parts(self.cam, self.solved)

    def channel_values(self, camera: core.Camera, compat=None, intr=None, pose=None) -> dict:
        """Every channel's value for a solved camera (in the solve's frame; the solved ones are those in
        `paths`), through the set-up's pose and intrinsics or a frame's."""
        return self.rig.values(camera, self.intr if intr is None else intr, self.pose if pose is None else pose,
                               compat)  # fmt: skip

    def pose_now(self) -> rig.Pose:
        """The pose the channels are written through as the scene has it now (an animation's frame)."""
        return self.rig.pose()

    def frame_points(self, world_points, pose=None) -> np.ndarray:
        """(m, 3) world points in the solve's frame (the tracked object's, at the set-up's pose or `pose`)."""
        return self.rig.to_frame(world_points, self.pose if pose is None else pose)

    def start_now(self, intr, pose, posed=None) -> core.Camera:
        """The camera as the scene has it now in the solve's frame, with the clip's lens; at the pose of
        `posed` (a core.Camera) instead where given (a run that solves the pose carries its own on)."""
        if posed is not None:
            projection = "orthographic" if intr.orthographic else "perspective"
            return core.Camera(intr.focal, intr.principal_point, posed.rotation, posed.position, intr.aspect,
                               projection, self.distortion)  # fmt: skip
        return bridge.with_distortion(self.rig.start(intr, pose), self.distortion)


def with_priors(cam, solved: Solved, intr) -> tuple:
    """(solved with cam.tltc's priors in core's units, the focal length in pixels to hold exactly
    when the focal prior's sigma is 0, else None): Refusal for a prior an orthographic camera has
    no use for."""
    settings = cam.tltc
    priors, held = [], None
    if settings.use_focal_prior and solved.focal:
        if intr.orthographic:
            raise Refusal(
                "prior_orthographic",
                f"Camera '{cam.name}' is orthographic: it has no focal length for the Focal Prior; turn the prior off",
            )
        f0 = intr.lens_to_focal(settings.focal_prior)
        sd = intr.lens_to_focal(settings.focal_prior_sigma)
        if sd > 0.0:
            priors.append(("focal", f0, sd))
        else:
            held = f0
            solved = dataclasses.replace(solved, hold_focal=True)
    if settings.roll_prior and solved.rotation and not intr.orthographic and settings.solve_for == "CAMERA":
        # a level horizon is the camera's: an object's solve holds the camera (issue 21)
        priors.append(("roll", 0.0, math.radians(settings.roll_prior_sigma)))
    return dataclasses.replace(solved, priors=tuple(priors)), held


def check_lines(cam, intr, lineset) -> None:
    """Lines need a perspective camera: an orthographic view has no vanishing points."""
    if len(lineset) and intr.orthographic:
        raise Refusal(
            "lines_orthographic",
            f"Camera '{cam.name}' is orthographic, which has no vanishing points or perspective for lines to fix: "
            "disable its lines, or make it perspective",
        )


def render_of(scene, cam):
    """The frame the camera is solved in: the scene's render for the scene's camera (what Blender
    shows it in), else its matched photo's size and pixel aspect (what Make Active gives it, at the
    render's percentage), else the scene's render."""
    settings = cam.tltc
    if cam == scene.camera or min(settings.photo_resolution) <= 0:
        return scene.render
    if settings.overscan > 0:  # what Make Active gives it: its overscan render (issue 23)
        return bridge.RenderFrame(*settings.overscan_frame[:2], *settings.photo_pixel_aspect,
                                  scene.render.resolution_percentage)  # fmt: skip
    return bridge.RenderFrame(*settings.photo_resolution, *settings.photo_pixel_aspect,
                              scene.render.resolution_percentage)  # fmt: skip


def from_clip_note(cam, values: dict) -> str:
    """'lens 35 -> 42.5 mm and shift (0, 0) -> (-0.0094, 0.0125) of camera data 'x', from the
    calibrated tracking camera of clip 'y'' for the report ("" without values)."""
    if not values:
        return ""
    data, parts = cam.data, []
    if "lens" in values:
        parts.append(f"lens {data.lens:.4g} -> {values['lens']:.4g} mm")
    if "shift_x" in values:
        parts.append(f"shift ({data.shift_x:.4g}, {data.shift_y:.4g}) -> ({values['shift_x']:.4g}, "
                     f"{values['shift_y']:.4g})")  # fmt: skip
    return (f"{' and '.join(parts)} of camera data '{data.name}', from the calibrated tracking camera of clip "
            f"'{cam.tltc.clip.name}'")  # fmt: skip


def sync_edit_meshes(pinset) -> None:
    """Meshes in Edit Mode keep their edits in a BMesh: bring them into the mesh before reading."""
    for obj in {p.object for p in pinset.items if p.object is not None and p.object.mode == "EDIT"}:
        obj.update_from_editmode()


def build(context, *, keyframe: bool, rows=None, read_targets: bool = True, sync: bool = True,
          line_rows=None, camera=None, from_clip=None, part=None) -> SolveSetup:  # fmt: skip
    """Check everything and read the scene for a solve of the scene's active camera (or of the camera
    object `camera`) at the current frame. rows: the pins taking part (indices in cam.tltc.pins;
    default the enabled ones with a weight); line_rows: the lines taking part (in cam.tltc.lines;
    default the enabled ones with a weight); read_targets: False when the targets come from elsewhere
    (animation frames); sync: bring Edit Mode meshes up to date first (not from a draw callback);
    from_clip: the camera data values to take (default those its clip's calibration sets,
    plate.calibration). A camera object other than the scene's camera is solved in its own photo's
    frame (render_of). part: with Solve For Both (issue 21), which of its two solves, modes.CAMERA (the
    pins not on the tracked object; the default) or modes.OBJECT (those on it). Raises Refusal."""
    scene = context.scene
    cam = refusals.active_camera(scene) if camera is None else camera
    settings = cam.tltc
    collection = settings.pins
    rows = pins.enabled_rows(collection) if rows is None else np.asarray(rows, dtype=int)
    line_rows = line_pins.enabled_rows(settings.lines) if line_rows is None else np.asarray(line_rows, dtype=int)
    if len(rows) == 0 and len(line_rows) == 0:
        raise Refusal(
            "no_pins", f"Camera '{cam.name}' has no enabled pins: click vertices with the Through-the-Lens tool in "
            "the camera view (Numpad 0), or select some and press + under Pins; or enable some"
        )
    solved = solved_from(settings)
    refusals.check_camera(cam, solved)
    both = settings.solve_for == modes.BOTH
    moving = rig.Rig(cam, (part or modes.CAMERA) if both else settings.solve_for)
    if both and moving.moves_object:  # the object's part of Both: its location and rotation, always
        solved = dataclasses.replace(solved, location=True, rotation=True)
    rows, line_rows, left_out = _on_mover(moving, collection, rows, line_rows, both)
    render = render_of(scene, cam)
    refusals.check_overscan(cam, render, solved)  # issue 23
    frame_render, frame_data = plate.solve_frame(scene, cam, render)  # the plate's, under overscan
    intr = bridge.camera_data_to_intrinsics(frame_render, frame_data)
    refusals.check_solved(cam, solved, intr)
    refusals.check_clip(cam, solved, intr)
    solved, focal_held = with_priors(cam, solved, intr)
    distortion = plate.distortion(scene, cam, frame_render)
    solved = dataclasses.replace(solved, lens=distortion is not None)
    if from_clip is None:
        from_clip = plate.calibration(cam, solved, frame_data) if solved.lens else {}
    if from_clip:  # the clip is the truth about what is not solved: the camera takes it
        refusals.check_overscan_calibration(cam, from_clip)
        intr = bridge.camera_data_to_intrinsics(frame_render, bridge.CameraData.of(frame_data, **from_clip))
    mover = moving.mover
    space = channels.parent_space(mover)
    if moving.moves_object:
        check_object(moving, solved)
    else:
        refusals.check_writable(cam, solved, channels.is_constrained(cam, space))
    paths = channels.solved_paths(cam, solved, mover) + [p for p in channels.DATA_PATHS if p in from_clip]
    if keyframe:
        refusals.check_keyable(mover, keyframes.locked_channels(cam, paths, mover),
                               keyframes.muted_channels(cam, paths, mover))  # fmt: skip
    lineset = line_pins.LineSet(settings.lines, line_rows)
    check_lines(cam, intr, lineset)
    pinset = pins.PinSet(collection, rows)
    weights = pinset.weights()
    if sync:
        sync_edit_meshes(pinset)
        lineset.sync_edit_meshes()
    depsgraph = context.evaluated_depsgraph_get()
    pose = moving.pose()
    points = moving.to_frame(pins.world_positions(depsgraph, pinset, cam), pose)
    line_arrays = line_pins.read(depsgraph, lineset, intr, cam)
    start = bridge.with_distortion(moving.start(intr, pose), distortion)
    if focal_held is not None:  # a focal prior with sigma 0: the prior's focal, locked
        start = start.replace(focal=focal_held)
    targets = pinset.targets(intr) if read_targets else None
    return SolveSetup(scene, cam, pinset, solved, paths, intr, start, space, points, weights, targets, keyframe,
                      lineset, line_arrays, render, dict(from_clip), from_clip_note(cam, from_clip), moving, pose,
                      left_out)  # fmt: skip


def _on_mover(moving, collection, rows, line_rows, both=False) -> tuple:
    """(rows, line_rows, how many were left out): for a tracked object's solve, the pins on the object
    and its children (they move with it); lines are left out (their directions are the world's). For
    the camera's part of Solve For Both, the pins not on it (and no lines: the joint solve takes
    none). Refusal when no pin is on the object (or, in the camera's part, off it)."""
    if not moving.moves_object and not both:
        return rows, line_rows, 0
    obj = rig.tracked(moving.cam)
    on = np.array([pins.moves_with(collection[int(r)].object, obj) for r in rows], dtype=bool)
    if not moving.moves_object:
        kept = rows[~on] if len(rows) else rows
        if len(kept) == 0:
            raise Refusal(
                "no_camera_pins",
                f"Every enabled pin is on the tracked object '{obj.name}': with Solve For Both, pins on the rest of "
                "the scene solve the camera. Pin some, or set Solve For to Object",
            )
        return kept, line_rows[:0], int(len(line_rows))
    kept = rows[on] if len(rows) else rows
    if len(kept) == 0:
        raise Refusal(
            "no_object_pins",
            f"No enabled pin is on the tracked object '{obj.name}' or its children: pin its vertices (with Solve "
            "For set to Object, only they solve it)",
        )
    return kept, line_rows[:0], int(len(rows) - len(kept) + len(line_rows))


def check_object(moving, solved) -> None:
    """The refusals of an object's solve (issue 21) on what it writes: the object's location and
    rotation (linked, not finite, sheared, constraints, drivers) and the camera data's lens and shift.
    Its location held while its rotation is solved is a turn about its origin, which a camera's view
    cannot hold: refused."""
    cam, obj = moving.cam, moving.mover
    if solved.rotation and not solved.location:
        raise Refusal(
            "object_rotation_only",
            f"Camera '{cam.name}' solves the rotation of '{obj.name}' with its location held, which this version "
            "cannot solve for an object: turn Location on too (or off with Rotation)",
        )
    refusals.check_transform(obj)
    pose = dataclasses.replace(solved, focal=False, shift=False)
    refusals.check_writable(obj, pose, channels.is_constrained(obj))
    lens = dataclasses.replace(solved, location=False, rotation=False)
    refusals.check_writable(cam, lens, False)
