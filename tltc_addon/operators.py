"""Operators: each runs an action and turns its outcome into a report."""

import time

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty

from . import (
    actions,
    animation,
    compositing,
    line_actions,
    match_photo,
    modes,
    motion,
    reports,
    runs,
    solves,
    undo,
    versions,
)
from .lens_export import classes as lens_export_classes
from .refusals import Refusal


def _has_camera(context):
    cam = context.scene.camera if context.scene else None
    return cam is not None and cam.type == "CAMERA"


def _poll_camera(cls, context):
    if not _has_camera(context):
        cls.poll_message_set("The scene needs an active camera")
        return False
    return True


def _poll_pins(cls, context):
    if not _has_camera(context) or not context.scene.camera.tltc.pins:
        cls.poll_message_set("The active camera has no pins")
        return False
    return True


def _report(op, outcome):
    reports.report(op, outcome.level, outcome.message)
    return {"FINISHED"} if outcome.ok else {"CANCELLED"}


@undo.holds_scene
class TLTC_OT_pin_add(bpy.types.Operator):
    """Pin the selected vertices (Edit Mode) or objects (Object Mode) where they appear in the active camera"""

    bl_idname = "tltc.pin_add"
    bl_label = "Add Pins"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _poll_camera(cls, context)

    def execute(self, context):
        return _report(self, actions.add_pins(context))


@undo.holds_scene
class TLTC_OT_pin_remove(bpy.types.Operator):
    """Remove the active pin of the active camera"""

    bl_idname = "tltc.pin_remove"
    bl_label = "Remove Pin"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _poll_pins(cls, context)

    def execute(self, context):
        settings = context.scene.camera.tltc
        i = min(settings.active_pin_index, len(settings.pins) - 1)
        name = settings.pins[i].name
        settings.pins.remove(i)
        settings.active_pin_index = max(0, min(i, len(settings.pins) - 1))
        self.report({"INFO"}, f"Removed pin '{name}'")
        return {"FINISHED"}


@undo.holds_scene
class TLTC_OT_pin_clear(bpy.types.Operator):
    """Remove every pin of the active camera"""

    bl_idname = "tltc.pin_clear"
    bl_label = "Clear Pins"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _poll_pins(cls, context)

    def invoke(self, context, event):
        n = len(context.scene.camera.tltc.pins)
        return context.window_manager.invoke_confirm(
            self, event, title="Clear Pins", message=f"Remove all {n} pins of '{context.scene.camera.name}'?",
            confirm_text=f"Remove {n} Pins", icon="WARNING",
        )  # fmt: skip

    def execute(self, context):
        settings = context.scene.camera.tltc
        n = len(settings.pins)
        settings.pins.clear()
        settings.active_pin_index = 0
        self.report({"INFO"}, f"Removed {n} pins")
        return {"FINISHED"}


@undo.holds_scene
class TLTC_OT_solve(bpy.types.Operator):
    """Solve the active camera's focal length, location and rotation so its pins land on their targets"""

    bl_idname = "tltc.solve"
    bl_label = "Solve Camera"
    bl_options = {"REGISTER", "UNDO"}

    keyframe: BoolProperty(
        name="Keyframe",
        description="Key lens, location and rotation at the current frame (default: the scene's auto-keying)",
        options={"SKIP_SAVE"},
    )
    initialize: BoolProperty(
        name="From Nothing",
        description="Start from the pins alone instead of the camera as it is (needs 6 pins, or 4 on one plane)",
        default=False,
        options={"SKIP_SAVE"},
    )
    shared: BoolProperty(
        name="Shared Lens",
        description="Solve every camera that uses this camera's data (photos of one set) as one problem: one "
        "focal length (and distortion) for all, each with its own pins and pose",
        default=False,
        options={"SKIP_SAVE"},
    )

    @classmethod
    def poll(cls, context):
        return _poll_camera(cls, context)

    def execute(self, context):
        if self.properties.is_property_set("keyframe"):
            keyframe = self.keyframe
        else:
            keyframe = context.scene.tool_settings.use_keyframe_insert_auto
        return _report(self, solves.solve(context, keyframe=keyframe, initialize=self.initialize, shared=self.shared))


