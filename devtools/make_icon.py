"""Writes tltc_addon/icons/pin_tool.dat, the Through-the-Lens tool's toolbar icon, in Blender's icon
geometry format (what `bpy.app.icons.new_triangles_from_file` reads: b"VCO\\0", the coordinate range,
two unused bytes, then per triangle its three (x, y) bytes and its three RGBA colours).

The icon is the overlay's mark of a pin: a dot where the point projects, a ring at its target and the
line between. Run from the repository's root: python devtools/make_icon.py
"""

import math
import os
import struct

RANGE = 255  # Blender scales an icon's byte coordinates by 1/256 whatever the range says
S = 255.0 / 96.0  # the drawing below is on a 96 x 96 grid
WHITE = (235, 235, 235, 255)
GREEN = (110, 225, 120, 255)


def annulus(cx, cy, r0, r1, n=24):
    tris = []
    for k in range(n):
        a, b = 2 * math.pi * k / n, 2 * math.pi * (k + 1) / n
        p0, p1 = (cx + r0 * math.cos(a), cy + r0 * math.sin(a)), (cx + r1 * math.cos(a), cy + r1 * math.sin(a))
        q0, q1 = (cx + r0 * math.cos(b), cy + r0 * math.sin(b)), (cx + r1 * math.cos(b), cy + r1 * math.sin(b))
        tris += [(p0, p1, q1), (p0, q1, q0)]
    return tris


def disc(cx, cy, r, n=20):
    return [((cx, cy), (cx + r * math.cos(2 * math.pi * k / n), cy + r * math.sin(2 * math.pi * k / n)),
             (cx + r * math.cos(2 * math.pi * (k + 1) / n), cy + r * math.sin(2 * math.pi * (k + 1) / n)))
            for k in range(n)]  # fmt: skip


def bar(a, b, width):
    dx, dy = b[0] - a[0], b[1] - a[1]
    length = math.hypot(dx, dy)
    nx, ny = -dy / length * width / 2, dx / length * width / 2
    p = [(a[0] + nx, a[1] + ny), (b[0] + nx, b[1] + ny), (b[0] - nx, b[1] - ny), (a[0] - nx, a[1] - ny)]
    return [(p[0], p[1], p[2]), (p[0], p[2], p[3])]


def main():
    ring_c, dot_c = (60.0 * S, 60.0 * S), (28.0 * S, 30.0 * S)
    shapes = [(annulus(*ring_c, 17.0 * S, 24.0 * S), WHITE)]
    # The line from the dot to the ring's edge.
    d = math.hypot(ring_c[0] - dot_c[0], ring_c[1] - dot_c[1])
    u = ((ring_c[0] - dot_c[0]) / d, (ring_c[1] - dot_c[1]) / d)
    shapes.append((bar(dot_c, (ring_c[0] - 17.0 * S * u[0], ring_c[1] - 17.0 * S * u[1]), 5.0 * S), WHITE))
    shapes.append((disc(*dot_c, 12.0 * S), GREEN))
    coords, colours = bytearray(), bytearray()
    for tris, colour in shapes:
        for tri in tris:
            for x, y in tri:
                coords += bytes((max(0, min(RANGE, round(x))), max(0, min(RANGE, round(y)))))
                colours += bytes(colour)
    path = os.path.join("tltc_addon", "icons", "pin_tool.dat")
    with open(path, "wb") as f:
        f.write(b"VCO\x00" + struct.pack("<BBBB", RANGE, RANGE, 0, 0) + coords + colours)
    print(f"wrote {path}: {len(coords) // 6} triangles")


if __name__ == "__main__":
    main()
