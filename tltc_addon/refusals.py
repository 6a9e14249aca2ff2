"""Why a solve cannot be done: each check raises a Refusal with a stable code and a sentence that
says what to fix, before anything in the scene changes. The rule: refuse what would make the
camera written into Blender differ from the one solved (and check that again after writing),
nothing else."""

from __future__ import annotations

import math

from . import bridge, numbers, plate
from .channels import rotation_path
from .modes import PER_FRAME, ZOOM
from .refusal import Refusal

# Drivers on these object channels change the camera's pose; scale does not (it is kept).
_DELTA_LOCATION = ("delta_location",)
_DELTA_ROTATION = ("delta_rotation_euler", "delta_rotation_quaternion")
# How far (relative) a solved value may sit outside a property's range and still be set to its
# bound: a lens of exactly 1 mm comes back from float32 targets as 0.99999 mm. What the clamp
# changes is measured after writing like everything else.
_RANGE_SLACK = 1e-4


def active_camera(scene):
    cam = scene.camera
    if cam is None or cam.type != "CAMERA":
        raise Refusal("no_camera", "The scene has no active camera: set one in Scene Properties > Camera")
    return cam


def named(obj) -> str:
    """How a report names an object a solve writes: "Camera 'Camera'", "Object 'Head'"."""
    return f"{'Camera' if obj.type == 'CAMERA' else 'Object'} '{obj.name}'"


def check_overscan(cam, render, solved=None) -> None:
    """Issue 23: a camera set up for an overscan render is solved, and given pins and lines, in its
    plate's frame: that needs the set-up to hold still (the render at its size, the clip's lens within
    its frame: plate.overscan_stale), and no Lens Shift solved (a shift of the plate's frame is not the
    larger render's)."""
    if cam.tltc.overscan <= 0:
        return
    why = plate.overscan_stale(cam, render)
    if why:
        raise Refusal(
            "overscan_stale",
            f"Camera '{cam.name}' is set up for an overscan render, but {why} since: run Set Up Overscan again, or "
            "clear it",
        )
    if solved is not None and solved.shift:
        raise Refusal(
            "overscan_shift",
            f"Camera '{cam.name}' is set up for an overscan render, whose lens shift places the plate in it: clear "
            "the overscan (Set Up Overscan, Clear) to solve Lens Shift, then set it up again",
        )


def check_overscan_calibration(cam, from_clip) -> None:
    """Under overscan, the camera's lens and shift were set to agree with its clip: a clip that would
    set them again (from_clip) no longer agrees with it, or the render's pixel shape changed."""
    if cam.tltc.overscan > 0 and from_clip:
        raise Refusal(
            "overscan_stale",
            f"Camera '{cam.name}' no longer agrees with its clip as it did at Set Up Overscan (the clip's focal "
            "length or principal point, or the render's pixel aspect, changed since): run Set Up Overscan again",
        )


def check_camera(cam, solved) -> None:
    """The camera object itself: its type, that it can be saved, and a transform a pose can be
    written through."""
    if cam.data.type not in ("PERSP", "ORTHO"):
        raise Refusal(
            "camera_type",
            f"Camera '{cam.name}' is {cam.data.type.title()}: only perspective and orthographic cameras can be solved",
        )
    check_transform(cam)
    data = cam.data
    if (solved.focal or solved.shift) and data.library is not None:
        raise Refusal(
            "linked_camera_data",
            f"Camera '{cam.name}' uses camera data '{data.name}' linked from library '{_library_name(data)}', so a "
            "solved lens would revert on reload: make the camera data local (Object > Relations > Make Local > "
            "Object and Data) or lock Focal Length and Lens Shift",
        )


