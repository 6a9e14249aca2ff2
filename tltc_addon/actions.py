"""What the operators do, as functions that return an outcome; operators only report it."""

from __future__ import annotations

from dataclasses import dataclass

import bmesh
import numpy as np
from bpy_extras.object_utils import world_to_camera_view

from .. import core
from . import bridge, keyframes


@dataclass
class Outcome:
    ok: bool
    message: str
    level: str = "INFO"  # a Blender report type

    @classmethod
    def error(cls, message):
        return cls(False, message, "ERROR")


def active_camera(scene):
    cam = scene.camera
    if cam is None or cam.type != "CAMERA":
        raise bridge.BridgeError("The scene has no active camera: set one in Scene Properties > Camera")
    return cam


def add_pins(context) -> Outcome:
    """One pin per selected vertex (Edit Mode) or per selected object's origin (Object Mode), its
    target where it projects now, so adding pins never moves the camera."""
    scene = context.scene
    try:
        cam = active_camera(scene)
    except bridge.BridgeError as e:
        return Outcome.error(str(e))
    candidates = []  # (object, vertex index)
    if context.mode == "EDIT_MESH":
        for obj in context.objects_in_mode:
            if obj.type != "MESH":
                continue
            bm = bmesh.from_edit_mesh(obj.data)
            candidates += [(obj, v.index) for v in bm.verts if v.select]
            obj.update_from_editmode()
    else:
        candidates = [(obj, -1) for obj in context.selected_objects if obj != cam]
    if not candidates:
        what = "vertices" if context.mode == "EDIT_MESH" else "objects (other than the camera)"
        return Outcome.error(f"Nothing to pin: select some {what} first")
    return _add(context, cam, candidates)


def add_pin(context, obj, index: int) -> Outcome:
    """Pin one vertex (-1: the origin) of obj where it projects now (a click with the tool)."""
    try:
        cam = active_camera(context.scene)
    except bridge.BridgeError as e:
        return Outcome.error(str(e))
    return _add(context, cam, [(obj, index)])


def _add(context, cam, candidates) -> Outcome:
    scene = context.scene
    vertices = bridge.EvaluatedVertices(context.evaluated_depsgraph_get())
    pins = cam.tltc.pins
    existing = {(p.object.name_full if p.object else None, p.vertex) for p in pins}
    added = skipped_behind = duplicates = 0
    for obj, index in candidates:
        if (obj.name_full, index) in existing:
            duplicates += 1
            continue
        world = vertices.position(obj, index)
        if world is None:
            continue
        view = world_to_camera_view(scene, cam, world)
        if view.z <= 0.0:
            skipped_behind += 1
            continue
        pin = pins.add()
        pin.name = obj.name if index < 0 else f"{obj.name}:{index}"
        pin.object = obj
        pin.vertex = index
        pin.target = (view.x, view.y)
        pin.error = 0.0
        added += 1
    cam.tltc.active_pin_index = max(0, len(pins) - 1)
    notes = []
    if skipped_behind:
        notes.append(f"{skipped_behind} behind the camera skipped")
    if duplicates:
        notes.append(f"{duplicates} already pinned")
    tail = f" ({', '.join(notes)})" if notes else ""
    if not added:
        return Outcome.error(f"No pins added{tail}")
    return Outcome(True, f"Added {added} pin{'s' * (added != 1)} to '{cam.name}'{tail}")


def solve_options(settings):
    """(lock, stiffness, solved channels) for core.solve and bridge.write_camera from cam.tltc."""
    solved = dict(focal=settings.solve_focal, location=settings.solve_location, rotation=settings.solve_rotation)
    core_names = {"focal": "focal", "location": "position", "rotation": "rotation"}
    lock = [core_names[key] for key, on in solved.items() if not on]
    if len(lock) == 3:
        raise bridge.BridgeError("Nothing to solve: enable Focal Length, Location or Rotation")
    stiffness = {
        "focal": settings.stiffness_focal,
        "position": settings.stiffness_location,
        "rotation": settings.stiffness_rotation,
        "principal_point": settings.stiffness_shift,
    }
    solved["shift"] = settings.solve_shift
    return lock, stiffness, solved


def check_keyable(cam, shift: bool):
    """Refuse before anything moves when keying would fail on locked F-curves."""
    locked = keyframes.locked_channels(cam, keyframes.key_paths(cam, shift))
    if locked:
        raise bridge.BridgeError(f"Camera '{cam.name}': its F-curves {', '.join(locked)} are locked: unlock them")


