"""Data the extension keeps on camera objects: `cam.tltc.pins` and the solve settings."""

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    IntVectorProperty,
    PointerProperty,
    StringProperty,
)

from .changes import setting_changed as _changed
from .changes import toggle
from .modes import LENS_MODE_ITEMS, SOLVE_FOR_ITEMS, TARGET_ITEMS


class TLTC_Pin(bpy.types.PropertyGroup):
    """A scene point and where it should appear in the camera's view."""

    # `name` comes with PropertyGroup.
    object: PointerProperty(
        type=bpy.types.Object, name="Object", description="The object holding the pinned point", update=_changed
    )
    vertex: IntProperty(
        name="Vertex",
        default=-1,
        min=-1,
        description="Index of the pinned vertex in the object's mesh; -1 pins the object's origin",
        update=_changed,
    )
    target: FloatVectorProperty(
        name="Target",
        size=2,
        default=(0.5, 0.5),
        subtype="XYZ",
        description="Where the point should appear: camera frame coordinates, (0, 0) bottom-left to (1, 1) top-right",
        update=_changed,
    )
    weight: FloatProperty(
        name="Weight",
        default=1.0,
        min=0.0,
        soft_max=10.0,
        description="How much this pin counts in the solve (0: not at all)",
        update=_changed,
    )
    enabled: BoolProperty(name="Enabled", default=True, description="Use this pin when solving", update=_changed)
    error: FloatProperty(
        name="Error",
        default=-1.0,
        description="Distance in pixels between the pin's projection and its target after the last solve (-1: unknown)",
    )
    is_outlier: BoolProperty(
        name="Outlier",
        default=False,
        description="The last robust solve found this pin far off the camera the other pins agree on, and left it out",
    )
    outlier_frames: IntProperty(
        name="Outlier Frames",
        default=0,
        min=0,
        description="On how many frames the last robust animation run (Fixed or Zoom lens) found this pin far off "
        "the camera the other pins agree on, and left it out there",
    )
    outlier_frame_list: StringProperty(
        name="Outlier Frame List",
        default="",
        description="The frames of Outlier Frames, as ranges ('12-16, 40')",
    )
    track: StringProperty(
        name="Track",
        default="",
        description="A track of the camera's Clip (or, without one, of the scene's active movie clip): when "
        "animating, its marker at each frame is the target "
        "(a frame without an enabled marker leaves the pin out)",
        update=_changed,
    )
    use_interval: BoolProperty(
        name="Active Interval",
        default=False,
        description="When animating, the pin counts only between Start and End, fading in and out over Ramp frames",
    )
    interval_start: IntProperty(
        name="Start", default=1, description="First frame of the pin's active interval (its weight is 0 there)"
    )
    interval_end: IntProperty(
        name="End", default=250, description="Last frame of the pin's active interval (its weight is 0 there)"
    )
    ramp: FloatProperty(
        name="Ramp",
        default=5.0,
        min=0.0,
        soft_max=100.0,
        description="Frames over which the pin's weight rises from 0 after Start and falls to 0 before End "
        "(0: switch it on and off at once)",
    )


LINE_KINDS = (
    ("EDGE", "Edge", "An edge of the model (two vertices of a mesh) and a line of the photo it lies on"),
    ("DIRECTION", "Direction", "A segment of the photo along a world direction (no model needed)"),
)
LINE_AXES = (
    ("X", "X", "The world's X axis"),
    ("Y", "Y", "The world's Y axis"),
    ("Z", "Z", "The world's Z axis (up)"),
    ("EDGE", "Edge", "The direction of an edge of a mesh (Object, Vertex A to Vertex B)"),
)


