"""Reading lines as pins (issue 12): which of a camera's `cam.tltc.lines` take part in a solve, their
3D part in the evaluated scene (an edge's two ends, a direction's world vector), their segments in
core pixels and their weights, as core.solve takes them (edges, directions and their weights); how a
report names them; and their errors through a camera. Each per-line property is read in one
foreach_get and every mesh once, as pins.py reads pins."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..core import lines as core_lines
from . import bridge, items, pins
from .refusals import Refusal

AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
# The tool's colours per axis, as Blender's gizmos draw X, Y and Z; an edge or an edge's direction
# in the pins' colour.
AXIS_COLOURS = {"X": (1.0, 0.2, 0.32, 1.0), "Y": (0.54, 0.86, 0.0, 1.0), "Z": (0.16, 0.56, 1.0, 1.0)}
EDGE_COLOUR = (1.0, 0.85, 0.3, 1.0)
_FAR = 1e3  # frame widths: a segment end this far off the frame is a typing error


def label(line, index: int) -> str:
    """How a report names a line: "Line 'roof'" when it has a name, else by its place in the list
    (from 1) and what it is."""
    if line.name:
        return f"Line '{line.name}'"
    if line.kind == "DIRECTION" and line.axis != "EDGE":
        return f"Line {index + 1} ({line.axis} direction)"
    obj = line.object
    what = "no object" if obj is None else f"'{obj.name}', vertices {line.vertex_a}-{line.vertex_b}"
    return f"Line {index + 1} ({what})"


def is_edge(line) -> bool:
    return line.kind == "EDGE"


def needs_mesh(line) -> bool:
    """Is the line's 3D part read from a mesh (an edge, or a direction along an edge)?"""
    return line.kind == "EDGE" or line.axis == "EDGE"


def colour(line):
    """The tool's colour of a line: its axis's, or the edges' colour."""
    return AXIS_COLOURS.get(line.axis, EDGE_COLOUR) if line.kind == "DIRECTION" else EDGE_COLOUR


def direction_key(line):
    """What makes direction items one direction: their axis, or the edge they run along."""
    if line.axis != "EDGE":
        return line.axis
    return ("EDGE", line.object.name_full if line.object else None, line.vertex_a, line.vertex_b)


def enabled_rows(collection) -> np.ndarray:
    """Indices of the lines that are enabled and have a weight other than 0 (one that is not a
    number counts: it is refused by name later)."""
    if not len(collection):
        return np.zeros(0, dtype=int)
    w = items.column(collection, "weight")
    on = items.column(collection, "enabled", dtype=bool)
    return np.flatnonzero(on & ~(w == 0.0))


class LineSet(items.ItemSet):
    """Some lines of a camera, in the order of `rows` (their indices in cam.tltc.lines)."""

    prefix, noun = "line_", "line"
    name = staticmethod(label)

    def __init__(self, collection, rows):
        super().__init__(collection, rows)
        self.edge = np.array([is_edge(it) for it in self.items], dtype=bool)

    def segments(self, xy=None) -> np.ndarray:
        """(n, 2, 2) frame coordinates of each line's start and end (or `xy`), checked: Refusal for one
        that is not a number, lies thousands of frames off, or whose two points are one."""
        if xy is None and len(self):
            xy = np.stack([self.column("start", 2), self.column("end", 2)], axis=1)
        elif xy is None:
            xy = np.zeros((0, 2, 2))
        xy = np.asarray(xy, dtype=float).reshape(-1, 2, 2)
        bad = ~np.all(np.isfinite(xy), axis=(1, 2))
        if np.any(bad):
            k = int(np.argmax(bad))
            raise Refusal("line_not_finite", f"{self.label(k)} has a start or end that is not a number: set them")
        far = np.any(np.abs(xy - 0.5) > _FAR, axis=(1, 2))
        if np.any(far):
            k = int(np.argmax(far))
            raise Refusal(
                "line_far_off",
                f"{self.label(k)} has a start or end thousands of frames off the frame (frame coordinates run from 0 "
                "to 1): set them",
            )
        return xy

    def sync_edit_meshes(self) -> None:
        for obj in {it.object for it in self.items if needs_mesh(it) and it.object is not None}:
            if obj.mode == "EDIT":
                obj.update_from_editmode()


