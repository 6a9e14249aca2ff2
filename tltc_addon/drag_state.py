"""The through-the-lens drag as pure functions: region pixels <-> camera-frame coordinates,
picking a pin under the mouse, and the modal state machine. No bpy here, so it is unit-tested
directly; drag.py feeds it Blender's events and region geometry."""

from __future__ import annotations

import math
from dataclasses import dataclass

PICK_RADIUS = 10.0  # pixels: how near the mouse a pin's dot or ring must be to grab it
FINE = 0.1  # Shift: the target moves this fraction of the mouse motion


@dataclass(frozen=True)
class FrameRect:
    """The camera frame as drawn in a 3D viewport region: its bottom-left and top-right corners in
    region pixels (origin bottom-left). Zoom, pan and the passepartout only move these corners."""

    left: float
    bottom: float
    right: float
    top: float

    @classmethod
    def from_corners(cls, corners):
        """From the four projected corners of Camera.view_frame (any order)."""
        xs = [c[0] for c in corners]
        ys = [c[1] for c in corners]
        return cls(min(xs), min(ys), max(xs), max(ys))

    @property
    def valid(self) -> bool:
        return self.right - self.left > 1e-6 and self.top - self.bottom > 1e-6

    def to_frame(self, x: float, y: float) -> tuple[float, float]:
        """Region pixels to camera-frame coordinates ((0, 0) bottom-left, (1, 1) top-right)."""
        return ((x - self.left) / (self.right - self.left), (y - self.bottom) / (self.top - self.bottom))

    def to_region(self, fx: float, fy: float) -> tuple[float, float]:
        return (self.left + fx * (self.right - self.left), self.bottom + fy * (self.top - self.bottom))


def pick(mouse, dots, rings, radius: float = PICK_RADIUS):
    """Index of the pin whose dot (projection) or ring (target) is nearest the mouse within radius,
    or None. dots and rings: per pin an (x, y) in region pixels, or None when not on screen."""
    best, best_d = None, radius
    for i, (dot, ring) in enumerate(zip(dots, rings, strict=True)):
        for p in (dot, ring):
            if p is None:
                continue
            d = math.hypot(p[0] - mouse[0], p[1] - mouse[1])
            if d <= best_d:
                best, best_d = i, d
    return best


def pick_end(mouse, segments, radius: float = PICK_RADIUS):
    """(index, 0 for its start or 1 for its end) of the line end nearest the mouse within radius, or
    None. segments: per line its two ends ((x, y), (x, y)) in region pixels."""
    best, best_d = None, radius
    for i, ends in enumerate(segments):
        for end, p in enumerate(ends):
            d = math.hypot(p[0] - mouse[0], p[1] - mouse[1])
            if d <= best_d:
                best, best_d = (i, end), d
    return best


@dataclass
class Drag:
    """One pin's target following the mouse. The target moves with the mouse from where it was
    grabbed (no jump to the cursor); Shift scales the motion by FINE, re-anchored on each toggle
    so switching never jumps either."""

    start_target: tuple  # camera-frame coordinates
    anchor_mouse: tuple  # region pixels
    rect: FrameRect
    fine: bool = False
    anchor_target: tuple | None = None

    def __post_init__(self):
        if self.anchor_target is None:
            self.anchor_target = tuple(self.start_target)

    def target(self, mouse, fine: bool) -> tuple[float, float]:
        if fine != self.fine:  # re-anchor where the target is now
            self.anchor_target = self.target(mouse, self.fine)
            self.anchor_mouse = tuple(mouse)
            self.fine = fine
        scale = FINE if self.fine else 1.0
        ax, ay = self.rect.to_frame(*self.anchor_mouse)
        mx, my = self.rect.to_frame(*mouse)
        return (self.anchor_target[0] + scale * (mx - ax), self.anchor_target[1] + scale * (my - ay))


# The modal operator's events -> what to do.
UPDATE, CONFIRM, CANCEL, IGNORE = "UPDATE", "CONFIRM", "CANCEL", "IGNORE"
_SHIFTS = {"LEFT_SHIFT", "RIGHT_SHIFT"}


def step(event_type: str, event_value: str) -> str:
    """The drag's state machine: release or Enter confirms, right-click or Esc cancels, mouse motion
    and Shift (finer motion) update; anything else is ignored while dragging."""
    if event_type in {"MOUSEMOVE", "INBETWEEN_MOUSEMOVE"} or event_type in _SHIFTS:
        return UPDATE
    if event_type == "LEFTMOUSE" and event_value == "RELEASE":
        return CONFIRM
    if event_type in {"RET", "NUMPAD_ENTER"} and event_value == "PRESS":
        return CONFIRM
    if event_type in {"RIGHTMOUSE", "ESC"} and event_value == "PRESS":
        return CANCEL
    return IGNORE