def check_transform(obj) -> None:
    """An object whose pose a solve writes (the camera, a tracked object): it can be saved, and its
    transform is one a pose can be written through."""
    if obj.library is not None or (obj.override_library is None and not obj.is_editable):
        raise Refusal(
            "linked_camera" if obj.type == "CAMERA" else "linked_object",
            f"{named(obj)} is linked from library '{_library_name(obj)}', so a solve would be lost on save: "
            "make it local (Object > Relations > Make Local) or add a library override",
        )
    values = [*obj.location, *obj.scale, *obj.delta_location, *obj.delta_scale, *_rotation_values(obj)]
    if not all(math.isfinite(v) for v in values):
        raise Refusal(
            "transform_not_finite",
            f"{named(obj)} has a location, rotation or scale that is not a number: set it in its "
            "Object Properties > Transform",
        )
    check_world_matrix(obj)


def check_world_matrix(cam) -> None:
    """The camera's world matrix, as it is at the frame shown, is one a camera pose can be written
    through: finite, not of scale 0, not sheared, not mirrored (a run checks it on every frame: a
    parent's keyed scale can shear it on some)."""
    # Python floats (float64, each of Blender's float32 values exact): numpy's call overhead is the cost here
    rows = [tuple(row) for row in cam.matrix_world]
    if not all(math.isfinite(v) for row in rows for v in row):
        raise Refusal(
            "transform_not_finite",
            f"{named(cam)} has a world transform that is not a number (a parent's or a constraint's): fix it",
        )
    cols = [(rows[0][a], rows[1][a], rows[2][a]) for a in range(3)]
    norms = [math.hypot(*c) for c in cols]  # without overflow or underflow at any scale
    if min(norms) <= 1e-6 * max(max(norms), 1e-30) or max(norms) == 0.0:
        raise Refusal(
            "zero_scale",
            f"{named(cam)} has a scale of 0 (its own or a parent's), so it has no orientation: give it a "
            "non-zero scale",
        )
    unit = [[v / n for v in c] for c, n in zip(cols, norms, strict=True)]
    skew = max(abs(sum(x * y for x, y in zip(unit[a], unit[b], strict=True))) for a, b in ((0, 1), (0, 2), (1, 2)))
    if skew > 1e-4:
        raise Refusal(
            "sheared",
            f"{named(cam)} is sheared by its parents (a parent rotated and scaled unevenly): give the parents "
            "uniform scale, or unparent it keeping its transform",
        )
    if bridge.det3(unit) < 0.0:  # of the columns made unit: the sign of the determinant at any scale
        raise Refusal("mirrored", f"{named(cam)} is mirrored (a negative scale): make its scale positive")


def check_solved(cam, solved, intr) -> None:
    """What is asked to be solved makes sense for this camera."""
    if not (solved.focal or solved.location or solved.rotation):
        raise Refusal("nothing_to_solve", "Nothing to solve: enable Focal Length, Location or Rotation")
    if intr.orthographic and solved.shift and solved.location:
        raise Refusal(
            "ortho_shift_and_location",
            "An orthographic camera's lens shift and location both slide the view: solve one of them",
        )


def check_clip(cam, solved, intr) -> None:
    """The camera's clip, for its lens: solving distortion needs one; it must have frames (its size
    scales the lens and the tracking camera written), and a lens an orthographic camera cannot
    have, or coefficients that are not numbers, cannot be solved through."""
    clip = cam.tltc.clip
    if clip is None:
        if solved.distortion:
            raise Refusal(
                "distortion_without_clip",
                f"Camera '{cam.name}' is set to solve lens distortion but has no Clip to take the lens from and "
                "write it to: set its Clip (TTL Camera > Solve) to the photo or footage its pins are on, or set "
                "Distortion to None",
            )
        return
    if clip.size[0] <= 0 or clip.size[1] <= 0:
        raise Refusal("clip_unreadable", f"Movie clip '{clip.name}' has no frames Blender can read")
    values = list(plate.coefficients(clip).values())
    if not all(math.isfinite(v) for v in values):
        raise Refusal(
            "distortion_not_finite",
            f"Movie clip '{clip.name}' has lens distortion coefficients that are not numbers: set them in the "
            "Movie Clip Editor (Track > Camera > Lens)",
        )
    if intr.orthographic and (solved.distortion or any(v != 0.0 for v in values)):
        raise Refusal(
            "distortion_orthographic",
            f"Camera '{cam.name}' is orthographic, which has no lens to distort, but its Clip '{clip.name}' has "
            "lens distortion: make the camera perspective, or clear the Clip",
        )


