"""What the line operators do (issue 12), as functions returning an actions.Outcome: add edge lines
from the selected edges of meshes in Edit Mode (each where it projects now, so adding never moves
the camera), add a direction line for an axis, remove the active line."""

from __future__ import annotations

import bmesh
import numpy as np

from . import bridge, line_pins, pins, plate, refusals
from .actions import Outcome
from .refusals import Refusal

# A new direction line: this fraction of the frame's width long, each further one of its axis
# this fraction of the frame's height beside the last, alternately above and below the centre.
NEW_LENGTH = 0.3
NEW_SPACING = 0.12


def _on_plate(intr, camera, xy):
    """Frame coordinates where a pinhole puts them moved to where the clip's lens does (as they are
    without a lens, or past where it folds)."""
    try:
        return bridge.frame_through_lens(intr, camera, xy)
    except ValueError:
        return np.asarray(xy, dtype=float).reshape(-1, 2)


def add_edge_lines(context) -> Outcome:
    """One edge line per selected edge of the meshes in Edit Mode, its start and end where the edge's
    two vertices project now."""
    try:
        cam = refusals.active_camera(context.scene)
        refusals.check_overscan(cam, context.scene.render)  # its ends would be off the plate's frame if stale
    except Refusal as e:
        return Outcome.refused(e)
    if context.mode != "EDIT_MESH":
        return Outcome.error("Select edges of a mesh in Edit Mode to add edge lines", "not_edit_mode")
    candidates = []
    for obj in context.objects_in_mode:
        if obj.type != "MESH":
            continue
        bm = bmesh.from_edit_mesh(obj.data)
        candidates += [(obj, e.verts[0].index, e.verts[1].index) for e in bm.edges if e.select]
        obj.update_from_editmode()
    if not candidates:
        return Outcome.error("Nothing to add: select some edges first", "nothing_selected")
    scene = context.scene
    intr, camera = plate.camera_now(scene, cam)
    vertices = pins.EvaluatedVertices(context.evaluated_depsgraph_get())
    collection = cam.tltc.lines
    existing = {(ln.object.name_full if ln.object else None, *sorted((ln.vertex_a, ln.vertex_b)))
                for ln in collection if ln.kind == "EDGE"}  # fmt: skip
    added = behind = duplicates = 0
    for obj, a, b in candidates:
        if (obj.name_full, *sorted((a, b))) in existing:
            duplicates += 1
            continue
        ends = [vertices.position(obj, i) for i in (a, b)]
        if any(p is None for p in ends):
            continue
        views = [plate.view_of(scene, cam, p) for p in ends]  # the plate's frame, under overscan
        if any(v[2] <= 0.0 for v in views):
            behind += 1
            continue
        xy = _on_plate(intr, camera, [v[:2] for v in views])
        line = collection.add()
        line.kind, line.name, line.object, line.vertex_a, line.vertex_b = "EDGE", f"{obj.name}:{a}-{b}", obj, a, b
        line.start, line.end = tuple(xy[0]), tuple(xy[1])
        line.error = 0.0
        added += 1
    cam.tltc.active_line_index = max(0, len(collection) - 1)
    notes = ([f"{behind} behind the camera skipped"] if behind else []) + (
        [f"{duplicates} already lines"] if duplicates else [])  # fmt: skip
    tail = f" ({', '.join(notes)})" if notes else ""
    if not added:
        return Outcome.error(f"No lines added{tail}", "no_lines_added")
    return Outcome(True, f"Added {added} edge line{'s' * (added != 1)} to '{cam.name}'{tail}")


