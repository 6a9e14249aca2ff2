"""Reader for the Oxford VGG multi-view data with line segments (../shared/external/vgg-multiview,
see its SOURCE.md): per view, the published camera, the 3D segments seen in it (l3d, through
the nview-lines table), their detected 2D segments, and the matched corners."""

import os

import numpy as np

import core
from core.initialize import rq
from realdata import _find

# (folder, file prefix, views, mirrored world frame: SOURCE.md's "Mirror-image world frames")
SETS = [
    ("Merton-College-I", "", ["001", "002", "003"], False),
    ("Merton-College-II", "", ["001", "002", "003"], False),
    ("Merton-College-III", "", ["001", "002", "003"], False),
    ("University-Library", "", ["001", "002", "003"], False),
    ("Wadham-College", "", ["001", "002", "003", "004", "005"], False),
    ("Model-House", "house.", [f"{i:03d}" for i in range(10)], True),
    ("Corridor", "bt.", [f"{i:03d}" for i in range(11)], True),
]
COLLEGES = SETS[:5]
MIRROR = np.array([-1.0, -1.0, -1.0])


def _table(path):
    return [line.split() for line in open(path)]


def published_camera(P, mirror):
    """The published 3 x 4 P as a core.Camera (RQ, SOURCE.md's "Decomposition"): focal fx, aspect
    fy / fx, the published principal point; skew dropped. Mirrored frames: P diag(-1, -1, -1, 1)."""
    if mirror:
        P = P @ np.diag([-1.0, -1.0, -1.0, 1.0])
    M = P[:, :3]
    if np.linalg.det(M) < 0:
        P, M = -P, -M
    K, R = rq(M)
    K = K / K[2, 2]
    C = -np.linalg.solve(M, P[:, 3])
    return core.Camera(K[0, 0], (K[0, 2], K[1, 2]), core.quaternion.from_matrix(R), tuple(C), K[1, 1] / K[0, 0])


def views(sets=SETS):
    """Yield (name, published Camera, ends (k, 2, 3), lines (k, 2, 2), points (m, 3), corners (m, 2))."""
    for folder, prefix, names, mirror in sets:
        d = _find(os.path.join("vgg-multiview", folder))
        l3d = np.loadtxt(d / f"{prefix}l3d").reshape(-1, 2, 3)
        p3d = np.loadtxt(d / f"{prefix}p3d")
        if mirror:
            l3d, p3d = l3d * MIRROR, p3d * MIRROR
        lines_table = _table(d / f"{prefix}nview-lines")
        corner_table = _table(d / f"{prefix}nview-corners")
        for j, v in enumerate(names):
            cam = published_camera(np.loadtxt(d / f"{prefix}{v}.P"), mirror)
            segs = np.loadtxt(d / f"{prefix}{v}.lines")[:, :4].reshape(-1, 2, 2)
            rows = [(i, int(t[j])) for i, t in enumerate(lines_table) if t[j] != "*"]
            ends = l3d[[i for i, _ in rows]]
            lines = segs[[k for _, k in rows]]
            corners = np.loadtxt(d / f"{prefix}{v}.corners")
            crow = [(i, int(t[j])) for i, t in enumerate(corner_table) if t[j] != "*"]
            yield f"{folder} {v}", cam, ends, lines, p3d[[i for i, _ in crow]], corners[[k for _, k in crow]]


def direction_groups(ends, degrees=3.0, groups=3):
    """(dirs (n, 3), rows (n,)): the 3D segments grouped by direction: the direction shared (within
    `degrees`) by the most segments, then the one most shared among those orthogonal to the groups
    found (within `degrees`), up to `groups`; each segment is given its group's principal axis."""
    d = ends[:, 1] - ends[:, 0]
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    near, across = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    out_dirs, out_rows, axes = [], [], []
    for _ in range(groups):
        idx = [i for i in range(len(d)) if all(abs(d[i] @ a) <= across for a in axes)]
        if not idx:
            break
        idx = np.array(idx)
        counts = [(np.abs(d[idx] @ d[i]) >= near).sum() for i in idx]
        seed = d[idx[int(np.argmax(counts))]]
        members = idx[np.abs(d[idx] @ seed) >= near]
        axis = np.linalg.eigh(d[members].T @ d[members])[1][:, -1]
        members = idx[np.abs(d[idx] @ axis) >= near]
        if len(members) < 2:
            break
        axes.append(axis)
        out_dirs.append(np.repeat(axis[None], len(members), axis=0))
        out_rows.append(members)
    return np.concatenate(out_dirs), np.concatenate(out_rows)