def check_writable(cam, solved, constrained: bool) -> None:
    """Refuse drivers on the channels a solve writes, and constraints that change the camera now
    (`constrained`: its world matrix is not what its channels and parent make it)."""
    if constrained:
        active = [c.name for c in cam.constraints if c.enabled and c.influence > 0.0]
        raise Refusal(
            "constrained",
            f"{named(cam)} has constraints ({', '.join(active) or 'none listed'}) that change its transform: "
            "disable them (or apply them) before solving",
        )
    object_paths = set()
    if solved.location:
        object_paths |= {"location", *_DELTA_LOCATION}
    if solved.rotation:
        object_paths |= {rotation_path(cam), *_DELTA_ROTATION}
    data_paths = set()
    if solved.focal:
        data_paths.add(bridge.lens_path(cam.data))
    if solved.shift:
        data_paths |= {"shift_x", "shift_y"}
    for owner, paths in ((cam, object_paths), (cam.data, data_paths)):
        ad = owner.animation_data if owner is not None else None
        if ad is None:
            continue
        for d in ad.drivers:
            if d.data_path in paths and not d.mute:
                raise Refusal(
                    "driven",
                    f"{named(cam)}: its {d.data_path} is driven by a driver, which would undo the solve: "
                    "remove the driver, or lock what it drives",
                )


def check_keyable(cam, locked_paths, muted_paths=()) -> None:
    """Refuse before anything moves when keying would fail on locked F-curves, or would land in
    muted ones (Blender does not evaluate them: the keys would never show)."""
    if locked_paths:
        raise Refusal(
            "locked_fcurves",
            f"{named(cam)}: its F-curves {', '.join(locked_paths)} are locked (or in a locked group): "
            "unlock them",
        )
    if muted_paths:
        raise Refusal(
            "muted_fcurves",
            f"{named(cam)}: its F-curves {', '.join(muted_paths)} are muted (or in a muted group), so keys "
            "there would never show: unmute them, or delete them",
        )


def blender_values(cam, camera, intr, solved) -> dict:
    """The camera data values a solved camera asks for, checked against what Blender can hold
    (a lens, orthographic scale or shift outside the property's range would be clamped, and the pins
    would miss their targets). Values within float32 round-off of a bound are set to the bound."""
    data = cam.data
    wanted = {}
    if solved.focal:
        wanted[bridge.lens_path(data)] = intr.focal_to_blender(camera.focal)
    if solved.shift:
        wanted["shift_x"], wanted["shift_y"] = intr.principal_point_to_shift(camera.principal_point)
    for name, value in wanted.items():
        prop = data.bl_rna.properties[name]
        lo, hi = prop.hard_min, prop.hard_max
        below, above = lo - _RANGE_SLACK * max(abs(lo), 1e-6), hi + _RANGE_SLACK * max(abs(hi), 1e-6)
        if not math.isfinite(value) or value < below or value > above:
            unit = " mm" if name == "lens" else ""
            allowed = f"at least {lo:g}{unit}" if hi > 1e30 else f"{lo:g} to {hi:g}{unit}"
            raise Refusal(
                "out_of_range",
                f"The pins ask for a {prop.name.lower()} of {numbers.plain(value, 3)}{unit}, outside what Blender "
                f"allows ({allowed}): check their targets, or lock it",
            )
        wanted[name] = min(max(value, lo), hi)
    return wanted


