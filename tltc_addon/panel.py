"""The "TTL Camera" tab in the 3D viewport's sidebar."""

import bpy

from . import actions, modes, numbers, pins, plate, viewport
from .modes import AUTO, FIXED, JOINT, LENS_NAMES, ZOOM


class TLTC_UL_pins(bpy.types.UIList):
    """The camera's pins: each with its error now (the camera and the model as they are, recomputed when
    the scene changes), 'missing' when its object is gone, the outlier mark of the last solve."""

    def draw_item(self, context, layout, data, pin, icon, active_data, active_prop, index):
        row = layout.row(align=True)
        row.prop(pin, "enabled", text="")
        row.prop(pin, "name", text="", emboss=False, icon="PINNED" if pin.vertex >= 0 else "OBJECT_ORIGIN")
        if pins.missing(pin, context.scene):
            row.label(text="missing", icon="ERROR")
            return
        live = viewport.live_errors(context, context.scene.camera) if data.id_data == context.scene.camera else []
        error = live[index] if index < len(live) else pin.error
        if pin.is_outlier or (pin.outlier_frames and pins.outlier_at(pin, context.scene.frame_current)):
            row.label(text=numbers.pixels(error), icon="UNLINKED")
        else:
            row.label(text=numbers.pixels(error))


_AXIS_ICONS = {"X": "EVENT_X", "Y": "EVENT_Y", "Z": "EVENT_Z", "EDGE": "EDGESEL"}


class TLTC_UL_lines(bpy.types.UIList):
    def draw_item(self, context, layout, data, line, icon, active_data, active_prop, index):
        row = layout.row(align=True)
        row.prop(line, "enabled", text="")
        shown = "EDGESEL" if line.kind == "EDGE" else _AXIS_ICONS.get(line.axis, "EMPTY_ARROWS")
        row.prop(line, "name", text="", emboss=False, icon=shown)
        if (line.kind == "EDGE" or line.axis == "EDGE") and line.object is None:
            row.label(text="missing", icon="ERROR")
        elif line.is_outlier:
            row.label(text=f"{line.error:.1f} px", icon="UNLINKED")
        elif line.error >= 0.0:
            row.label(text=f"{line.error:.2f} px")
        else:
            row.label(text="—")


def _draw_lines(layout, settings):
    """The camera's lines (issue 12): edges of the model on lines of the photo, and segments along
    world axes; add, remove, and the active one's settings."""
    layout.label(text="Lines", icon="IPO_LINEAR")
    row = layout.row()
    row.template_list("TLTC_UL_lines", "", settings, "lines", settings, "active_line_index", rows=3)
    col = row.column(align=True)
    col.operator("tltc.line_add_direction", icon="ADD", text="")
    col.operator("tltc.line_add_edge", icon="EDGESEL", text="")
    col.operator("tltc.line_remove", icon="REMOVE", text="")
    split = layout.split(factor=0.45, align=True)
    split.row(align=True).prop(settings, "line_axis", expand=True)
    split.operator("tltc.line_add_direction", text=f"Add {settings.line_axis} Line", icon="ADD").axis = (
        settings.line_axis)  # fmt: skip
    if settings.lines and settings.active_line_index < len(settings.lines):
        line = settings.lines[settings.active_line_index]
        box = layout.box()
        box.prop(line, "kind")
        if line.kind == "DIRECTION":
            box.prop(line, "axis")
        if line.kind == "EDGE" or line.axis == "EDGE":
            box.prop(line, "object")
            row = box.row(align=True)
            row.prop(line, "vertex_a")
            row.prop(line, "vertex_b")
        box.prop(line, "start")
        box.prop(line, "end")
        box.prop(line, "weight")