@undo.holds_scene
class TLTC_OT_solve_animation(bpy.types.Operator):
    """Solve and key the active camera on every frame of a range so its pins land on their targets \
(keyed targets, interpolated targets or movie clip tracks), with one lens for the whole shot or per frame \
(the camera's Lens). Esc stops: per frame it keeps the frames solved, with one lens it keys nothing"""

    bl_idname = "tltc.solve_animation"
    bl_label = "Solve Animation"
    bl_options = {"REGISTER", "UNDO"}

    frame_start: IntProperty(
        name="Start", description="First frame to solve (default: the scene's start)", options={"SKIP_SAVE"}
    )
    frame_end: IntProperty(
        name="End", description="Last frame to solve (default: the scene's end)", options={"SKIP_SAVE"}
    )
    mode: EnumProperty(
        name="Targets",
        items=modes.TARGET_ITEMS,
        description="Where the targets come from (default: the camera's Targets setting); pins with a track follow it",
        options={"SKIP_SAVE"},
    )

    _STEP_SECONDS = 0.05  # solving between two events, so the window stays responsive

    @classmethod
    def poll(cls, context):
        return _poll_camera(cls, context)

    def _arguments(self, context) -> dict:
        """The run's range and target mode: what was set, else the scene's range and the camera's
        Targets setting (read, never written back into the operator's properties)."""
        scene = context.scene
        props = self.properties
        return dict(
            frame_start=self.frame_start if props.is_property_set("frame_start") else scene.frame_start,
            frame_end=self.frame_end if props.is_property_set("frame_end") else scene.frame_end,
            mode=self.mode if props.is_property_set("mode") else scene.camera.tltc.animation_targets,
        )

    def execute(self, context):
        wm = context.window_manager
        background = bpy.app.background
        arguments = self._arguments(context)
        n = max(1, arguments["frame_end"] - arguments["frame_start"] + 1)
        if not background:
            wm.progress_begin(0, n)

        def progress(run):
            if background:
                if run.index % animation.PROGRESS_EVERY == 0 or run.done:
                    print(run.progress_line(), flush=True)
            else:
                wm.progress_update(run.index)

        try:
            outcome = runs.solve_animation(context, progress=progress, **arguments)
        finally:
            if not background:
                wm.progress_end()
        return _report(self, outcome)

    def invoke(self, context, event):
        try:
            self._run = runs.prepare(context, **self._arguments(context))
        except Refusal as e:
            return _report(self, actions.not_done(context.scene, actions.Outcome.refused(e)))
        wm = context.window_manager
        wm.progress_begin(0, len(self._run.frames))
        self._status(context)
        self._timer = wm.event_timer_add(0.001, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            return self._end(context, stopped=True)
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}  # the scene must not change under the run
        run = self._run
        deadline = time.perf_counter() + self._STEP_SECONDS
        try:
            while run.step(context) and time.perf_counter() < deadline:
                pass
        except Exception:
            self._stop_events(context)  # a bug, not bad input: leave the window as it was, then raise
            raise
        context.window_manager.progress_update(run.index)
        self._status(context)
        if run.done:
            return self._end(context, stopped=False)
        return {"RUNNING_MODAL"}

    def _status(self, context):
        """The run's progress in the status bar: frames done, and what Esc does."""
        run = self._run
        n = len(run.frames)
        frame = int(run.frames[min(run.index, n) - 1]) if run.index else int(run.frames[0])
        joint = getattr(run, "lens_mode", None) in modes.JOINT
        stop = "keys nothing (one lens for the shot)" if joint else "keeps the frames solved"
        context.workspace.status_text_set(
            f"Solve Animation: {run.index} of {n} frames done (frame {frame})   Esc to stop: {stop}"
        )

    def _stop_events(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)

    def _end(self, context, *, stopped):
        self._stop_events(context)
        outcome = self._run.finish(stopped=stopped)
        self._run = None
        return _report(self, outcome)

    def cancel(self, context):
        # Blender ended the operator (file load, window closed): keep what was solved, as Esc does.
        if getattr(self, "_run", None) is not None:
            self._end(context, stopped=True)


