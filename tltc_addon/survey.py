"""Unknown points (issue 22): objects whose pinned points nobody measured (obj.tltc.solve_position),
placed from the cameras that pin them (core.triangulate, core.solve_bundle).

- Triangulate (tltc.triangulate) holds the cameras and solves only the unknown points.
- Solve Set (tltc.solve_set) solves the cameras' poses (and focal lengths: one per camera data) and
  the unknown points as one problem; the known pins fix the frame.
A point is an empty's origin (vertex -1) or a pinned vertex of a mesh, written in object space. A
point pinned in one camera only, or whose rays meet behind a camera or at less than 2 degrees, is
left as it was and named. Everything written is measured again as Blender evaluates it (the pins
re-read through the depsgraph, the cameras from their evaluated matrices): where it is not what was
solved, everything is put back and the operator refuses. Each placed point's sigma (scene units, from
the joint covariance) and rms (px) are kept in obj.tltc.solved_points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import core
from ..core import bundle as core_bundle
from . import animation, bridge, channels, numbers, pins, plate, refusals, solve_setup, verify
from .actions import Outcome, outliers_text
from .refusals import Refusal

POORLY_PLACED = core_bundle.POORLY_PLACED  # degrees
HELD = ("focal", "position", "rotation")
WRITE_TOLERANCE = 1e-4  # scene units per unit of the scene's size: a written point read back further off was moved


@dataclass
class Survey:
    """What the chosen cameras pin: the camera objects, their core cameras and intrinsics, the
    observations (view, point, targets in core pixels) of the unknown points and of the known ones
    (points numbered: unknown 0 .. u - 1, then known), each unknown point's (object, vertex), and
    each observation's pin label."""

    cams: list
    cameras: list
    intrs: list
    view: np.ndarray
    point: np.ndarray
    targets: np.ndarray
    keys: list  # (object, vertex) per unknown point
    known: np.ndarray  # (k, 3) world positions of the known points
    labels: list = field(default_factory=list)
    rows: np.ndarray = None  # (k,) each observation's pin: its index in its camera's cam.tltc.pins
    frames: list = field(default_factory=list)  # each view's frame (None: the frame shown)

    @property
    def n_unknown(self) -> int:
        return len(self.keys)

    def point_name(self, i: int) -> str:
        obj, v = self.keys[i]
        return f"'{obj.name}'" if v < 0 else f"vertex {v} of '{obj.name}'"

    def pins_of(self, i: int) -> str:
        return ", ".join(self.labels[j] for j in np.flatnonzero(self.point == i))


def chosen_cameras(context, which: str) -> list:
    """The camera objects of the scene ('ALL') or the selected ones ('SELECTED') that have enabled pins."""
    objs = context.selected_objects if which == "SELECTED" else context.scene.objects
    cams = [o for o in objs if o.type == "CAMERA" and len(pins.enabled_rows(o.tltc.pins))]
    return sorted(cams, key=lambda o: o.name)


