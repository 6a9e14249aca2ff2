"""Lines in the camera view (issue 12): where each line's
two points are in region pixels, where an edge projects now, the line its direction runs along now
(through the segment's midpoint towards the vanishing point), each direction's vanishing point, and
each line's error through the camera as it is; and drawing them, coloured by axis."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import lines as core_lines
from . import bridge, drag_state, line_pins, numbers, pins, plate

OUTLIER = (0.7, 0.45, 1.0, 1.0)  # violet, as draw.py's outlier pins: a line the last solve left out


@dataclass
class LineMark:
    """One line as drawn: ends (2 region points of its start and end), projected (an edge's two ends
    where the camera puts them, region pixels, or None), along (two region points of the line its
    direction runs along now through the segment's midpoint, or None), error (pixels, inf when
    unknown), colour, and vanishing (region point of its direction's vanishing point, or None)."""

    line: object
    ends: tuple
    projected: tuple | None
    along: tuple | None
    error: float
    colour: tuple
    vanishing: tuple | None


def line_marks(scene, cam, depsgraph, rect, shown, lens=None) -> list:
    """A LineMark per line of `shown` (perspective cameras; [] for orthographic ones). With the
    camera's clip, the ends are on the plate as it is, or undistorted when the background shows the
    clip undistorted, as pins' rings are. `lens`: plate.lens_now(scene, cam), when the caller has it."""
    if cam.data.type != "PERSP" or not shown:
        return []
    intr, camera = plate.camera_now(scene, cam, lens)
    pinhole = camera.replace(distortion=None) if camera.distortion is not None else camera
    undistorted = camera.distortion is not None and plate.shows_undistorted(scene, cam)
    vertices = pins.EvaluatedVertices(depsgraph)

    def to_region(px):
        """Core pixels on the plate (as the lens made them) to region points as displayed."""
        xy = bridge.pixels_to_frame(intr, px)
        if undistorted:
            try:
                xy = bridge.frame_through_lens(intr, camera, xy, undistort=True)
            except ValueError:
                pass
        return [rect.to_region(float(x), float(y)) for x, y in xy]

    def pinhole_to_region(px):
        """Core pixels of a pinhole's image to region points as displayed (through the lens onto the
        plate unless the display is undistorted)."""
        xy = bridge.pixels_to_frame(intr, px)
        if camera.distortion is not None and not undistorted:
            try:
                xy = bridge.frame_through_lens(intr, camera, xy)
            except ValueError:
                return None
        return [rect.to_region(float(x), float(y)) for x, y in xy]

    marks, seen_vanishing = [], set()
    for line in shown:
        seg = bridge.frame_to_pixels(intr, [tuple(line.start), tuple(line.end)])
        ends = tuple(to_region(seg))
        colour = line_pins.colour(line)
        world = None
        if line_pins.needs_mesh(line) and line.object is not None:
            a = vertices.position(line.object, line.vertex_a)
            b = vertices.position(line.object, line.vertex_b)
            world = None if a is None or b is None else np.stack([a, b])
        projected = along = vanishing = None
        error = math.inf
        if line.kind == "EDGE":
            if world is not None and np.all(camera.to_camera(world)[:, 2] > 0.0):
                try:
                    projected = tuple(to_region(camera.project(world)))
                    d = core_lines.edge_distances(camera, world[None], seg[None])[0]
                    error = float(np.hypot(d[0], d[1]))
                except ValueError:
                    projected = None
        else:
            if line.axis in line_pins.AXES:
                direction = np.array(line_pins.AXES[line.axis])
            elif world is not None and np.linalg.norm(world[1] - world[0]) > 0.0:
                direction = (world[1] - world[0]) / np.linalg.norm(world[1] - world[0])
            else:
                direction = None
            if direction is not None and float(np.hypot(*(seg[1] - seg[0]))) > 0.0:
                try:
                    flat = core_lines.pinhole_pixels(camera, seg[None])[0]
                    d = core_lines.direction_distances(camera, direction[None], seg[None])[0]
                    error = float(np.hypot(d[0], d[1]))
                except ValueError:
                    flat = None
                if flat is not None:
                    v = bridge.direction_to_vanishing(pinhole, direction)
                    mid = flat.mean(axis=0)
                    u = bridge.image_direction_through(v, mid)
                    half = 0.75 * float(np.hypot(*(flat[1] - flat[0])))
                    if u.any():
                        along = pinhole_to_region(np.stack([mid - half * u, mid + half * u]))
                        along = tuple(along) if along is not None else None
                    key = line_pins.direction_key(line)
                    if key not in seen_vanishing and abs(v[2]) > 1e-12:
                        seen_vanishing.add(key)
                        vp = pinhole_to_region((v[:2] / v[2])[None])
                        vanishing = vp[0] if vp is not None else None
        if line.kind == "EDGE":  # edges in the pins' colours: by error
            colour = drag_state.error_colour(error)
        if line.is_outlier:
            colour = OUTLIER
        marks.append(LineMark(line, ends, projected, along, error, colour, vanishing))
    return marks


def pick_end(mouse, marks, radius: float):
    """(mark index, 0 for its start or 1 for its end) of the line end nearest the mouse within
    radius, or None (drag_state.pick_end on the marks' ends)."""
    return drag_state.pick_end(mouse, [mark.ends for mark in marks], radius)


def draw(shader, marks, region, active_line) -> None:
    """Draw the lines: each segment in its axis's colour with handles at its ends, the line its
    direction runs along now (or where an edge projects now) thin and white, its error beside it,
    and a vanishing-point marker for each direction whose vanishing point is in the view."""
    import blf
    import gpu
    from gpu_extras.batch import batch_for_shader

    labels = []  # (mark, text): drawn last, spread so they never overlap
    for mark in marks:
        selected = mark.line == active_line
        gpu.state.line_width_set(1.0)
        shader.bind()
        for guide in (mark.along, mark.projected):
            if guide is not None:
                shader.uniform_float("color", (1.0, 1.0, 1.0, 0.7))
                batch_for_shader(shader, "LINES", {"pos": list(guide)}).draw(shader)
        gpu.state.line_width_set(4.0 if selected else 2.5)
        shader.uniform_float("color", mark.colour)
        batch_for_shader(shader, "LINES", {"pos": list(mark.ends)}).draw(shader)
        gpu.state.line_width_set(1.5)
        r = 5.0 if selected else 4.0
        for x, y in mark.ends:
            square = [(x - r, y - r), (x + r, y - r), (x + r, y - r), (x + r, y + r), (x + r, y + r), (x - r, y + r),
                      (x - r, y + r), (x - r, y - r)]  # fmt: skip
            shader.uniform_float("color", (1.0, 1.0, 1.0, 1.0) if selected else mark.colour)
            batch_for_shader(shader, "LINES", {"pos": square}).draw(shader)
        if mark.vanishing is not None:
            x, y = mark.vanishing
            if -20.0 <= x <= region.width + 20.0 and -20.0 <= y <= region.height + 20.0:
                r = 9.0
                cross = [(x - r, y), (x + r, y), (x, y - r), (x, y + r)]
                ring = [(x + r * math.cos(2 * math.pi * k / 16), y + r * math.sin(2 * math.pi * k / 16))
                        for k in range(16)]  # fmt: skip
                loop = [p for k in range(16) for p in (ring[k], ring[(k + 1) % 16])]
                shader.uniform_float("color", mark.colour)
                batch_for_shader(shader, "LINES", {"pos": cross + loop}).draw(shader)
        if math.isfinite(mark.error):
            labels.append((mark, f"{mark.line.name} {numbers.pixels(mark.error)}"))
    gpu.state.line_width_set(1.0)
    blf.size(0, 12)
    anchors = [(0.5 * (a[0] + b[0]) + 6.0, 0.5 * (a[1] + b[1]) + 6.0) for (a, b) in (m.ends for m, _ in labels)]
    sizes = [blf.dimensions(0, text) for _, text in labels]
    for (mark, text), (x, y) in zip(labels, drag_state.spread_labels(anchors, sizes), strict=True):
        blf.color(0, *mark.colour[:3], 1.0)
        blf.position(0, x, y, 0.0)
        blf.draw(0, text)