def direction_segment(intr, camera, axis: str, n_before: int) -> np.ndarray:
    """(2, 2) frame coordinates of a new segment along world axis `axis` (X, Y, Z): through the frame's
    centre (offset across by n_before segments of its axis already there) along the line towards the
    axis's vanishing point in the camera as it is; horizontal (vertical for Z) when the axis points
    along the view."""
    W, H = intr.width, intr.height
    side = (1 if n_before % 2 else -1) * ((n_before + 1) // 2)
    centre = np.array([W / 2.0, H / 2.0])
    v = bridge.direction_to_vanishing(camera, line_pins.AXES[axis])
    d = bridge.image_direction_through(v, centre)
    if not d.any():
        d = np.array([0.0, 1.0]) if axis == "Z" else np.array([1.0, 0.0])
    centre = centre + np.array([-d[1], d[0]]) * side * NEW_SPACING * H
    there = bridge.image_direction_through(v, centre)
    d = there if there.any() else d
    half = 0.5 * NEW_LENGTH * W * d
    px = np.stack([centre - half, centre + half])
    return bridge.pixels_to_frame(intr, px)


def add_direction_line(context, axis: str | None = None) -> Outcome:
    """A direction line for an axis (default the camera's Direction setting), through the frame along
    where the axis runs in the camera now; drag its ends onto a line of the photo."""
    try:
        cam = refusals.active_camera(context.scene)
        refusals.check_overscan(cam, context.scene.render)  # its ends would be off the plate's frame if stale
    except Refusal as e:
        return Outcome.refused(e)
    settings = cam.tltc
    axis = settings.line_axis if axis is None else axis
    if axis not in line_pins.AXES:
        return Outcome.error(f"Unknown axis {axis!r}: use X, Y or Z", "unknown_axis")
    intr, camera = plate.camera_now(context.scene, cam)
    n_before = _directions_along(settings, axis)
    xy = _on_plate(intr, camera, direction_segment(intr, camera.replace(distortion=None), axis, n_before))
    line = _add_direction(settings, axis, n_before, xy[0], xy[1])
    settings.line_axis = axis
    return Outcome(True, f"Added direction line '{line.name}' along {axis} to '{cam.name}': put its ends on a line of "
                         "the photo that runs along it")  # fmt: skip


def add_segment(context, axis: str, start, end) -> Outcome:
    """A direction line along `axis` from start to end (frame coordinates on the plate: Ctrl-drag)."""
    cam = refusals.active_camera(context.scene)
    settings = cam.tltc
    line = _add_direction(settings, axis, _directions_along(settings, axis), start, end)
    return Outcome(True, f"Added direction line '{line.name}' along {axis}")


def _directions_along(settings, axis: str) -> int:
    """How many direction lines along `axis` the camera has."""
    return sum(1 for ln in settings.lines if ln.kind == "DIRECTION" and ln.axis == axis)


def _add_direction(settings, axis: str, n_before: int, start, end):
    """A new direction line along `axis` (named for the n_before already there) from start to end
    (frame coordinates), made the active line."""
    line = settings.lines.add()
    line.kind, line.axis, line.name = "DIRECTION", axis, f"{axis}.{n_before + 1}"
    line.start, line.end = tuple(start), tuple(end)
    line.error = -1.0
    settings.active_line_index = len(settings.lines) - 1
    return line


def active_axis(settings) -> str:
    """The direction Ctrl-drag draws a segment for: the active line's axis when it is a direction
    line along X, Y or Z, else the camera's Direction setting."""
    lines = settings.lines
    if lines and settings.active_line_index < len(lines):
        line = lines[settings.active_line_index]
        if line.kind == "DIRECTION" and line.axis in line_pins.AXES:
            return line.axis
    return settings.line_axis


def remove_line(context) -> Outcome:
    cam = context.scene.camera
    if cam is None or cam.type != "CAMERA" or not cam.tltc.lines:
        return Outcome.error("The active camera has no lines", "no_lines")
    settings = cam.tltc
    i = min(settings.active_line_index, len(settings.lines) - 1)
    name = line_pins.label(settings.lines[i], i)
    settings.lines.remove(i)
    settings.active_line_index = max(0, min(i, len(settings.lines) - 1))
    return Outcome(True, f"Removed {name}")