class TLTC_Line(bpy.types.PropertyGroup):
    """A line as a pin (issue 12): an edge of the model on a line of the photo, or a segment of the
    photo along a world direction. Direction items with the same axis form one direction."""

    # `name` comes with PropertyGroup.
    kind: EnumProperty(
        name="Kind", items=LINE_KINDS, default="DIRECTION",
        description="What the line is: an edge of the model on a line of the photo, or a segment of the photo "
        "along a world direction (no model needed)", update=_changed,
    )  # fmt: skip
    axis: EnumProperty(
        name="Axis", items=LINE_AXES, default="X", description="The world direction the segment runs along",
        update=_changed,
    )  # fmt: skip
    object: PointerProperty(
        type=bpy.types.Object, name="Object", description="The mesh holding the edge", update=_changed
    )
    vertex_a: IntProperty(
        name="Vertex A", default=0, min=-1, description="One end of the edge (index in the mesh; -1: the origin)",
        update=_changed,
    )  # fmt: skip
    vertex_b: IntProperty(
        name="Vertex B", default=1, min=-1, description="The other end of the edge (index in the mesh; -1: the origin)",
        update=_changed,
    )  # fmt: skip
    start: FloatVectorProperty(
        name="Start", size=2, default=(0.4, 0.5), subtype="XYZ",
        description="One point of the line in the photo: camera frame coordinates, (0, 0) bottom-left to (1, 1) "
        "top-right", update=_changed,
    )  # fmt: skip
    end: FloatVectorProperty(
        name="End", size=2, default=(0.6, 0.5), subtype="XYZ",
        description="Another point of the line in the photo (camera frame coordinates)", update=_changed,
    )  # fmt: skip
    weight: FloatProperty(
        name="Weight", default=1.0, min=0.0, soft_max=10.0, description="How much this line counts in the solve",
        update=_changed,
    )  # fmt: skip
    enabled: BoolProperty(name="Enabled", default=True, description="Use this line when solving", update=_changed)
    error: FloatProperty(
        name="Error", default=-1.0,
        description="Distance in pixels of the line's two residuals (each end from its line) after the last solve "
        "(-1: unknown)",
    )  # fmt: skip
    is_outlier: BoolProperty(
        name="Outlier", default=False, description="The last robust solve found this line far off and left it out"
    )


class TLTC_Warning(bpy.types.PropertyGroup):
    """A warning of the last solve: a stable code and a sentence for the artist."""

    code: StringProperty(name="Code")
    message: StringProperty(name="Message")


def _stiffness(label, what):
    """A column weight of Sec. 5.2 for one solved parameter."""
    return FloatProperty(
        name=f"{label} Stiffness",
        default=1.0,
        min=1e-3,
        soft_max=100.0,
        description=f"Higher: the {what} changes less when pins do not fix the camera",
    )


class TLTC_SolvedPoint(bpy.types.PropertyGroup):
    """An unknown point placed by Triangulate or Solve Set (issue 22; tltc_addon.survey)."""

    vertex: IntProperty(name="Vertex", default=-1, description="The mesh vertex placed (-1: the object's origin)")
    sigma: FloatProperty(name="Sigma", default=0.0, min=0.0, description="Its uncertainty in scene units (the "
                         "largest standard deviation, from the joint covariance)")  # fmt: skip
    rms: FloatProperty(name="RMS", default=0.0, min=0.0, description="Its pins' rms error in pixels")


