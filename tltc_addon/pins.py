"""Reading pins: which take part in a solve, where their points are in the evaluated scene, their
targets and weights, and how a report names them. Every per-pin property is read in one
foreach_get and every pinned mesh once, so the cost is linear in the number of pins."""

from __future__ import annotations

import re

import bmesh
import numpy as np

from . import bridge, items, versions
from .items import column
from .refusals import Refusal

# A target this many frame widths off the frame is a typing error (or inf stored as FLT_MAX).
_FAR_TARGET = 1e3
# A pinned point this far from the origin (scene units) is no point of a scene (inf stored as FLT_MAX).
_FAR_POINT = 1e15
_RANGE = re.compile(r"^(-?\d+)(?:-(-?\d+))?$")  # '12', '12-16', '-3--1'
# Modifiers after which a mesh's first vertices are still its own, in their order: those that move
# vertices or change only their data, and those that add theirs after the originals (checked on
# Blender 4.2 and 5.0 by tests/blender/test_verify.py). A pin names a vertex by its index in the
# mesh, and the evaluated mesh is read at that index; Python has no map from evaluated vertices to
# original ones (CD_ORIGINDEX is not exposed), so when the evaluated mesh has another number of
# vertices and a modifier not in this list (Mask, Decimate, Weld, Bevel, Boolean, Geometry Nodes,
# ...) is on, the index may name another vertex: refused (pin_vertices_renumbered).
KEEP_INDICES = frozenset({
    "ARMATURE", "CAST", "CURVE", "DISPLACE", "HOOK", "LAPLACIANDEFORM", "LATTICE", "MESH_DEFORM", "SHRINKWRAP",
    "SIMPLE_DEFORM", "SMOOTH", "CORRECTIVE_SMOOTH", "LAPLACIANSMOOTH", "SURFACE_DEFORM", "WARP", "WAVE", "CLOTH",
    "SOFT_BODY", "COLLISION", "SURFACE", "PARTICLE_SYSTEM", "DATA_TRANSFER", "NORMAL_EDIT", "WEIGHTED_NORMAL",
    "UV_PROJECT", "UV_WARP", "VERTEX_WEIGHT_EDIT", "VERTEX_WEIGHT_MIX", "VERTEX_WEIGHT_PROXIMITY", "TRIANGULATE",
    "SUBSURF", "MULTIRES", "MIRROR", "ARRAY", "SOLIDIFY", "EDGE_SPLIT",
})  # fmt: skip


def label(pin, index: int) -> str:
    """How a report names a pin: 'Pin 'House:5'' when it has a name, else by its place in the list
    (counted from 1, as the list shows them) and what it pins."""
    if pin.name:
        return f"Pin '{pin.name}'"
    obj = pin.object
    what = "no object" if obj is None else f"'{obj.name}', " + ("origin" if pin.vertex < 0 else f"vertex {pin.vertex}")
    return f"Pin {index + 1} ({what})"


class PinSet(items.ItemSet):
    """Some pins of a camera, in the order of `rows` (their indices in cam.tltc.pins)."""

    prefix, noun = "pin_", "pin"
    name = staticmethod(label)

    def __init__(self, collection, rows):
        super().__init__(collection, rows)
        self._groups = self._split = None

    def groups(self) -> list:
        """[(object, (k,) positions in the set, (k,) vertex indices)] per pinned object, read once
        (pins keep their object and vertex while a solve or a run goes on); Refusal for a pin with
        no object."""
        if self._groups is None:
            vertices = self.column("vertex", dtype=np.int64) if len(self) else np.zeros(0, dtype=np.int64)
            found = {}
            for k, pin in enumerate(self.items):
                obj = pin.object
                if obj is None:
                    raise Refusal(
                        self.code("without_object"),
                        f"{self.label(k)} has no object (was it deleted?): remove the pin or set its object",
                    )
                found.setdefault(obj.name_full, (obj, []))[1].append(k)
            self._groups = [(obj, np.asarray(ks), vertices[ks]) for obj, ks in found.values()]
        return self._groups

    def split_groups(self) -> list:
        """groups(), each with (the set's places of its pins on the origin, of its pins on a vertex, its
        highest vertex index or -1), worked out once: world_positions() reads them on every frame."""
        if self._split is None:
            self._split = split(self.groups())
        return self._split

    def point_name(self, k: int) -> str:
        """Where the k-th pin's point is, in a report's words: "vertex 5 of 'House'"."""
        pin = self.items[k]
        return f"the origin of '{pin.object.name}'" if pin.vertex < 0 else f"vertex {pin.vertex} of '{pin.object.name}'"

    def targets(self, intr: bridge.Intrinsics, xy=None) -> np.ndarray:
        """(m, 2) core pixels of the pins' targets (or of `xy`, frame coordinates per pin); Refusal
        for a target that is not a number or lies absurdly far off the frame."""
        xy = self.column("target", 2) if xy is None else np.asarray(xy, dtype=float)
        check_targets(self, xy)
        return bridge.frame_to_pixels(intr, xy)