def gather(context, which: str, need_known: bool, frames=None) -> Survey:
    """The survey of the chosen cameras' pins: one view per camera, or with `frames` one per camera
    and frame (the pins' targets where each frame has them: their clip tracks' markers, or their
    keyed targets; the camera as evaluated there). Raises Refusal."""
    scene = context.scene
    cams = chosen_cameras(context, which)
    if not cams:
        what = "selected " if which == "SELECTED" else ""
        raise Refusal("no_cameras", f"No {what}camera has enabled pins: pin the unknown points in two cameras or more")
    cameras, intrs, view, point, targets, labels, keys, known, rows, objs = [], [], [], [], [], [], {}, {}, [], []
    view_frames = []
    for frame in frames if frames is not None else (None,):
        if frame is not None:
            scene.frame_set(frame)
        depsgraph = context.evaluated_depsgraph_get()
        for cam in cams:
            if cam.data.type != "PERSP":
                raise Refusal("not_perspective", f"Camera '{cam.name}' is not a perspective camera: unknown points are "
                                                 "placed from perspective cameras only")  # fmt: skip
            _check_pinhole(scene, cam)
            refusals.check_overscan(cam, solve_setup.render_of(scene, cam))
            intr = bridge.camera_data_to_intrinsics(*plate.solve_frame(scene, cam, solve_setup.render_of(scene, cam)))
            i = len(cameras)
            cameras.append(bridge.world_to_core(np.array(cam.evaluated_get(depsgraph).matrix_world), intr))
            intrs.append(intr)
            objs.append(cam)
            view_frames.append(frame)
            pinset = pins.PinSet(cam.tltc.pins, pins.enabled_rows(cam.tltc.pins))
            if frame is None:
                xy, present = pinset.targets(intr), np.ones(len(pinset), bool)
            else:  # the targets this frame has (a track's marker, a keyed target), at the pins' weights there
                found, present = animation.Targets(scene, cam, pinset, animation.KEYED,
                                                   animation.check_clip(scene, cam, pinset)).at(frame)  # fmt: skip
                present &= animation.pin_weights(pinset, frame) > 0.0
                xy = np.zeros((len(pinset), 2))
                if present.any():
                    pins.check_targets(pinset, found, np.flatnonzero(present))
                    xy[present] = bridge.frame_to_pixels(intr, found[present])
            unknown = np.array([pin.object is not None and pin.object.tltc.solve_position for pin in pinset.items],
                               bool)  # fmt: skip
            take = present & (unknown | (frame is None))
            if (take & ~unknown).any():
                sub = pins.PinSet(cam.tltc.pins, pinset.rows[take & ~unknown])
                world = pins.world_positions(depsgraph, sub, cam)
            else:
                world = np.zeros((0, 3))
            at_known = iter(range(len(world)))
            where = "" if frame is None else f" at frame {frame}"
            for k in np.flatnonzero(take):
                pin = pinset.items[k]
                if unknown[k]:
                    if pin.object.type not in ("EMPTY", "MESH") or (pin.vertex >= 0 and pin.object.type != "MESH"):
                        text = (f"{pinset.label(k)} of '{cam.name}' is on '{pin.object.name}', which is neither an "
                                "empty nor a mesh: an unknown point is an empty or a mesh's vertex")  # fmt: skip
                        raise Refusal("unknown_not_placeable", text)
                    key = (pin.object.name_full, int(pin.vertex) if pin.object.type == "MESH" else -1)
                    index = keys.setdefault(key, (len(keys), pin.object, key[1]))[0]
                    point.append(("u", index))
                else:
                    j = next(at_known)
                    key = (pin.object.name_full, int(pin.vertex))
                    index = known.setdefault(key, (len(known), world[j]))[0]
                    point.append(("k", index))
                view.append(i)
                rows.append(int(pinset.rows[k]))
                targets.append(xy[k])
                labels.append(f"{pinset.label(k)} of '{cam.name}'{where}")
    cams = objs
    if not keys:
        raise Refusal("no_unknown_points", "No pin is on an unknown point: tick Solve Position on the objects whose "
                                           "pinned points are to be placed")  # fmt: skip
    u = len(keys)
    idx = np.array([i if kind == "u" else u + i for kind, i in point])
    known_world = np.array([w for _, w in sorted(known.values(), key=lambda t: t[0])]).reshape(-1, 3)
    order = sorted(keys.values(), key=lambda t: t[0])
    survey = Survey(cams, cameras, intrs, np.array(view), idx, np.array(targets).reshape(-1, 2),
                    [(obj, v) for _, obj, v in order], known_world, labels, np.array(rows, int),
                    view_frames)  # fmt: skip
    if need_known and not len(known_world):
        raise Refusal(core_bundle.FREE_GAUGE, "The known pins do not fix the frame: no pin is on a known point. Pin at "
                                              "least three known points that are not on one line")  # fmt: skip
    return survey