def error_colour(error_px: float):
    """RGBA by pin error: green on target (< 0.5 px), through yellow, to red at 10 px and beyond."""
    if not math.isfinite(error_px):
        return (1.0, 0.1, 0.1, 1.0)
    t = min(max((error_px - 0.5) / 9.5, 0.0), 1.0)
    return (min(1.0, 2.0 * t) * 0.9 + 0.1, 0.9 * min(1.0, 2.0 * (1.0 - t)) + 0.1, 0.15, 1.0)


def spread_labels(anchors, sizes, gap: float = 2.0, tries: int = 12) -> list:
    """Where to draw text labels so none overlaps another: each at its anchor (x, y: its bottom-left),
    or moved up by its height plus `gap` (then down, alternately farther) until clear. sizes: per label
    (width, height). Labels of lines that share a midpoint (new lines start at the frame's centre)
    then stack instead of printing over each other."""
    placed, out = [], []
    for (x, y), (w, h) in zip(anchors, sizes, strict=True):
        step = h + gap
        for k in range(tries + 1):
            dy = 0.0 if k == 0 else step * ((k + 1) // 2) * (1 if k % 2 else -1)
            box = (x, y + dy, x + w, y + dy + h)
            if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in placed):
                break
        placed.append(box)
        out.append((box[0], box[1]))
    return out


# --- The loupe and Lock View's geometry (loupe.py, lock_view.py) -----------------------------------------


def magnified_rect(rect: FrameRect, centre, diameter: float, magnification: float) -> FrameRect:
    """The camera frame in a loupe's buffer (diameter x diameter pixels, the cursor at its centre): the
    region's frame `rect` scaled `magnification` times about the cursor at `centre` (region pixels)."""
    cx, cy = centre
    h = diameter / 2.0
    return FrameRect(h + magnification * (rect.left - cx), h + magnification * (rect.bottom - cy),
                     h + magnification * (rect.right - cx), h + magnification * (rect.top - cy))  # fmt: skip


def loupe_zoom(rect: FrameRect, centre, diameter: float, magnification: float) -> tuple:
    """The 4 x 4 matrix (rows) that narrows a camera projection (its frame onto -1..1) to the loupe's view:
    the square of diameter / magnification region pixels about `centre` onto -1..1."""
    fx, fy = rect.to_frame(*centre)
    hx = diameter / (magnification * (rect.right - rect.left))
    hy = diameter / (magnification * (rect.top - rect.bottom))
    ncx, ncy = 2.0 * fx - 1.0, 2.0 * fy - 1.0
    return ((1.0 / hx, 0.0, 0.0, -ncx / hx), (0.0, 1.0 / hy, 0.0, -ncy / hy), (0.0, 0.0, 1.0, 0.0),
            (0.0, 0.0, 0.0, 1.0))  # fmt: skip


def zoom_factor(camzoom: float) -> float:
    """The camera view's scale for a camera zoom (RegionView3D.view_camera_zoom): Blender's
    BKE_screen_view3d_zoom_to_fac, ((sqrt 2 + zoom / 50) ^ 2) / 4."""
    return (math.sqrt(2.0) + camzoom / 50.0) ** 2 / 4.0


def zoom_for(factor: float) -> float:
    """The camera zoom of a scale (zoom_factor's inverse)."""
    return 50.0 * (2.0 * math.sqrt(factor) - math.sqrt(2.0))


def shifted_frame(rect: FrameRect, offset_seen, offset_now, camzoom: float, size) -> FrameRect:
    """Where the camera frame is in a region of `size` (width, height) with the camera offset
    (view_camera_offset) `offset_now`, given it was at `rect` with `offset_seen` at the same zoom: the
    offset moves the frame by -2 zoom_factor region-widths (heights) per unit (view3d_camera_border with
    BKE_camera_params_from_view3d: the view plane is offset by 2 camdx zoom_factor of its width)."""
    f = zoom_factor(camzoom)
    sx = -2.0 * f * size[0] * (offset_now[0] - offset_seen[0])
    sy = -2.0 * f * size[1] * (offset_now[1] - offset_seen[1])
    return FrameRect(rect.left + sx, rect.bottom + sy, rect.right + sx, rect.top + sy)


def centring_offset(point, offset, camzoom: float, size) -> tuple:
    """The camera offset that brings region point `point` (as drawn with `offset`) to the region's centre."""
    f = zoom_factor(camzoom)
    ex, ey = point[0] - size[0] / 2.0, point[1] - size[1] / 2.0
    return (offset[0] + ex / (2.0 * f * size[0]), offset[1] + ey / (2.0 * f * size[1]))