class _Ends:
    """The two ends of the lines read from meshes, as pins.world_positions reads pins: end 2i is
    vertex A of the i-th of `ks`, end 2i + 1 its vertex B."""

    def __init__(self, lineset: LineSet, ks):
        self.lineset, self.ks = lineset, np.asarray(ks, dtype=int)
        self.code, self.noun = lineset.code, lineset.noun  # a line's refusals, as pins.world_positions raises them

    def point_name(self, i: int) -> str:
        line = self.lineset.items[int(self.ks[i // 2])]
        return f"vertex {line.vertex_b if i % 2 else line.vertex_a} of '{line.object.name}'"

    def __len__(self) -> int:
        return 2 * len(self.ks)

    def label(self, i: int) -> str:
        return self.lineset.label(int(self.ks[i // 2]))

    def split_groups(self) -> list:
        return pins.split(self.groups())

    def groups(self) -> list:
        found = {}
        for i, k in enumerate(self.ks):
            line = self.lineset.items[k]
            obj = line.object
            if obj is None:
                raise Refusal(
                    self.code("without_object"),
                    f"{self.lineset.label(int(k))} has no object (was it deleted?): remove the line or set its object",
                )
            entry = found.setdefault(obj.name_full, (obj, [], []))
            entry[1].extend((2 * i, 2 * i + 1))
            entry[2].extend((line.vertex_a, line.vertex_b))
        return [(obj, np.asarray(at), np.asarray(v, dtype=np.int64)) for obj, at, v in found.values()]


def world_ends(depsgraph, lineset: LineSet, ks, camera_object=None) -> np.ndarray:
    """(len(ks), 2, 3) world positions of the two vertices of the lines `ks` (positions in the
    set), with pins.world_positions' checks, raised with the lines' codes ("line_...")."""
    if len(ks) == 0:
        return np.zeros((0, 2, 3))
    return pins.world_positions(depsgraph, _Ends(lineset, ks), camera_object).reshape(-1, 2, 3)


@dataclass(frozen=True)
class LineArrays:
    """Lines as core.solve takes them. edge: (n,) which of the set's lines are edges; ends (k, 2, 3)
    world, lines (k, 2, 2) core pixels, edge_weights (k,); dirs (j, 3) world, segments (j, 2, 2) core
    pixels, direction_weights (j,), in the set's order among edges and among directions."""

    edge: np.ndarray
    ends: np.ndarray
    lines: np.ndarray
    edge_weights: np.ndarray
    dirs: np.ndarray
    segments: np.ndarray
    direction_weights: np.ndarray

    @classmethod
    def empty(cls) -> LineArrays:
        z = np.zeros
        return cls(z(0, bool), z((0, 2, 3)), z((0, 2, 2)), z(0), z((0, 3)), z((0, 2, 2)), z(0))

    def __len__(self) -> int:
        return len(self.edge)

    def counts(self) -> bool:
        """Does any line count (a weight above 0)?"""
        return bool(np.any(self.edge_weights > 0.0) or np.any(self.direction_weights > 0.0))

    def options(self) -> dict:
        """core.solve's keyword arguments for these lines (nothing without lines)."""
        out = {}
        if len(self.ends):
            out.update(edges=(self.ends, self.lines), edge_weights=self.edge_weights)
        if len(self.dirs):
            out.update(directions=(self.dirs, self.segments), direction_weights=self.direction_weights)
        return out

    def weights(self) -> np.ndarray:
        """(n,) every line's weight in the set's order."""
        w = np.empty(len(self.edge))
        w[self.edge], w[~self.edge] = self.edge_weights, self.direction_weights
        return w

    def with_weights(self, w) -> LineArrays:
        w = np.asarray(w, dtype=float)
        return replace(self, edge_weights=w[self.edge], direction_weights=w[~self.edge])

    def pixel_segments(self) -> np.ndarray:
        """(n, 2, 2) every line's two image points in core pixels, in the set's order."""
        out = np.empty((len(self.edge), 2, 2))
        out[self.edge], out[~self.edge] = self.lines, self.segments
        return out

    def with_segment(self, k: int, segment_px) -> LineArrays:
        """The arrays with the k-th line's two image points replaced (core pixels)."""
        which = int(np.count_nonzero(self.edge[:k]))
        if self.edge[k]:
            lines = self.lines.copy()
            lines[which] = segment_px
            return replace(self, lines=lines)
        segments = self.segments.copy()
        segments[k - which] = segment_px
        return replace(self, segments=segments)

    def _in_order(self, out, edge_part, direction_part) -> np.ndarray:
        """`out` with a solution's per-line values, given per kind (None where it has none), put in
        the set's order."""
        if edge_part is not None and len(self.ends):
            out[self.edge] = edge_part
        if direction_part is not None and len(self.dirs):
            out[~self.edge] = direction_part
        return out

    def residuals(self, sol) -> np.ndarray:
        """(n, 2) a solution's line residuals in the set's order (pixels)."""
        return self._in_order(np.zeros((len(self.edge), 2)), sol.edge_residuals, sol.direction_residuals)

    def errors(self, sol) -> np.ndarray:
        """(n,) each line's error in a solution: the length of its two residuals (pixels)."""
        r = self.residuals(sol)
        return np.hypot(r[:, 0], r[:, 1])

    def inliers(self, sol) -> np.ndarray:
        """(n,) which lines a robust solve kept (all without one)."""
        return self._in_order(np.ones(len(self.edge), dtype=bool), sol.edge_inliers, sol.direction_inliers)

    def measure(self, camera) -> np.ndarray:
        """(n,) each line's error through a core camera (the camera as written): the length of its two
        residuals, core.lines' distances (inf for an edge with an end at or behind the camera)."""
        out = np.empty(len(self.edge))
        if len(self.ends):
            d = core_lines.edge_distances(camera, self.ends, self.lines)
            err = np.hypot(d[:, 0], d[:, 1])
            depth = camera.to_camera(self.ends.reshape(-1, 3))[:, 2].reshape(-1, 2)
            err[np.any(depth <= 0.0, axis=1)] = np.inf
            out[self.edge] = err
        if len(self.dirs):
            d = core_lines.direction_distances(camera, self.dirs, self.segments)
            out[~self.edge] = np.hypot(d[:, 0], d[:, 1])
        return out


def read(depsgraph, lineset: LineSet, intr: bridge.Intrinsics, camera_object=None, xy=None, weights=None) -> LineArrays:
    """The set's lines as core arrays: ends and directions from the evaluated scene, segments (their
    start and end, or `xy` (n, 2, 2) frame coordinates) in core pixels, weights (or `weights`).
    Refusal naming the first line that cannot be read."""
    if not len(lineset):
        return LineArrays.empty()
    w = lineset.weights() if weights is None else np.asarray(weights, dtype=float)
    xy = lineset.segments(xy)
    px = bridge.frame_to_pixels(intr, xy.reshape(-1, 2)).reshape(-1, 2, 2)
    same = np.all(np.abs(px[:, 0] - px[:, 1]) < 1e-9, axis=1)
    if np.any(same):
        k = int(np.argmax(same))
        raise Refusal("line_degenerate", f"{lineset.label(k)} has its start and end on one spot: move one of them")
    mesh_ks = [k for k, it in enumerate(lineset.items) if needs_mesh(it)]
    ends = world_ends(depsgraph, lineset, mesh_ks, camera_object)
    by_k = dict(zip(mesh_ks, ends, strict=True))
    edge = lineset.edge
    dirs = np.empty((int(np.count_nonzero(~edge)), 3))
    j = 0
    for k, it in enumerate(lineset.items):
        if edge[k]:
            continue
        if it.axis == "EDGE":
            a, b = by_k[k]
            d = b - a
            if not np.linalg.norm(d) > 1e-12 * max(1.0, float(np.abs(a).max())):
                raise Refusal(
                    "line_direction_zero",
                    f"{lineset.label(k)} runs along an edge whose two vertices are at one place, which has no "
                    "direction: pick two vertices apart",
                )
            dirs[j] = d / np.linalg.norm(d)
        else:
            dirs[j] = AXES[it.axis]
        j += 1
    edge_ks = np.flatnonzero(edge)
    return LineArrays(
        edge=edge,
        ends=np.array([by_k[int(k)] for k in edge_ks]).reshape(-1, 2, 3),
        lines=px[edge],
        edge_weights=w[edge],
        dirs=dirs,
        segments=px[~edge],
        direction_weights=w[~edge],
    )


def set_errors(lineset: LineSet, errors, inliers=None) -> None:
    """Each line's error (and outlier flag) after a solve; lines that did not take part keep theirs."""
    collection = lineset.collection
    if not len(collection):
        return
    err = pins.column(collection, "error")
    out = pins.column(collection, "is_outlier", dtype=bool)
    errors = np.asarray(errors, dtype=float)
    err[lineset.rows] = np.where(np.isfinite(errors), errors, -1.0)
    out[lineset.rows] = False if inliers is None else ~np.asarray(inliers, dtype=bool)
    collection.foreach_set("error", err)
    collection.foreach_set("is_outlier", out)


class LineTally:
    """An animation run's line errors: each line's squared error and frame count, for its rms over
    the frames it counted in."""

    def __init__(self, n: int):
        self.err2, self.seen = np.zeros(n), np.zeros(n, dtype=int)

    def solved(self, lines: LineArrays, sol) -> None:
        on = lines.weights() > 0.0
        self.err2[on] += lines.errors(sol)[on] ** 2
        self.seen[on] += 1

    def errors(self) -> np.ndarray:
        """(n,) each line's rms error over the frames where it counted (-1 where it never did)."""
        return np.where(self.seen > 0, np.sqrt(self.err2 / np.maximum(self.seen, 1)), -1.0)

    def write(self, lineset: LineSet) -> None:
        if len(lineset):
            set_errors(lineset, self.errors())