def _unplaced_text(survey, sol, seen, frames=None, unplaceable=None, unfixed=None) -> list:
    """A sentence for each unknown point left as it was: pinned in one camera, its rays meeting behind
    a camera, or at less than POORLY_PLACED degrees."""
    out = []
    for i in range(survey.n_unknown):
        if seen[i] < 2:
            if frames is None:
                out.append(f"{survey.point_name(i)} is pinned in one camera only ({survey.pins_of(i)}): pin it in a "
                           "second camera to place it, or, for a camera whose pins follow tracks, Triangulate over "
                           "the frames of its shot (Start and End)")  # fmt: skip
            else:
                out.append(f"{survey.point_name(i)} has a target on one frame only ({survey.pins_of(i) or 'none'}): "
                           "track it over more frames to place it")  # fmt: skip
        elif not sol.valid[i] or (unplaceable is not None and unplaceable[i]):
            out.append(f"the rays of {survey.point_name(i)} meet behind a camera that sees it ({survey.pins_of(i)}): "
                       "check those pins' targets")  # fmt: skip
        elif unfixed is not None and unfixed[i]:
            out.append(f"{survey.point_name(i)} is not fixed by the pins ({survey.pins_of(i)}): they have fewer "
                       "equations than the cameras and points have unknowns; pin more known points or "
                       "views")  # fmt: skip
        elif sol.angle[i] < POORLY_PLACED:
            out.append(f"{survey.point_name(i)} is poorly placed: its rays meet at {sol.angle[i]:.2g} degrees "
                       f"({survey.pins_of(i)}), so its depth is not known; pin it in cameras further "
                       "apart")  # fmt: skip
    return out


class _Written:
    """What a write changed, to put it back bit for bit: objects' location, rotation and scale
    channels, meshes' vertex positions, cameras' lenses."""

    def __init__(self):
        self.channels, self.vertices, self.lenses = {}, {}, {}

    def transform(self, obj):
        paths = ("location", channels.rotation_path(obj), "scale")
        self.channels.setdefault(obj.name_full, (obj, {p: tuple(getattr(obj, p)) for p in paths}))

    def vertex(self, obj, v):
        self.vertices.setdefault((obj.name_full, v), (obj, v, tuple(obj.data.vertices[v].co)))

    def lens(self, data):
        self.lenses.setdefault(data.name_full, (data, data.lens))

    def undo(self, view_layer):
        for obj, values in self.channels.values():
            for path, value in values.items():
                setattr(obj, path, value)
        for obj, v, co in self.vertices.values():
            obj.data.vertices[v].co = co
            obj.data.update()
        for data, lens in self.lenses.values():
            data.lens = lens
        view_layer.update()


def _write_points(survey, points, placed, written) -> None:
    """Each placed unknown point into the scene: an empty's location channel (through its parent and
    delta location, its rotation and scale untouched), a mesh vertex in object space."""
    from mathutils import Matrix, Vector

    for i in np.flatnonzero(placed):
        obj, v = survey.keys[i]
        if v < 0:
            written.transform(obj)
            space = channels.parent_space(obj)  # world = space @ T(location + delta) @ ...
            local = np.linalg.solve(space[:3, :3], np.asarray(points[i], dtype=float) - space[:3, 3])
            obj.location = tuple(float(c) for c in local - np.asarray(obj.delta_location, dtype=float))
        else:
            written.vertex(obj, v)
            obj.data.vertices[v].co = Matrix(obj.matrix_world).inverted() @ Vector(tuple(float(c) for c in points[i]))
    for obj in {survey.keys[i][0] for i in np.flatnonzero(placed) if survey.keys[i][1] >= 0}:
        obj.data.update()


def _read_points(context, survey, placed) -> np.ndarray:
    """(u, 3) the unknown points as Blender evaluates them now (nan for those not placed)."""
    depsgraph = context.evaluated_depsgraph_get()
    out = np.full((survey.n_unknown, 3), np.nan)
    vertices = pins.EvaluatedVertices(depsgraph)
    for i in np.flatnonzero(placed):
        obj, v = survey.keys[i]
        p = vertices.position(obj, v)
        if p is not None:
            out[i] = p
    return out


def _record(survey, sol, placed) -> None:
    """obj.tltc.solved_points: each placed point's vertex, sigma and rms (the object's earlier entries replaced)."""
    cleared = set()
    for i in np.flatnonzero(placed):
        obj, v = survey.keys[i]
        if obj.name_full not in cleared:
            obj.tltc.solved_points.clear()
            cleared.add(obj.name_full)
        item = obj.tltc.solved_points.add()
        item.vertex = v
        item.sigma = float(sol.sigma[i]) if math.isfinite(sol.sigma[i]) else 0.0
        item.rms = float(sol.point_rms[i])