def split(groups) -> list:
    """Each (object, places, vertex indices) of `groups` with (the places of its pins on the origin, of
    its pins on a vertex, its highest vertex index or -1), as world_positions() reads them."""
    return [(obj, ks, idx, (ks[idx < 0], ks[idx >= 0], int(idx.max()) if len(idx) else -1))
            for obj, ks, idx in groups]  # fmt: skip


def check_targets(pinset, xy, rows=None) -> None:
    """Refusal for the first pin (of `rows`, default all) whose target is not a number or far off the frame."""
    ks = np.arange(len(xy)) if rows is None else np.asarray(rows, dtype=int)
    sub = xy[ks]
    if (np.abs(sub - 0.5) <= _FAR_TARGET).all():  # every one a number, near the frame (a NaN compares False)
        return
    bad = ~np.all(np.isfinite(sub), axis=1)
    if np.any(bad):
        k = int(ks[np.argmax(bad)])
        raise Refusal("target_not_finite", f"{pinset.label(k)} has a target that is not a number: set its target")
    far = np.any(np.abs(sub - 0.5) > _FAR_TARGET, axis=1)
    if np.any(far):
        k = int(ks[np.argmax(far)])
        x, y = xy[k]
        raise Refusal(
            "target_far_off",
            f"{pinset.label(k)} has its target at ({x:.3g}, {y:.3g}), thousands of frames off the frame "
            "(frame coordinates run from 0 to 1): set its target",
        )


def in_scene(obj, scene) -> bool:
    """Is obj one of the scene's objects? An object deleted in the viewport stays in the file while a
    pin points at it (the pin holds a user), but no longer in any of the scene's collections."""
    return obj is not None and scene.objects.get(obj.name) == obj


def missing(pin, scene) -> bool:
    """Is the pin's object gone: unset, or no longer in the scene (deleted)?"""
    return not in_scene(pin.object, scene)


def enabled_rows(collection) -> np.ndarray:
    """Indices of the pins that are enabled and have a weight other than 0 (a weight that is not a
    number counts: it is refused by name later, never silently left out)."""
    w = column(collection, "weight")
    on = column(collection, "enabled", dtype=bool)
    return np.flatnonzero(on & ~(w == 0.0))


def taking_part(settings) -> np.ndarray:
    """The rows of the pins a run takes: those enabled now, and those whose Enabled is keyed or
    driven (read at every frame)."""
    animated = versions.animated_paths(settings.id_data)
    collection = settings.pins
    on = column(collection, "enabled", dtype=bool)
    if any(path.endswith(".enabled") for path in animated):
        for i, p in enumerate(collection):
            if not on[i] and p.path_from_id("enabled") in animated:
                on[i] = True
    return np.flatnonzero(on)


def follows_tracks(collection, rows) -> bool:
    """Does any of the pins `rows` of `collection` follow a clip track (footage: modes.resolve)?"""
    tracks = [p.track for p in collection]
    return any(tracks[i] for i in np.asarray(rows, dtype=int).tolist())


def moves_with(obj, root) -> bool:
    """Is obj the object `root` itself or parented (at any depth) under it? It moves with it (a pin on
    the camera's child; a pin on a tracked object's child, issue 21)."""
    while obj is not None:
        if obj == root:
            return True
        obj = obj.parent
    return False


def enabled_in_viewport(obj, view_layer) -> bool:
    """Does Blender evaluate obj in this view layer, so its evaluated data is where the frame puts
    it? Not when it, or every collection path to it, is disabled in viewports or excluded (its
    evaluated copy is then stale). Hidden (the eye) objects are evaluated."""
    if obj.hide_viewport or view_layer.objects.get(obj.name) != obj:
        return False

    def walk(layer, path_enabled):
        enabled = path_enabled and not layer.exclude and not layer.collection.hide_viewport
        if enabled and obj.name in layer.collection.objects and layer.collection.objects[obj.name] == obj:
            return True
        return any(walk(child, enabled) for child in layer.children)

    return walk(view_layer.layer_collection, True)