class TLTC_CameraSettings(bpy.types.PropertyGroup):
    """Per-camera pins and what a solve may change."""

    pins: CollectionProperty(type=TLTC_Pin, name="Pins")
    lines: CollectionProperty(type=TLTC_Line, name="Lines")
    active_line_index: IntProperty(name="Active Line", default=0, min=0)
    line_axis: EnumProperty(
        name="Direction", items=LINE_AXES[:3], default="X",
        description="The axis a new direction line runs along (Add Direction Line, Ctrl-drag with the tool)",
    )  # fmt: skip
    clip: PointerProperty(
        type=bpy.types.MovieClip,
        name="Clip",
        description="The photo or footage this camera's pins are placed on: its lens distortion is part of the "
        "camera, pin targets are positions in it as it is (distorted), and pins' tracks are its tracks",
        update=_changed,
    )
    solve_for: EnumProperty(
        name="Solve For",
        items=SOLVE_FOR_ITEMS,
        default="CAMERA",
        description="What the pins move: the camera, or the Tracked Object seen by the camera held where it is",
        update=_changed,
    )
    tracked_object: PointerProperty(
        type=bpy.types.Object,
        name="Tracked Object",
        description="The moving object this camera sees (a head, a car, a prop): with Solve For Object its pins solve "
        "its pose; Convert Motion hands the camera's motion to it, or its motion to the camera",
        poll=lambda _settings, obj: obj.type != "CAMERA",
        update=_changed,
    )
    photo_resolution: IntVectorProperty(
        name="Photo Size",
        size=2,
        default=(0, 0),
        min=0,
        description="The matched photo's upright size in pixels: making this camera the scene's camera sets the "
        "render resolution to it (0: no photo matched)",
    )
    photo_pixel_aspect: FloatVectorProperty(
        name="Photo Pixel Aspect",
        size=2,
        default=(1.0, 1.0),
        min=1.0,
        description="The matched photo's pixel aspect, set with its resolution",
    )
    photo_filepath: StringProperty(
        name="Photo", subtype="FILE_PATH", default="", description="The photo Match Photo matched this camera to"
    )
    solve_distortion: EnumProperty(
        name="Distortion",
        items=(
            ("NONE", "None", "Keep the clip's lens distortion as it is"),
            ("K1", "K1", "Solve the first radial coefficient of the clip's distortion model"),
            ("K1_K2", "K1 and K2", "Solve the first two radial coefficients of the clip's distortion model"),
        ),
        default="NONE",
        description="Which coefficients of the clip's lens distortion a solve changes",
        update=_changed,
    )
    active_pin_index: IntProperty(name="Active Pin", default=0, min=0)
    solve_focal: BoolProperty(
        name="Focal Length", default=True, description="Solve the lens focal length",
        update=_changed)
    solve_location: BoolProperty(
        name="Location", default=True, description="Solve the camera location",
        update=_changed)
    solve_rotation: BoolProperty(
        name="Rotation", default=True, description="Solve the camera rotation",
        update=_changed)
    stiffness_focal: _stiffness("Focal", "focal length")
    stiffness_location: _stiffness("Location", "location")
    stiffness_rotation: _stiffness("Rotation", "rotation")
    solve_shift: BoolProperty(
        name="Lens Shift", default=False, description="Also solve the lens shift (the principal point)", update=_changed
    )
    stiffness_shift: _stiffness("Shift", "lens shift")
    use_focal_prior: BoolProperty(
        name="Focal Prior",
        default=False,
        description="Pull the solved focal length softly toward a known one (from the photo's metadata, or a lens "
        "you know): the pins still win where they clearly disagree",
        update=_changed,
    )
    focal_prior: FloatProperty(
        name="Prior",
        default=50.0,
        min=0.01,
        soft_max=5000.0,
        subtype="DISTANCE_CAMERA",  # millimetres, shown as the camera's Focal Length is ("50 mm")
        unit="CAMERA",
        description="The focal length the solve is pulled toward (millimetres, on this camera's sensor)",
        update=_changed,
    )
    focal_prior_sigma: FloatProperty(
        name="Sigma",
        default=2.0,
        min=0.0,
        soft_max=50.0,
        subtype="DISTANCE_CAMERA",
        unit="CAMERA",
        description="How far the focal length may stray from the prior, as one standard deviation (millimetres; "
        "0 holds it exactly, as a lock)",
        update=_changed,
    )
    roll_prior: BoolProperty(
        name="Level Horizon",
        default=False,
        description="Pull the camera's roll softly toward zero: its x axis level with the world's ground (+Z up), "
        "for photos taken without tilting the camera",
        update=_changed,
    )
    roll_prior_sigma: FloatProperty(
        name="Sigma",
        default=1.0,
        min=0.001,
        soft_max=30.0,
        description="How far the roll may stray from level, as one standard deviation (degrees)",
        update=_changed,
    )
    last_prior_deviation: FloatVectorProperty(
        name="Prior Deviation",
        size=2,
        default=(0.0, 0.0),
        description="How far the last solve left the focal and roll priors, in their standard deviations",
    )
    robust: BoolProperty(
        name="Robust",
        default=True,
        description="Find pins far off the camera the others agree on (RANSAC) and leave them out of the solve",
    )
    outlier_threshold: FloatProperty(
        name="Outlier Threshold",
        default=8.0,
        min=0.01,
        soft_max=100.0,
        subtype="PIXEL",
        description="A pin farther than this from where the solved camera sees it counts as an outlier (pixels)",
    )
    last_rms: FloatProperty(name="RMS", default=-1.0, description="RMS pin error of the last solve, in pixels")
    last_start: StringProperty(name="Start", default="", description="Which start won the last solve")
    last_sigma_lens: FloatProperty(
        name="Lens σ", default=-1.0, description="Standard deviation of the solved lens (mm)"
    )
    last_sigma_location: FloatProperty(
        name="Location σ",
        default=-1.0,
        description="Standard deviation of the solved location (scene units, rms of axes)",
    )
    last_sigma_rotation: FloatProperty(
        name="Rotation σ", default=-1.0, description="Standard deviation of the solved rotation (degrees)"
    )
    last_sigma_distortion: FloatVectorProperty(
        name="Distortion σ",
        size=2,
        default=(-1.0, -1.0),
        description="Standard deviations of the solved k1 and k2 of the clip's lens (-1: not solved)",
    )
    warnings: CollectionProperty(type=TLTC_Warning, name="Warnings")
    last_iterations: IntProperty(name="Iterations", default=0, description="Newton iterations of the last solve")
    last_message: StringProperty(name="Last Solve", default="")
    animation_targets: EnumProperty(
        name="Targets",
        items=TARGET_ITEMS,
        default="KEYED",
        description="Where Solve Animation takes the pins' targets from at each frame (pins with a Track follow "
        "their track either way)",
    )
    lens_mode: EnumProperty(
        name="Lens",
        items=LENS_MODE_ITEMS,
        default="AUTO",
        description="How Solve Animation treats the focal length over the run: one for the whole shot, a zoom, or "
        "solved on every frame on its own",
        update=_changed,
    )
    smoothing: FloatProperty(
        name="Smoothing",
        default=0.0,
        min=0.0,
        soft_max=100.0,
        description="Fixed and Zoom lens: how much the camera's motion is kept smooth from frame to frame. 1 weighs a "
        "kink of 0.1% of the distance to the pins (or 1 mrad) per frame squared like a pin 1 px off (0: none)",
        update=_changed,
    )
    focal_smoothing: FloatProperty(
        name="Focal Smoothing",
        default=0.0,
        min=0.0,
        soft_max=100.0,
        description="Zoom lens: how much the focal length is kept smooth from frame to frame. 1 weighs a kink of "
        "0.1% of the focal length per frame squared like a pin 1 px off (0: none)",
        update=_changed,
    )
    auto_lens: StringProperty(
        name="Auto Lens",
        default="",
        description="What the last Solve Animation run with the Lens on Auto chose: 'FIXED', 'ZOOM' or 'PER_FRAME' "
        "('' before any such run)",
    )
    auto_lens_reason: StringProperty(
        name="Auto Lens Reason",
        default="",
        description="Why the last Solve Animation run with the Lens on Auto chose its lens (the evidence of the data)",
    )
    # Overscan (issue 23: tltc_addon/lens_export.py sets and clears these, nothing else writes them)
    overscan: IntProperty(
        name="Overscan",
        default=0,
        min=0,
        description="The margin in plate pixels the render is grown by around the undistorted plate, so that it "
        "covers the whole plate once redistorted (0: off). Set with Set Up Overscan",
    )
    overscan_frame: IntVectorProperty(
        name="Overscan Frame",
        size=4,
        default=(0, 0, 0, 0),
        description="The overscan render's width and height, and where the plate's top-left corner lies in it (x, "
        "y down), in plate pixels",
    )
    overscan_saved: StringProperty(
        name="Before Overscan",
        default="",
        description="What Set Up Overscan changed, as it was (JSON): Clear puts it back",
    )

    # Unknown points (issue 22; tltc_addon.survey), on any object that is not a camera.
    solve_position: BoolProperty(
        name="Solve Position", default=False,
        description="The pinned points of this object are unknowns: Triangulate and Solve Set place them (an "
        "empty's origin, a mesh's pinned vertices) from the cameras that pin them",
    )  # fmt: skip
    solved_points: CollectionProperty(type=TLTC_SolvedPoint, name="Solved Points")