def _measure(survey, cameras, points) -> np.ndarray:
    """(k,) each observation's error in pixels for cameras and points (the unknown ones, then the known)."""
    P = np.vstack([points, survey.known])
    err = np.empty(len(survey.view))
    for i, cam in enumerate(cameras):
        on = survey.view == i
        err[on] = np.hypot(*(cam.project(P[survey.point[on]]) - survey.targets[on]).T)
    return err


def _evaluated_cameras(context, survey) -> list:
    """The chosen cameras as Blender evaluates them now (matrices and lenses re-read)."""
    depsgraph = context.evaluated_depsgraph_get()
    out = []
    for cam in survey.cams:
        intr = bridge.camera_data_to_intrinsics(*plate.solve_frame(context.scene, cam,
                                                                   solve_setup.render_of(context.scene, cam)))
        out.append(bridge.world_to_core(np.array(cam.evaluated_get(depsgraph).matrix_world), intr))
    return out


def triangulate(context, which: str = "ALL", frame_start=None, frame_end=None) -> Outcome:
    """Place the unknown points the chosen cameras pin, the cameras held (at the current frame, or over
    the frames frame_start .. frame_end of a shot: each camera on each frame one view, as its path and
    its pins' tracks have it there); the scene as it was on a refusal."""
    frames = None
    if frame_start is not None or frame_end is not None:
        scene = context.scene
        fs = scene.frame_start if frame_start is None else int(frame_start)
        fe = scene.frame_end if frame_end is None else int(frame_end)
        if fe < fs:
            return Outcome.error(f"The frame range {fs} to {fe} is empty: the last frame must not be before the first",
                                 "empty_range")  # fmt: skip
        frames = range(fs, fe + 1)
    return _solve(context, which, free_cameras=False, frames=frames)


def _check_pinhole(scene, cam) -> None:
    """Unknown points are placed through pinhole cameras: a camera whose Clip has a lens that bends
    its rays is refused (its targets are where that lens puts them)."""
    clip = cam.tltc.clip
    if plate.readable(clip) and any(v != 0.0 for v in plate.coefficients(clip).values()):
        raise Refusal(
            "distorted_lens",
            f"Camera '{cam.name}' sees through the lens of its Clip '{clip.name}', which has distortion: unknown "
            "points are placed through pinhole cameras only. Clear the camera's Clip, or set the clip's distortion to "
            "zero (Movie Clip Editor > Track > Camera > Lens)",
        )


def _check_writable(cams) -> None:
    """Solve Set writes each camera's pose and focal length without keys: refused where Blender would
    put something else back (keys, drivers, constraints, locked channels, linked data)."""
    for cam in cams:
        solved = channels.Solved(focal=cam.tltc.solve_focal, location=True, rotation=True, shift=False)
        refusals.check_camera(cam, solved)
        refusals.check_writable(cam, solved, channels.is_constrained(cam))
        keyed = verify.animated(cam, channels.solved_paths(cam, solved))
        if keyed:
            raise Refusal(
                "camera_animated",
                f"Camera '{cam.name}' has keyed {', '.join(keyed)}: Solve Set writes each camera's pose without keys, "
                "which its keys would put back. Solve its animation instead, or remove its keys",
            )


def _data_shared_with_others(scene, cams) -> str:
    """The sentence for a chosen camera whose camera data another camera of the scene uses that is not
    chosen (Solve Set would change its lens unmeasured), or ''."""
    chosen = {c.name_full for c in cams}
    for cam in cams:
        others = [o for o in scene.objects if o.type == "CAMERA" and o.data == cam.data and o.name_full not in chosen]
        if others:
            return (f"Camera '{cam.name}' shares its camera data '{cam.data.name}' with camera '{others[0].name}', "
                    "which is not chosen: Solve Set would change its lens too. Choose it as well (Cameras: All), or "
                    "give the camera data of its own")  # fmt: skip
    return ""


def solve_set(context, which: str = "ALL") -> Outcome:
    """Solve the chosen cameras and the unknown points they pin as one problem."""
    return _solve(context, which, free_cameras=True)