@undo.holds_scene
class TLTC_OT_match_photo(bpy.types.Operator):
    """Load a photo as the active camera's clip and background, and set the render size, lens and sensor from it"""

    bl_idname = "tltc.match_photo"
    bl_label = "Match Photo"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="Photo", subtype="FILE_PATH", options={"SKIP_SAVE"})
    new_camera: BoolProperty(
        name="New Camera", description="Match the photo to a new camera (made the scene's camera)", default=False,
        options={"SKIP_SAVE"},
    )
    filter_image: BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})
    filter_folder: BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})

    @classmethod
    def description(cls, context, properties):
        if properties.new_camera:
            return ("Add a camera where the viewport looks from, make it the scene's camera and match a photo to "
                    "it: the photo becomes its clip and background, and sets the render size, lens and sensor")
        return cls.__doc__

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        return _report(self, match_photo.match(context, self.filepath, new_camera=self.new_camera))


@undo.holds_scene
class TLTC_OT_make_active(bpy.types.Operator):
    """Make this camera the scene's camera and set the render resolution to its matched photo's"""

    bl_idname = "tltc.make_active"
    bl_label = "Make Active"
    bl_options = {"REGISTER", "UNDO"}

    camera: StringProperty(name="Camera", description="The camera object (default: the active object)")

    def execute(self, context):
        name = self.camera
        cam = bpy.data.objects.get(name) if name else context.active_object
        return _report(self, match_photo.make_active(context, cam, name))


@undo.holds_scene
class TLTC_OT_setup_compositing(bpy.types.Operator):
    """Composite the render over the camera's clip, through the clip's lens, so the two line up"""

    bl_idname = "tltc.setup_compositing"
    bl_label = "Composite Over the Plate"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _poll_camera(cls, context)

    def execute(self, context):
        scene = context.scene
        clip = scene.camera.tltc.clip
        if clip is None:
            self.report({"ERROR"}, f"Camera '{scene.camera.name}' has no clip: set the photo or footage its pins "
                        "are on (Clip in the Through-the-Lens panel) first")  # fmt: skip
            return {"CANCELLED"}
        if clip.size[0] <= 0 or clip.size[1] <= 0:
            self.report({"ERROR"}, f"Clip '{clip.name}' has no image to composite over")
            return {"CANCELLED"}
        try:
            done = compositing.build(scene, clip)
        except Refusal as e:  # issue 23: an overscan that no longer fits the lens or the render
            self.report({"ERROR"}, e.message)
            return {"CANCELLED"}
        w, h = compositing.frame_size(scene)
        message = f"Compositor: the render through the lens of '{clip.name}', over it"
        level = "INFO"
        if done.shift is None:
            level, message = "WARNING", message + "; Movie Distortion's pixel shift could not be measured (the " \
                "principal point is too near the frame's edge), not taken back"  # fmt: skip
        elif any(done.shift):
            dx, dy = done.shift
            message += f"; Movie Distortion's shift of {dx:g}, {dy:g} px taken back (Translate node)"
        if done.turned_off:
            names = ", ".join(f"'{n}'" for n in done.turned_off)
            message += f"; your compositor effect{'s' * (len(done.turned_off) > 1)} {names} turned off for render " \
                "(kept: turn back on in the compositor's effects)"  # fmt: skip
        if done.compositing_on:
            message += "; Output > Post Processing > Compositing turned on"
        if done.kept:
            message += f"; your compositor '{done.kept}' is kept in the file (fake user)"
        elif done.beside:
            message += "; your own compositor nodes are kept beside ours, the Composite node now takes ours"
        aspect = clip.tracking.camera.pixel_aspect
        overscan = scene.camera.tltc.overscan > 0  # issue 23: through Map UV and the STMap, at the overscan size
        if overscan:
            message += f"; the overscan render redistorted through the STMap (Map UV), the plate's {clip.size[0]}x" \
                f"{clip.size[1]} centred in the render's {w}x{h}"  # fmt: skip
        elif not versions.DISTORTION_NODE_PIXEL_ASPECT and abs(aspect - 1.0) > 1e-6:
            level = "WARNING"
            message += (f"; Blender {bpy.app.version_string}'s Movie Distortion does not follow a pixel aspect of "
                        f"{aspect:g} (1-2 px off)")  # fmt: skip
        if not overscan and abs(w * clip.size[1] - h * clip.size[0]) > max(w, h) * 0.5:
            level = "WARNING"
            message += f"; the render ({w}x{h}) is not the clip's shape ({clip.size[0]}x{clip.size[1]})"
        reports.report(self, level, message)
        return {"FINISHED"}