def _vertex_count(obj) -> int:
    return len(bmesh.from_edit_mesh(obj.data).verts) if obj.mode == "EDIT" else len(obj.data.vertices)


def _evaluated_coordinates(ev, obj) -> np.ndarray:
    """(n, 3) local vertex positions of the evaluated mesh (Edit Mode meshes through a temporary mesh,
    as their evaluated data holds no vertex array)."""
    if obj.mode == "EDIT":
        mesh = ev.to_mesh()
        try:
            co = column(mesh.vertices, "co", 3)
        finally:
            ev.to_mesh_clear()
        return co
    return column(ev.data.vertices, "co", 3)


def renumbering(obj, evaluated_count: int):
    """The modifier of obj that may leave its evaluated vertices numbered otherwise than its own
    (the evaluated mesh has evaluated_count vertices), or None when the indices are its own: the
    same number of vertices, or only modifiers of KEEP_INDICES."""
    if evaluated_count == _vertex_count(obj):
        return None
    editing = obj.mode == "EDIT"
    for mod in obj.modifiers:
        if mod.show_viewport and (mod.show_in_editmode or not editing) and mod.type not in KEEP_INDICES:
            return mod
    return None


def renumber_suspects(pinset: PinSet) -> str:
    """A sentence naming the pinned meshes whose enabled modifiers may renumber their vertices while
    keeping their number (Geometry Nodes can sort them; renumbering() only sees a change in number),
    so a pin may name another vertex than meant; '' when there is none. Said where the pins do not
    fit, as a cause to check."""
    seen = []
    for obj, _ks, idx in pinset.groups():
        if obj is None or obj.type != "MESH" or not np.any(np.asarray(idx) >= 0):
            continue
        mods = [m for m in obj.modifiers if m.show_viewport and m.type not in KEEP_INDICES]
        seen += [f"'{obj.name}' has modifier '{m.name}' ({m.type.replace('_', ' ').title()})" for m in mods[:1]]
    if not seen:
        return ""
    return (f"{'; '.join(seen[:3])}, which can renumber its vertices: a pin names a vertex of the mesh as evaluated, "
            "check that it is the one meant (or pin before the modifier, or disable it in viewports)")


def _first(mask, ks, idx) -> tuple[int, int]:
    """(place in the set, vertex index) of the first of an object's pins that mask selects."""
    j = int(np.argmax(mask))
    return int(ks[j]), int(idx[j])


def world_positions(depsgraph, pinset: PinSet, camera_object=None) -> np.ndarray:
    """(m, 3) world positions of the pins' points in the evaluated scene, float64. Refusal naming
    the first pin that cannot be read: no object, a vertex that is not there, an object Blender does
    not evaluate (disabled in viewports, or in an excluded collection: its data would be stale), or
    one that moves with the camera being solved."""
    out = np.empty((len(pinset), 3))
    for obj, ks, idx, split in pinset.split_groups():
        on_origin, on_vertex, top = split
        if camera_object is not None and moves_with(obj, camera_object):
            raise Refusal(
                pinset.code("moves_with_camera"),
                f"{pinset.label(int(ks[0]))} is on '{obj.name}', which moves with camera '{camera_object.name}': "
                "pin points of the scene, not of the camera",
            )
        if not in_scene(obj, depsgraph.scene):
            raise Refusal(
                pinset.code("object_missing"),
                f"{pinset.label(int(ks[0]))} is on '{obj.name}', which is missing: it is no longer in the scene (was "
                f"it deleted?). Remove the {pinset.noun}, or set its object",
            )
        ev = obj.evaluated_get(depsgraph)
        if not ev.is_evaluated or not enabled_in_viewport(obj, depsgraph.view_layer):
            raise Refusal(
                pinset.code("not_evaluated"),
                f"{pinset.label(int(ks[0]))} is on '{obj.name}', which Blender does not evaluate (it is disabled in "
                "viewports, or in an excluded collection), so where it is now cannot be read: enable it in viewports, "
                f"or disable the {pinset.noun}",
            )
        M = np.array(ev.matrix_world, dtype=float)
        if len(on_origin):
            out[on_origin] = M[:3, 3]
        if top < 0:  # no pin on a vertex
            continue
        on = idx >= 0
        if obj.type != "MESH":
            k, v = _first(on, ks, idx)
            raise Refusal(
                pinset.code("not_on_mesh"),
                f"{pinset.label(k)} names vertex {v} of '{obj.name}', which is not a mesh",
            )
        count = _vertex_count(obj)
        if top >= count:
            k, v = _first(on & (idx >= count), ks, idx)
            raise Refusal(
                pinset.code("vertex_missing"),
                f"{pinset.label(k)}: '{obj.name}' has {count} vertices, no vertex {v} "
                f"(was the mesh edited after the {pinset.noun} was added?): set the {pinset.noun}'s vertex again",
            )
        co = _evaluated_coordinates(ev, obj)
        mod = renumbering(obj, len(co))
        if mod is not None:
            k, v = _first(on, ks, idx)
            raise Refusal(
                pinset.code("vertices_renumbered"),
                f"{pinset.label(k)}: modifier '{mod.name}' of '{obj.name}' removes or renumbers its vertices "
                f"({len(co)} of {count} left), so vertex {v} of what Blender shows is not vertex {v} of the mesh: "
                "apply the modifier, or disable it in viewports while solving, or put the "
                f"{pinset.noun} on another object",
            )
        if top >= len(co):
            k, v = _first(on & (idx >= len(co)), ks, idx)
            raise Refusal(
                pinset.code("vertex_removed"),
                f"{pinset.label(k)}: the modifiers of '{obj.name}' leave no vertex {v}: "
                "pin a vertex that survives them",
            )
        out[on_vertex] = np.dot(co[idx[on]], M[:3, :3].T) + M[:3, 3]
    check_positions(pinset, out)
    return out