def _solve(context, which, free_cameras, frames=None) -> Outcome:
    scene = context.scene
    now = (scene.frame_current, scene.frame_subframe)
    try:
        survey = gather(context, which, need_known=free_cameras, frames=frames)
        if free_cameras:
            _check_writable(survey.cams)
    except Refusal as e:
        return Outcome.refused(e)
    finally:
        if frames is not None:
            scene.frame_set(now[0], subframe=now[1])
    u = survey.n_unknown
    n = u + len(survey.known)
    obs = (survey.view, survey.point, survey.targets)
    X, valid = core.triangulate(survey.cameras, obs, n)
    start = np.vstack([X[:u], survey.known])
    free = np.arange(n) < u
    # An unknown point the linear solve cannot place (behind a camera, one centre, parallel rays)
    # takes no part: its row is zeros, which the iteration would take for a start.
    seen = np.array([len(np.unique(survey.view[survey.point == i])) for i in range(u)])
    unplaceable = ~valid[:u] & (seen >= 2)
    weights = np.where(np.concatenate([unplaceable, np.zeros(n - u, bool)])[survey.point], 0.0, 1.0)
    options = dict(lock=HELD)
    if free_cameras:
        datas = {c.data.name_full for c in survey.cams}
        if len(datas) not in (1, len(survey.cams)):
            return Outcome.error("Some of the cameras share a camera data and others do not: give every camera its own "
                                 "camera data, or all one", "mixed_lenses")  # fmt: skip
        focal = {c.tltc.solve_focal for c in survey.cams}
        if len(focal) > 1:
            return Outcome.error("Solve Focal Length is on for some of the cameras and off for others: Solve Set "
                                 "solves them together, so set it the same on every camera", "mixed_focal")  # fmt: skip
        shared_data = _data_shared_with_others(context.scene, survey.cams)
        if shared_data:
            return Outcome.error(shared_data, "shared_with_unchosen")
        solve_focal = focal.pop()
        options = dict(shared=("focal",) if len(datas) == 1 and len(survey.cams) > 1 else (),
                       lock=() if solve_focal else ("focal",))  # fmt: skip
    settings = survey.cams[0].tltc  # the first camera's Robust and Outlier Threshold, for all
    try:
        sol = core.solve_bundle(start, obs, survey.cameras, free_points=free, robust=settings.robust,
                                threshold=settings.outlier_threshold, weights=weights, **options)  # fmt: skip
    except core.Refusal as e:
        text = str(e)
        return Outcome.error(f"{text[:1].upper()}{text[1:]}. The cameras and points are unchanged", e.code)
    except ValueError as e:
        return Outcome.error(f"Cannot place the unknown points: {e}", "cannot_solve")
    unfixed = ~np.isfinite(sol.sigma[:u])  # its pins (or the whole problem's) do not fix it: any place fits
    placed = sol.valid[:u] & ~unplaceable & (seen >= 2) & (sol.angle[:u] >= POORLY_PLACED) & ~unfixed
    left = _unplaced_text(survey, sol, seen, frames, unplaceable, unfixed)
    if not placed.any():
        return Outcome.error("No unknown point can be placed: " + "; ".join(left) + ". The scene is unchanged",
                             "no_point_placed")  # fmt: skip
    if not sol.converged:
        return Outcome.error(f"The solve of the unknown points did not converge ({sol.message}): the scene is "
                             "unchanged; check the pins' targets", "not_converged")  # fmt: skip
    written = _Written()
    try:
        _write_points(survey, sol.points, placed, written)
        if free_cameras:
            _write_cameras(survey, sol.cameras, written)
        context.view_layer.update()
        size = float(np.linalg.norm(np.ptp(np.vstack([sol.points[:u][placed], survey.known]), axis=0))) or 1.0
        errors = np.zeros(len(survey.view))
        for frame in dict.fromkeys(survey.frames):  # each frame the views were read at, evaluated again
            whole = now[0] if frame is None else frame
            scene.frame_set(whole, subframe=now[1] if frame is None else 0.0)  # keyed channels put back here
            here = np.array([f == frame for f in survey.frames])
            points_now = _read_points(context, survey, placed)
            off = np.linalg.norm(np.where(placed[:, None], points_now - sol.points[:u], 0.0), axis=1)
            if not np.isfinite(off).all() or off.max() > WRITE_TOLERANCE * size:
                worst = int(np.nanargmax(np.where(np.isfinite(off), off, np.inf)))
                where = "" if frame is None else f" at frame {frame}"
                text = (f"{survey.point_name(worst)} is not where it was written{where} (a parent, constraint, "
                        "driver, modifier or keyed channel moves it): the scene is unchanged")  # fmt: skip
                raise Refusal("point_not_written", text)
            cameras_now = _evaluated_cameras(context, survey)  # as Blender evaluates them at this frame
            on = here[survey.view]
            errors[on] = _measure(survey, cameras_now, np.where(placed[:, None], points_now, start[:u]))[on]
        scene.frame_set(now[0], subframe=now[1])
    except (Refusal, ValueError, np.linalg.LinAlgError) as e:
        written.undo(context.view_layer)
        scene.frame_set(now[0], subframe=now[1])
        if isinstance(e, Refusal):
            return Outcome.refused(e)
        return Outcome.error(f"The unknown points cannot be written ({e}): a parent with a scale of 0? The scene is "
                             "unchanged", "point_not_written")  # fmt: skip
    _record(survey, sol, placed)
    inliers = np.ones(len(errors), bool) if sol.inliers is None else sol.inliers.copy()
    inliers |= (survey.point < u) & ~placed[np.minimum(survey.point, u - 1)]  # not used, so not an outlier
    _set_pin_errors(survey, errors, inliers)
    counted = (placed[np.minimum(survey.point, u - 1)] | (survey.point >= u)) & inliers
    rms = float(np.sqrt(np.mean(errors[counted] ** 2))) if counted.any() else 0.0
    what = "the cameras and " if free_cameras else ""
    sigma = sol.sigma[:u][placed]
    n_cams = len({c.name_full for c in survey.cams}) if frames is not None else len(survey.cams)
    views = f"{n_cams} camera{'s' * (n_cams != 1)}" + (f" over {len(frames)} frames" if frames is not None else "")
    top = float(sigma.max())
    spread = ("sigma unknown" if not math.isfinite(top) else "sigma under 0.001 scene units" if top < 0.001
              else f"sigma up to {numbers.plain(top)} scene units")  # fmt: skip
    placed_n = int(placed.sum())
    message = (f"Placed {placed_n} unknown point{'s' * (placed_n != 1)} from {views}"
               f"{' (solved with them)' if free_cameras else ''}: rms {numbers.pixels(rms)} as written, {spread}")
    code = ""
    if left:
        message += "; left as they were: " + "; ".join(left)
        code = code or "left_points"
    outliers = [survey.labels[j] for j in np.flatnonzero(~inliers)]
    if outliers:
        message += outliers_text(outliers)
        code = code or "outliers"
    if rms > 3.0:
        message = f"The pins cannot all be matched: {what}points are at the best fit. " + message
        code = "poor_fit"
    return Outcome(True, message, "WARNING" if code else "INFO", code)