class TLTC_PT_camera(bpy.types.Panel):
    bl_label = "Through-the-Lens"
    bl_idname = "TLTC_PT_camera"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "TTL Camera"

    def draw(self, context):
        layout = self.layout
        cam = context.scene.camera
        _draw_match_photo(layout, context, cam)
        if cam is None or cam.type != "CAMERA":
            layout.label(text="No active camera", icon="ERROR")
            return
        settings = cam.tltc
        layout.label(text=cam.name, icon="CAMERA_DATA")
        row = layout.row(align=True)
        row.label(text="Pins", icon="PINNED")
        view = context.window_manager.tltc_view
        row.prop(view, "lock_view", text="Lock View", icon="LOCKED" if view.lock_view else "UNLOCKED", toggle=True)
        row = layout.row()
        row.template_list("TLTC_UL_pins", "", settings, "pins", settings, "active_pin_index", rows=4)
        col = row.column(align=True)
        col.operator("tltc.pin_add", icon="ADD", text="")
        col.operator("tltc.pin_remove", icon="REMOVE", text="")
        col.separator()
        col.operator("tltc.pin_clear", icon="X", text="")
        if not settings.pins and not settings.lines:
            _draw_text(layout, context, EMPTY_HINT, icon="INFO")
        if settings.pins and settings.active_pin_index < len(settings.pins):
            pin = settings.pins[settings.active_pin_index]
            box = layout.box()
            box.prop(pin, "object")
            if pin.object is not None and pins.missing(pin, context.scene):
                _draw_text(box, context, f"'{pin.object.name}' is missing: it is no longer in the scene (deleted?). "
                           "Set the pin's object, or remove the pin", icon="ERROR")  # fmt: skip
            box.prop(pin, "vertex")
            box.prop(pin, "target")
            box.prop(pin, "weight")
        _draw_lines(layout, settings)
        row = layout.row(align=True)
        row.operator("tltc.solve", icon="VIEW_CAMERA")
        row.operator("tltc.solve", icon="ORIENTATION_VIEW", text="From Nothing").initialize = True
        if shares_lens(context.scene, cam):
            layout.operator("tltc.solve", icon="LINKED", text="Solve Shared Lens").shared = True
        row = layout.row()
        row.enabled = settings.clip is not None
        row.operator("tltc.setup_compositing", icon="NODE_COMPOSITING")
        _draw_lens_export(layout, settings)
        if settings.last_rms >= 0.0:
            col = layout.column(align=True)
            start = " (from the pins alone)" if settings.last_start == "initialize" else ""
            its = settings.last_iterations
            col.label(text=f"Last solve: {numbers.pixels(settings.last_rms)} rms, {its} iteration{'s' * (its != 1)}"
                      f"{start}")  # fmt: skip
            if settings.last_sigma_lens >= 0.0:
                data = cam.data
                if data.type == "ORTHO":
                    col.label(text=f"Scale {data.ortho_scale:.3f} ± {numbers.plain(settings.last_sigma_lens)}")
                else:
                    col.label(text=f"Focal {data.lens:.1f} ± {numbers.plain(settings.last_sigma_lens)} mm")
                loc, rot = settings.last_sigma_location, settings.last_sigma_rotation
                obj = settings.tracked_object if settings.solve_for != "CAMERA" else None  # issue 21: its pose's
                what = "Location" if obj is None else f"'{obj.name}' location"
                col.label(text=f"{what} ± {_length(context.scene, loc)}, rotation ± {numbers.plain(rot)}°")
                clip = settings.clip
                if clip is not None and settings.last_sigma_distortion[0] >= 0.0:
                    values = list(plate.coefficients(clip).values())
                    shown = [f"k{k + 1} {numbers.plain(values[k], 3)} ± {numbers.plain(sd)}"
                             for k, sd in enumerate(settings.last_sigma_distortion) if sd >= 0.0 and k < len(values)]
                    col.label(text=", ".join(shown))
            if settings.use_focal_prior or settings.roll_prior:
                dev = settings.last_prior_deviation
                shown = ([f"focal {dev[0]:+.1f}σ"] if settings.use_focal_prior else []) + (
                    [f"roll {dev[1]:+.1f}σ"] if settings.roll_prior else [])
                col.label(text="From the priors: " + ", ".join(shown))
        _draw_warnings(layout, context, cam)
        if settings.last_message:  # the last report whole: the status bar shows only its first sentence
            box = layout.box()
            _draw_text(box, context, settings.last_message, icon="INFO")