def check_positions(pinset, world) -> None:
    """Refusal naming the first pin whose point is not a number or absurdly far away (a vertex at
    FLT_MAX, 'infinity' as Blender stores it): no camera can be solved from it."""
    usable = np.abs(world) <= _FAR_POINT  # False for a NaN too
    if usable.all():
        return
    bad = ~usable.all(axis=1)
    k = int(np.argmax(bad))
    where, what = ", ".join(f"{v:.4g}" for v in world[k]), pinset.point_name(k)
    why = "which is not a number" if not np.all(np.isfinite(world[k])) else "too far away to solve with"
    raise Refusal(
        pinset.code("position_unusable"),
        f"{pinset.label(k)}: the position of {what} is not usable, ({where}) {why}: move it back into "
        f"the scene, or disable the {pinset.noun}",
    )


class EvaluatedVertices:
    """World positions of single vertices of evaluated objects, each mesh read once (for adding
    pins and drawing them)."""

    def __init__(self, depsgraph):
        self.depsgraph = depsgraph
        self._co = {}

    def position(self, obj, index: int):
        """(3,) world position of vertex `index` of obj (-1: its origin), or None when it cannot be
        read (no such vertex in the evaluated mesh, or an object Blender does not evaluate)."""
        ev = obj.evaluated_get(self.depsgraph)
        if not ev.is_evaluated:
            return None
        M = np.array(ev.matrix_world, dtype=float)
        if index < 0:
            return M[:3, 3]
        if obj.type != "MESH":
            return None
        co = self._co.get(obj.name_full)
        if co is None:
            co = _evaluated_coordinates(ev, obj)
            self._co[obj.name_full] = co = co if renumbering(obj, len(co)) is None else np.zeros((0, 3))
        if index >= len(co):
            return None
        return M[:3, :3] @ co[index] + M[:3, 3]


def frames_to_text(frames) -> str:
    """Frame numbers as ranges: [3, 4, 5, 9] -> '3-5, 9' (pin.outlier_frame_list)."""
    frames = sorted({int(f) for f in frames})
    parts, k = [], 0
    while k < len(frames):
        j = k
        while j + 1 < len(frames) and frames[j + 1] == frames[j] + 1:
            j += 1
        parts.append(str(frames[k]) if j == k else f"{frames[k]}-{frames[j]}")
        k = j + 1
    return ", ".join(parts)


def text_to_frames(text: str) -> list:
    """The frames of frames_to_text()'s ranges (what cannot be read is skipped)."""
    out = []
    for part in text.split(","):
        found = _RANGE.match(part.strip())
        if found:
            lo = int(found.group(1))
            hi = int(found.group(2)) if found.group(2) else lo
            out.extend(range(lo, hi + 1))
    return out


def outlier_at(pin, frame: int) -> bool:
    """Was the pin left out as an outlier at `frame` by the last robust animation run, or by the
    last single solve?"""
    if pin.is_outlier:
        return True
    return bool(pin.outlier_frames) and int(frame) in text_to_frames(pin.outlier_frame_list)
