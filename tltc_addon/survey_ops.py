"""The operators of unknown points (issue 22; tltc_addon.survey): Triangulate and Solve Set, each
one undo step; they translate survey's outcomes into reports."""

import bpy
from bpy.props import EnumProperty, IntProperty

from . import numbers, reports, survey

MAX_LISTED = 20  # points the panel lists
_CAMERAS = [("ALL", "All", "Every camera with pins"), ("SELECTED", "Selected", "The selected cameras with pins")]


def _run(op, context, solve, **options):
    if context.mode != "OBJECT":
        op.report({"ERROR"}, "Leave Edit Mode first: unknown points are written in Object Mode")
        return {"CANCELLED"}
    outcome = solve(context, op.cameras, **options)
    reports.report(op, outcome.level, outcome.message)
    return {"FINISHED"} if outcome.ok else {"CANCELLED"}


class TLTC_OT_triangulate(bpy.types.Operator):
    """Place the unknown points (objects with Solve Position) from the cameras that pin them, the cameras held"""

    bl_idname = "tltc.triangulate"
    bl_label = "Triangulate"
    bl_options = {"REGISTER", "UNDO"}

    cameras: EnumProperty(name="Cameras", items=_CAMERAS, default="ALL")
    frame_start: IntProperty(name="Start", options={"SKIP_SAVE"}, description="With End: place the points from "
                             "the cameras over these frames of the shot (their solved paths, the pins' tracks)")
    frame_end: IntProperty(name="End", description="The last frame of the range (with Start)", options={"SKIP_SAVE"})

    def execute(self, context):
        ranged = self.properties.is_property_set("frame_start") or self.properties.is_property_set("frame_end")
        frames = {}
        if ranged:
            scene = context.scene
            frames = dict(frame_start=self.frame_start if self.properties.is_property_set("frame_start") else
                          scene.frame_start, frame_end=self.frame_end if self.properties.is_property_set("frame_end")
                          else scene.frame_end)  # fmt: skip
        return _run(self, context, survey.triangulate, **frames)


class TLTC_OT_solve_set(bpy.types.Operator):
    """Solve the cameras with pins and the unknown points they see as one problem (the known pins fix the frame)"""

    bl_idname = "tltc.solve_set"
    bl_label = "Solve Set"
    bl_options = {"REGISTER", "UNDO"}

    cameras: EnumProperty(name="Cameras", items=_CAMERAS, default="ALL")

    def execute(self, context):
        return _run(self, context, survey.solve_set)


class TLTC_PT_unknown_points(bpy.types.Panel):
    """The active object's Solve Position, its placed points with their sigma and rms, and the two solves."""

    bl_label = "Unknown Points"
    bl_idname = "TLTC_PT_unknown_points"
    bl_parent_id = "TLTC_PT_camera"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "TTL Camera"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        if obj is not None and obj.type != "CAMERA":
            layout.prop(obj.tltc, "solve_position", text=f"Solve Position of '{obj.name}'")
        unknown = [o for o in context.scene.objects if o.type != "CAMERA" and o.tltc.solve_position]
        shown = 0
        for o in unknown:
            col = layout.column(align=True)
            col.label(text=o.name, icon="EMPTY_DATA" if o.type == "EMPTY" else "MESH_DATA")
            if not o.tltc.solved_points:
                col.label(text="not placed yet", icon="BLANK1")
            for item in o.tltc.solved_points:
                if shown == MAX_LISTED:
                    break
                what = "origin" if item.vertex < 0 else f"vertex {item.vertex}"
                col.label(text=f"{what}: sigma {numbers.plain(item.sigma)}, rms {numbers.pixels(item.rms)}",
                          icon="BLANK1")  # fmt: skip
                shown += 1
        more = sum(len(o.tltc.solved_points) for o in unknown) - shown
        if more > 0:
            layout.label(text=f"... and {more} more")
        row = layout.row(align=True)
        row.operator("tltc.triangulate")
        row.operator("tltc.solve_set")


classes = (TLTC_OT_triangulate, TLTC_OT_solve_set, TLTC_PT_unknown_points)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
