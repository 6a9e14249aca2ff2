"""Synthetic scenes with lines for the tests of direction and edge pins (plain numpy)."""

import numpy as np

import core
from synthetic import look_at

AXES = np.eye(3)

# The photo-only workflow of issue 12: three directions with two segments each, a point pin on an
# empty at the world origin and one 2 m along X.
PHOTO_SEGMENTS_3D = np.array(
    [
        [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]],  # along X
        [[0.0, 3.0, 0.0], [2.0, 3.0, 0.0]],
        [[0.0, 0.0, 0.0], [0.0, 3.0, 0.0]],  # along Y
        [[2.0, 0.0, 0.0], [2.0, 3.0, 0.0]],
        [[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]],  # along Z
        [[2.0, 3.0, 0.0], [2.0, 3.0, 2.0]],
    ]
)
PHOTO_DIRS = np.repeat(AXES, 2, axis=0)
PHOTO_POINTS = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])


def camera_at(eye, target=(1.0, 1.5, 0.5), focal=1000.0, size=(1280, 720), up=(0.0, 0.0, 1.0)):
    return core.Camera(focal, (size[0] / 2, size[1] / 2), look_at(eye, target, up), tuple(eye))


def project_segments(camera, segments_3d):
    """(k, 2, 2) pixel endpoints of (k, 2, 3) world segments."""
    S = np.asarray(segments_3d, dtype=float)
    return camera.project(S.reshape(-1, 3)).reshape(-1, 2, 2)


def axis_segments(rng, k_per_axis, axes=(0, 1, 2), box=2.0):
    """(dirs (j, 3), world segments (j, 2, 3)): k_per_axis random segments along each axis in a box."""
    dirs, segs = [], []
    for a in axes:
        for _ in range(k_per_axis):
            p = rng.uniform(-box, box, 3)
            q = p.copy()
            q[a] += rng.uniform(0.5, 2.0) * rng.choice([-1.0, 1.0])
            dirs.append(AXES[a])
            segs.append([p, q])
    return np.array(dirs), np.array(segs)


def random_edges(rng, k, box=2.0, slide=0.5):
    """(ends (k, 2, 3), a function camera -> lines (k, 2, 2)): random 3D segments and their image
    lines, given by two points slid along the line (the endpoints need not correspond)."""
    ends = rng.uniform(-box, box, (k, 2, 3))
    t = rng.uniform(-slide, 1.0 + slide, (k, 2))

    def lines(camera):
        px = project_segments(camera, ends)
        return px[:, :1] + t[:, :, None] * (px[:, 1:] - px[:, :1])

    return ends, lines


# The photo-only workflow as tests/blender/test_lines_addon.py builds it: a 2 m box's edges, a 1280 x 720
# frame, a 30 mm lens on a 36 mm sensor seen from (6.5, -7, 4), the start moved off (a 36 mm lens, 9.7
# degrees, 13% of the distance).
BOX_SEGMENTS_3D = np.array(
    [
        [[0.0, 2.0, 0.0], [2.0, 2.0, 0.0]], [[0.0, 0.0, 2.0], [2.0, 0.0, 2.0]],  # along X
        [[0.0, 0.0, 0.0], [0.0, 2.0, 0.0]], [[2.0, 0.0, 2.0], [2.0, 2.0, 2.0]],  # along Y
        [[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]], [[2.0, 2.0, 0.0], [2.0, 2.0, 2.0]],  # along Z
    ]
)  # fmt: skip


def stray_segment_scene(tilt=None, scale_offset=(0.0, 0.0)):
    """(points, targets, directions, truth, start): the photo-only workflow, with a seventh X segment
    from (0.2, 0.2) to (0.5, 0.2 + tilt) in frame coordinates (x right, y up, 0 to 1) far off every
    X edge when tilt is given, and the Scale pin's target moved by scale_offset (frame units)."""
    size = (1280, 720)
    truth = camera_at((6.5, -7.0, 4.0), target=(1.0, 1.0, 0.8), focal=30.0 / 36.0 * size[0], size=size)
    start = camera_at((7.3, -6.2, 4.8), target=(1.3, 0.7, 1.0), focal=size[0], size=size)
    segments = list(project_segments(truth, BOX_SEGMENTS_3D))
    dirs = list(PHOTO_DIRS)
    if tilt is not None:
        frame = np.array([[0.2, 0.2], [0.5, 0.2 + tilt]])
        segments.append(np.column_stack([frame[:, 0] * size[0], (1.0 - frame[:, 1]) * size[1]]))
        dirs.append(AXES[0])
    targets = truth.project(PHOTO_POINTS)
    targets[1] += (scale_offset[0] * size[0], -scale_offset[1] * size[1])
    return PHOTO_POINTS, targets, (np.array(dirs), np.array(segments)), truth, start