def _draw_lens_export(layout, settings):
    """Issue 23: the Lens export row: STMaps, overscan, the undistorted plate (with a clip)."""
    col = layout.column(align=True)
    col.enabled = settings.clip is not None
    col.label(text="Lens Export", icon="OUTLINER_OB_IMAGE")
    row = col.row(align=True)
    row.operator("tltc.export_stmap", text="STMap Undistort", icon="EXPORT").direction = "UNDISTORT"
    row.operator("tltc.export_stmap", text="STMap Redistort", icon="EXPORT").direction = "REDISTORT"
    row = col.row(align=True)
    if settings.overscan > 0:
        w, h = settings.overscan_frame[:2]
        row.operator("tltc.setup_overscan", text=f"Overscan {settings.overscan} px ({w}x{h}): Clear",
                     icon="X").clear = True  # fmt: skip
    else:
        row.operator("tltc.setup_overscan", text="Set Up Overscan", icon="FULLSCREEN_ENTER")
    row.operator("tltc.export_undistorted", text="Undistorted Plate", icon="RENDER_ANIMATION")


def _draw_match_photo(layout, context, cam):
    """Match Photo (on the scene's camera, or a new one), and Make Active for a selected other camera."""
    row = layout.row(align=True)
    has_camera = cam is not None and cam.type == "CAMERA"
    if has_camera:
        row.operator("tltc.match_photo", icon="IMAGE_BACKGROUND")
    row.operator("tltc.match_photo", icon="ADD", text="New Camera" if has_camera else "Match Photo (New Camera)"
                 ).new_camera = True
    obj = context.active_object
    if obj is not None and obj.type == "CAMERA" and obj != cam:
        size = obj.tltc.photo_resolution
        tail = f" ({size[0]}×{size[1]})" if min(size) > 0 else ""
        op = layout.operator("tltc.make_active", icon="VIEW_CAMERA", text=f"Make '{obj.name}' Active{tail}")
        op.camera = obj.name


EMPTY_HINT = (
    "No pins yet. Look through the camera (Numpad 0), pick the Through-the-Lens tool in the toolbar and click "
    "vertices of the model to pin them; or select vertices (Edit Mode) or objects and press + beside the list"
)


def _length(scene, value) -> str:
    """A length in the scene's units, in plain decimals ('0.0012 m', or '1.2 mm' in metric)."""
    if not value >= 0.0:
        return "—"
    units = scene.unit_settings
    if units.system == "NONE":
        return numbers.plain(value)
    try:
        return bpy.utils.units.to_string(units.system, "LENGTH", value * units.scale_length, precision=2)
    except (AttributeError, TypeError, ValueError):
        return numbers.plain(value)


def _draw_text(layout, context, text, icon="NONE"):
    """A sentence wrapped to the panel's width, whole (never cut with an ellipsis)."""
    col = layout.column(align=True)
    col.scale_y = 0.8
    width = max(16, int(context.region.width / (7.5 * context.preferences.system.ui_scale)) - 8)
    for k, line in enumerate(_wrap(text, width)):
        col.label(text=line, icon=icon if k == 0 else ("BLANK1" if icon != "NONE" else "NONE"))


def _draw_warnings(layout, context, cam):
    """What the pins cannot determine (checked live, before solving) and the last solve's outliers."""
    if not cam.tltc.pins and not cam.tltc.lines:
        return  # the empty state has its hint above
    notes = actions.preview_warnings(context, cam)
    notes += [w.message for w in cam.tltc.warnings if w.code == "outliers"]
    notes += ["The held focal length is the likely cause of the outliers: " + w.message
              for w in cam.tltc.warnings if w.code == "held_lens"]  # fmt: skip
    notes += [w.message[:1].upper() + w.message[1:] for w in cam.tltc.warnings if w.code.endswith("_prior_disagrees")]
    notes += [w.message[:1].upper() + w.message[1:] for w in cam.tltc.warnings if w.code == "direction_sign_ambiguous"]
    if not notes:
        return
    box = layout.box()
    width = max(16, int(context.region.width / (7.5 * context.preferences.system.ui_scale)) - 8)
    for text in notes:
        col = box.column(align=True)
        col.scale_y = 0.8
        for k, line in enumerate(_wrap(text, width)):
            col.label(text=line, icon="ERROR" if k == 0 else "BLANK1")


def _wrap(text, width):
    lines, line = [], ""
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    return lines + ([line] if line else [])