def _set_pin_errors(survey, errors, inliers) -> None:
    """Each chosen camera's pins' error as written (the rms over the frames, when views are frames)
    and outlier flag (an outlier on some frame); its other pins cleared."""
    for cam in {c.name_full: c for c in survey.cams}.values():
        collection = cam.tltc.pins
        n = len(collection)
        on = np.array([c == cam for c in survey.cams])[survey.view]
        count = np.bincount(survey.rows[on], minlength=n)
        err2 = np.bincount(survey.rows[on], errors[on] ** 2, minlength=n)
        err = np.where(count > 0, np.sqrt(err2 / np.maximum(count, 1)), -1.0)
        outlier = np.bincount(survey.rows[on], ~inliers[on], minlength=n) > 0
        collection.foreach_set("error", np.where(np.isfinite(err), err, -1.0))
        collection.foreach_set("is_outlier", outlier)


def _write_cameras(survey, cameras, written) -> None:
    """Each solved camera's pose (its location and rotation channels, through its parent, continuous
    with their values) and focal length (into its camera data)."""
    for cam, c, intr in zip(survey.cams, cameras, survey.intrs, strict=True):
        written.transform(cam)
        values = channels.values(cam, c, channels.parent_space(cam))
        for path, value in values.items():
            setattr(cam, path, value)
        written.lens(cam.data)
        cam.data.lens = intr.focal_to_lens(c.focal)