def solve_camera(context, *, keyframe: bool, initialize: bool = False) -> Outcome:
    """Solve the scene's active camera at the current frame so its enabled pins land on their
    targets; on any failure the scene is left exactly as it was. initialize: start from the pins
    alone (core.initialize), not from the camera as it is."""
    scene = context.scene
    try:
        cam = active_camera(scene)
        settings = cam.tltc
        pins = [p for p in settings.pins if p.enabled and p.weight > 0.0]
        if not pins:
            raise bridge.BridgeError(f"Camera '{cam.name}' has no enabled pins: add pins (Add Pins) or enable some")
        lock, stiffness, solved = solve_options(settings)
        bridge.check_writable(cam, settings.solve_focal, settings.solve_shift)
        if keyframe:
            check_keyable(cam, settings.solve_shift)
        for obj in {p.object for p in pins if p.object is not None and p.object.mode == "EDIT"}:
            obj.update_from_editmode()
        depsgraph = context.evaluated_depsgraph_get()
        points = bridge.pin_world_positions(depsgraph, pins, cam)
        start, intr = bridge.core_camera(scene, cam)
        if intr.orthographic and settings.solve_shift and settings.solve_location:
            raise bridge.BridgeError(
                "An orthographic camera's lens shift and location both slide the view: solve one of them"
            )
        targets = bridge.pin_targets(intr, pins)
    except bridge.BridgeError as e:
        return Outcome.error(str(e))
    weights = np.array([p.weight for p in pins])
    try:
        sol = core.solve(
            points,
            targets,
            start,
            weights=weights,
            lock=lock,
            stiffness=stiffness,
            solve_principal_point=settings.solve_shift,
            initialize=initialize,
            robust=settings.robust,
            threshold=settings.outlier_threshold,
        )
    except ValueError as e:
        return Outcome.error(f"Cannot solve: {e}")
    if not sol.converged:
        return Outcome.error(
            f"The solve did not converge ({sol.message}; rms {sol.rms:.3g} px): the camera is unchanged. "
            "Check the pins' targets, or start the camera nearer the shot (or Solve from Nothing)"
        )
    try:
        bridge.check_values(cam, sol.camera, intr, focal=solved["focal"], shift=solved["shift"])
    except bridge.BridgeError as e:
        return Outcome.error(str(e))
    bridge.write_camera(cam, sol.camera, intr, **solved)
    if keyframe:
        keyframes.key_camera(cam, scene.frame_current, shift=settings.solve_shift)
    outliers = []
    inliers = sol.inliers if sol.inliers is not None else np.ones(len(pins), bool)
    for pin, err, inl in zip(pins, sol.errors, inliers, strict=True):
        pin.error = float(err)
        pin.is_outlier = not bool(inl)
        if not inl:
            outliers.append(pin.name)
    for pin in settings.pins:
        if pin not in pins:
            pin.is_outlier = False
    record(settings, sol, intr)
    keyed = ", keyed" if keyframe else ""
    start_note = " (started from the pins alone)" if sol.start == "initialize" else ""
    message = (
        f"Solved '{cam.name}'{start_note}: rms {sol.rms:.3g} px over {len(pins) - len(outliers)} pins, "
        f"{sol.iterations} iteration{'s' * (sol.iterations != 1)}{keyed}"
    )
    if outliers:
        shown = ", ".join(outliers[:6]) + (" …" if len(outliers) > 6 else "")
        message += f"; {len(outliers)} outlier pin{'s' * (len(outliers) != 1)} left out: {shown}"
    level = "WARNING" if outliers or sol.warnings else "INFO"
    if sol.warnings and not outliers:
        message += f"; {sol.warnings[0].message}"
    if cam.data.users > 1 and (solved["focal"] or solved["shift"]):
        message += f"; its camera data '{cam.data.name}' is shared, so {cam.data.users - 1} other object(s) changed too"
        level = "WARNING"
    return Outcome(True, message, level)


def preview_warnings(context, cam) -> list[str]:
    """Sentences for what the enabled pins cannot determine, before solving (or what stops a solve)."""
    settings = cam.tltc
    pins = [p for p in settings.pins if p.enabled and p.weight > 0.0]
    if not pins:
        return []
    try:
        lock, _stiffness, solved = solve_options(settings)
        points = bridge.pin_world_positions(context.evaluated_depsgraph_get(), pins, cam)
        camera, intr = bridge.core_camera(context.scene, cam)
        targets = bridge.pin_targets(intr, pins)
    except bridge.BridgeError as e:
        return [str(e)]
    weights = np.array([p.weight for p in pins])
    found = core.diagnose(points, targets, camera, weights=weights, lock=lock, solve_principal_point=solved["shift"])
    return [w.message[0].upper() + w.message[1:] for w in found]


def record(settings, sol, intr):
    """The solve's figures on cam.tltc for the panel: rms, iterations, start, sigmas, warnings."""
    settings.last_rms = sol.rms
    settings.last_iterations = sol.iterations
    settings.last_message = sol.message
    settings.last_start = sol.start
    sigma = sol.sigma
    if sigma is None:
        settings.last_sigma_lens = settings.last_sigma_location = settings.last_sigma_rotation = -1.0
    else:
        if intr.orthographic:  # d(ortho_scale) = viewfac / s^2 ds
            settings.last_sigma_lens = intr.viewfac / sol.camera.focal**2 * sigma.focal
        else:
            settings.last_sigma_lens = intr.lens(sigma.focal)
        settings.last_sigma_location = float(np.sqrt(np.sum(sigma.position**2)))
        settings.last_sigma_rotation = sigma.rotation
    settings.warnings.clear()
    for w in sol.warnings:
        item = settings.warnings.add()
        item.code, item.message = w.code, w.message