class _SubPanel:
    """Shared by the sub-panels of the TTL Camera tab: shown when the scene has a camera."""

    bl_parent_id = "TLTC_PT_camera"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "TTL Camera"

    @classmethod
    def poll(cls, context):
        cam = context.scene.camera
        return cam is not None and cam.type == "CAMERA"


class TLTC_PT_solve_settings(_SubPanel, bpy.types.Panel):
    bl_label = "Solve"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.scene.camera.tltc
        layout.row().prop(settings, "solve_for", expand=True)
        if settings.solve_for != "CAMERA":  # issue 21: the object the pins on it move
            layout.prop(settings, "tracked_object")
        headings = {"focal": "Focal Length", "location": "Location", "rotation": "Rotation", "shift": "Lens Shift"}
        for what, heading in headings.items():
            row = layout.row(align=True, heading=heading)
            row.prop(settings, f"solve_{what}", text="")
            sub = row.row(align=True)
            sub.active = getattr(settings, f"solve_{what}")
            sub.prop(settings, f"stiffness_{what}", text="Stiffness")
        row = layout.row(align=True, heading="Robust")
        row.prop(settings, "robust", text="")
        sub = row.row(align=True)
        sub.active = settings.robust
        sub.prop(settings, "outlier_threshold", text="")
        _draw_priors(layout, settings)
        _draw_lens(layout, settings)


def _draw_priors(layout, settings):
    """What the artist knows of the camera, softly: a focal length and a level horizon."""
    layout.separator()
    row = layout.row(align=True, heading="Focal Prior")
    row.prop(settings, "use_focal_prior", text="")
    col = layout.column(align=True)  # a whole row each: "50 mm" and "2 mm" are never cut to "50 m"
    col.active = settings.use_focal_prior
    col.prop(settings, "focal_prior", text="Focal")
    col.prop(settings, "focal_prior_sigma", text="σ")
    row = layout.row(align=True, heading="Level Horizon")
    row.prop(settings, "roll_prior", text="")
    sub = row.row(align=True)
    sub.active = settings.roll_prior
    sub.prop(settings, "roll_prior_sigma", text="σ°")


def _draw_lens(layout, settings):
    """The clip the pins are on, what of its lens is solved, and its lens as it is (read-only: it is
    edited in the Movie Clip Editor, or solved here)."""
    layout.separator()
    layout.prop(settings, "clip")
    clip = settings.clip
    row = layout.row()
    row.active = clip is not None
    row.prop(settings, "solve_distortion")
    if clip is None:
        return
    tc = clip.tracking.camera
    col = layout.column(align=True)
    col.enabled = False  # shown, not edited here
    col.prop(tc, "distortion_model", text="Model")
    for name in plate.coefficient_names(tc.distortion_model):
        col.prop(tc, name)


class TLTC_PT_animation(_SubPanel, bpy.types.Panel):
    bl_label = "Animation"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        scene = context.scene
        settings = scene.camera.tltc
        layout.prop(settings, "animation_targets", expand=True)
        joint = _draw_lens_mode(layout, scene.camera, context)
        op = layout.operator("tltc.solve_animation", icon="RENDER_ANIMATION")
        op.frame_start, op.frame_end = scene.frame_start, scene.frame_end
        stop = "keys nothing" if joint else "keeps the frames solved"
        _draw_text(layout, context, f"Frames {scene.frame_start}-{scene.frame_end}. Esc stops the run and {stop}")
        _draw_motion(layout, settings)
        if not settings.pins or settings.active_pin_index >= len(settings.pins):
            return
        pin = settings.pins[settings.active_pin_index]
        box = layout.box()
        box.label(text=pin.name, icon="PINNED")
        if pin.outlier_frames:
            box.label(text=f"Left out on {pin.outlier_frames} frames: {pin.outlier_frame_list}", icon="UNLINKED")
        clip = plate.tracks_clip(scene, scene.camera)
        if clip is not None:
            box.prop_search(pin, "track", clip.tracking, "tracks", icon="TRACKER")
        else:
            row = box.row()
            row.prop(pin, "track", icon="TRACKER")
            if pin.track:
                row.label(text="no clip", icon="ERROR")
        box.prop(pin, "use_interval")
        col = box.column(align=True)
        col.active = pin.use_interval
        row = col.row(align=True)
        row.prop(pin, "interval_start")
        row.prop(pin, "interval_end")
        col.prop(pin, "ramp")