def clip_values(cam, camera, solved, targets) -> dict:
    """The clip's tracking camera values a solved camera asks for ({} when no coefficient is
    solved): Refusal for coefficients that are not numbers, or for a lens that folds over inside
    the clip or at the pins' targets (core pixels), which no compositor or tracker can undo."""
    lens = getattr(camera, "distortion", None)
    if not solved.distortion or lens is None:
        return {}
    values = dict(bridge.distortion_to_clip_values(lens))
    if not all(math.isfinite(float(v)) for k, v in values.items() if k != "distortion_model"):
        raise Refusal(
            "distortion_not_finite",
            f"The pins ask camera '{cam.name}' for lens distortion coefficients that are not numbers: check their "
            "targets, or set Distortion to None",
        )
    try:
        lens.undistort(targets, camera.focal, camera.principal_point, camera.aspect)
    except ValueError:
        shown = ", ".join(f"{n} {v:.4g}" for n, v in values.items() if n != "distortion_model" and v)
        raise Refusal(
            "distortion_folds",
            f"The pins ask camera '{cam.name}' for a lens ({shown}) that folds over inside the image (its curve turns "
            "back before the frame's edge), so no compositor or tracker could undo it: solve K1 only, add pins nearer "
            "the frame's edges, or set Distortion to None",
        ) from None
    return values


def check_lens_mode(cam, lens_mode, solved, intr, lines=0) -> None:
    """What an animation run's lens mode (modes.PER_FRAME, FIXED or ZOOM, resolved from AUTO)
    can solve: lens distortion is one for the whole run, so only a Fixed lens solves it; a joint
    run (Fixed or Zoom) is perspective only and takes no lines yet (`lines`: how many take part)."""
    if lens_mode == PER_FRAME:
        if solved.distortion:
            raise Refusal(
                "animation_distortion",
                "Solve Animation cannot solve lens distortion frame by frame: the lens is one for every frame, which "
                f"needs one solve over all of them. Set the Lens of camera '{cam.name}' (TTL Camera > Animation) to "
                "Fixed, or its Distortion to None (the run then undistorts through the clip's lens on every frame)",
            )
        return
    if intr.orthographic:
        raise Refusal(
            "joint_orthographic",
            f"Camera '{cam.name}' is orthographic: a Fixed or Zoom lens is for perspective cameras; set its Lens "
            "(TTL Camera > Animation) to Per Frame",
        )
    if lens_mode == ZOOM and solved.distortion:
        raise Refusal(
            "zoom_distortion",
            f"A Zoom lens cannot solve lens distortion: camera '{cam.name}''s clip holds one focal length and its "
            "distortion is normalised by it, so it is shared with a Fixed lens only. Set the Lens to Fixed, or the "
            "Distortion to None",
        )
    if lines:
        raise Refusal(
            "joint_lines",
            f"A Fixed or Zoom lens run does not take camera '{cam.name}''s lines yet, only its pins: set its Lens "
            "(TTL Camera > Animation) to Per Frame, or disable the lines",
        )


def check_shared(cam, solved, intr) -> None:
    """A solve of every camera sharing cam's data (tltc.solve(shared=True)) is a joint solve:
    perspective only."""
    if intr.orthographic:
        raise Refusal(
            "shared_orthographic",
            f"Camera '{cam.name}' is orthographic: Solve Shared Lens is for perspective cameras; solve each camera "
            "on its own",
        )


def _rotation_values(cam):
    mode = cam.rotation_mode
    if mode == "QUATERNION":
        return [*cam.rotation_quaternion, *cam.delta_rotation_quaternion]
    if mode == "AXIS_ANGLE":
        return list(cam.rotation_axis_angle)
    return [*cam.rotation_euler, *cam.delta_rotation_euler]


def _library_name(id_data) -> str:
    lib = id_data.library
    if lib is None and id_data.override_library is not None:
        lib = id_data.override_library.reference.library
    return lib.filepath if lib is not None else "?"