class TLTC_ViewSettings(bpy.types.PropertyGroup):
    """How the camera view shows the pins (window manager settings, not undone with the scene)."""

    show_overlay: BoolProperty(
        name="Through-the-Lens Pins",
        default=True,
        description="Draw the active camera's pins and lines over the camera view (Numpad 0), with or without the "
        "Through-the-Lens tool",
    )
    loupe: BoolProperty(
        name="Loupe",
        default=True,
        description="While a pin or a line's end is dragged, show the camera view around the cursor magnified "
        "4 times, to place it to the pixel",
    )
    lock_view: BoolProperty(
        name="Lock View",
        default=False,
        description="Keep the selected pin at the centre of a zoomed camera view as the camera moves (frame "
        "changes, solves), so drift between the model and the plate shows (L with the tool)",
        update=toggle("lock_view"),
    )


classes = (TLTC_Pin, TLTC_Line, TLTC_Warning, TLTC_SolvedPoint, TLTC_CameraSettings, TLTC_ViewSettings)


def register():
    bpy.types.Object.tltc = PointerProperty(type=TLTC_CameraSettings)
    bpy.types.WindowManager.tltc_view = PointerProperty(type=TLTC_ViewSettings)


def unregister():
    del bpy.types.WindowManager.tltc_view
    del bpy.types.Object.tltc