def auto_lens(cam) -> str:
    """What AUTO is for the pins a run would take (pins.taking_part: enabled, or with Enabled
    animated), by the run's rule (modes.resolve): FIXED or PER_FRAME."""
    settings = cam.tltc
    tracked = pins.follows_tracks(settings.pins, pins.taking_part(settings))
    return modes.resolve(AUTO, tracked=tracked, orthographic=cam.data.type == "ORTHO")


def _draw_lens_mode(layout, cam, context=None) -> bool:
    """The run's lens (Auto says what it resolves to by the run's own rule, and what the last run
    chose and why: the panel never fits) and its smoothing; True for a joint run."""
    settings = cam.tltc
    mode = settings.lens_mode
    if mode == AUTO:  # the run's rule, cached: it reads every pin's track
        mode = actions.panel_cached(context or bpy.context, cam, "auto_lens", lambda: auto_lens(cam))
    col = layout.column()
    col.use_property_split = True
    col.use_property_decorate = False
    col.prop(settings, "lens_mode")
    if settings.lens_mode == AUTO:
        if mode == FIXED:
            col.label(text="Fixed or Zoom: pins follow tracks, the run tests for a zoom")
        elif cam.data.type == "ORTHO":
            col.label(text="Per Frame: the camera is orthographic")
        else:
            col.label(text="Per Frame: no pin follows a track")
        if settings.auto_lens:
            text = f"Last run: {LENS_NAMES.get(settings.auto_lens, settings.auto_lens)}, {settings.auto_lens_reason}"
            for k, line in enumerate(_wrap(text, 48)):
                col.label(text=line, icon="INFO" if k == 0 else "BLANK1")
    sub = col.column(align=True)
    sub.use_property_split = False  # full width: "Focal Smoothing" is never cut
    sub.active = mode in JOINT
    sub.prop(settings, "smoothing")
    row = sub.row(align=True)
    row.active = mode == ZOOM or settings.lens_mode == AUTO and mode == FIXED  # Auto may take a zoom
    row.prop(settings, "focal_smoothing")
    return mode in JOINT


def _draw_motion(layout, settings) -> None:
    """The tracked object, and Convert Motion between it and the camera."""
    col = layout.column(align=True)
    col.prop(settings, "tracked_object")
    row = col.row(align=True)
    row.enabled = settings.tracked_object is not None
    row.operator("tltc.convert_motion", text="Motion to Object", icon="OBJECT_DATA").to = "OBJECT"
    row.operator("tltc.convert_motion", text="Motion to Camera", icon="VIEW_CAMERA").to = "CAMERA"


def shares_lens(scene, cam) -> bool:
    """Do other camera objects of the scene use this camera's data (photos of one set)?"""
    return cam.data.users > 1 and any(o.type == "CAMERA" and o.data == cam.data and o != cam for o in scene.objects)


class TLTC_PT_photos(_SubPanel, bpy.types.Panel):
    """The scene's matched cameras: Make Active switches the scene's camera and its photo's resolution."""

    bl_label = "Photos"

    @classmethod
    def poll(cls, context):
        return any(o.type == "CAMERA" and min(o.tltc.photo_resolution) > 0 for o in context.scene.objects)

    def draw(self, context):
        layout = self.layout
        scene = context.scene
        for obj in scene.objects:
            if obj.type != "CAMERA" or min(obj.tltc.photo_resolution) <= 0:
                continue
            w, h = obj.tltc.photo_resolution
            row = layout.row(align=True)
            active = obj == scene.camera
            clip = obj.tltc.clip
            row.label(text=f"{obj.name}: {clip.name if clip else '(no clip)'} {w}×{h}",
                      icon="CHECKMARK" if active else "CAMERA_DATA")
            sub = row.row(align=True)
            sub.enabled = not active
            sub.operator("tltc.make_active", text="Make Active").camera = obj.name


classes = (TLTC_UL_pins, TLTC_UL_lines, TLTC_PT_camera, TLTC_PT_solve_settings, TLTC_PT_animation, TLTC_PT_photos)