@undo.holds_scene
class TLTC_OT_line_add_edge(bpy.types.Operator):
    """Add an edge line for each selected edge (Edit Mode): the edge should lie on a line of the photo"""

    bl_idname = "tltc.line_add_edge"
    bl_label = "Add Edge Lines"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _poll_camera(cls, context)

    def execute(self, context):
        return _report(self, line_actions.add_edge_lines(context))


@undo.holds_scene
class TLTC_OT_line_add_direction(bpy.types.Operator):
    """Add a direction line: a segment of the photo that runs along a world axis (no model needed)"""

    bl_idname = "tltc.line_add_direction"
    bl_label = "Add Direction Line"
    bl_options = {"REGISTER", "UNDO"}

    axis: EnumProperty(
        name="Axis", items=(("X", "X", "The world's X axis"), ("Y", "Y", "The world's Y axis"),
                            ("Z", "Z", "The world's Z axis (up)")),
        description="The world axis the segment runs along (default: the camera's Direction setting)",
        options={"SKIP_SAVE"},
    )  # fmt: skip

    @classmethod
    def poll(cls, context):
        return _poll_camera(cls, context)

    def execute(self, context):
        axis = self.axis if self.properties.is_property_set("axis") else None
        return _report(self, line_actions.add_direction_line(context, axis))


@undo.holds_scene
class TLTC_OT_line_remove(bpy.types.Operator):
    """Remove the active line of the active camera"""

    bl_idname = "tltc.line_remove"
    bl_label = "Remove Line"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not _has_camera(context) or not context.scene.camera.tltc.lines:
            cls.poll_message_set("The active camera has no lines")
            return False
        return True

    def execute(self, context):
        return _report(self, line_actions.remove_line(context))


def draw_view_menu(self, context):
    """The add-on's operators in the 3D viewport's View > Cameras menu, so menu search (F3) finds them."""
    layout = self.layout
    layout.separator()
    layout.operator("tltc.match_photo", icon="IMAGE_BACKGROUND")
    layout.operator("tltc.solve", icon="VIEW_CAMERA")
    layout.operator("tltc.solve_animation", icon="RENDER_ANIMATION")
    layout.operator("tltc.setup_compositing", icon="NODE_COMPOSITING")
    layout.operator("tltc.lock_view", icon="LOCKED")


def register():
    bpy.types.VIEW3D_MT_view_cameras.append(draw_view_menu)


def unregister():
    bpy.types.VIEW3D_MT_view_cameras.remove(draw_view_menu)


@undo.holds_scene
class TLTC_OT_convert_motion(bpy.types.Operator):
    """Hand the camera's motion over a range to its Tracked Object (the camera holds its pose on the current \
frame), or the object's to the camera: through the lens nothing changes"""

    bl_idname = "tltc.convert_motion"
    bl_label = "Convert Motion"
    bl_options = {"REGISTER", "UNDO"}

    to: EnumProperty(name="To", items=motion.TO_ITEMS, default=motion.OBJECT)
    frame_start: IntProperty(
        name="Start", description="First frame to convert (default: the scene's start)", options={"SKIP_SAVE"}
    )
    frame_end: IntProperty(name="End", description="Last frame to convert (default: the scene's end)",
                           options={"SKIP_SAVE"})  # fmt: skip

    @classmethod
    def poll(cls, context):
        return _poll_camera(cls, context)

    def execute(self, context):
        scene, props = context.scene, self.properties
        outcome = motion.convert(
            context,
            to=self.to,
            frame_start=self.frame_start if props.is_property_set("frame_start") else scene.frame_start,
            frame_end=self.frame_end if props.is_property_set("frame_end") else scene.frame_end,
        )
        return _report(self, outcome)


classes = (
    TLTC_OT_pin_add,
    TLTC_OT_pin_remove,
    TLTC_OT_pin_clear,
    TLTC_OT_solve,
    TLTC_OT_solve_animation,
    TLTC_OT_convert_motion,
    TLTC_OT_match_photo,
    TLTC_OT_make_active,
    TLTC_OT_setup_compositing,
    TLTC_OT_line_add_edge,
    TLTC_OT_line_add_direction,
    TLTC_OT_line_remove,
) + lens_export_classes  # issue 23: the lens export's operators
