"""Parameter blocks and the one column layout every Jacobian in core is written in.

A view's camera has two blocks: its lens (focal length, principal point, the distortion
coefficients; one block shared by every view that uses the lens, core.views) and its pose
(position, rotation). Later blocks (an object's pose, a 3D point) take their columns here too.
Locks, stiffness and priors attach to the parameters of a block by name (PARAMETERS).

The columns of one view (core.residuals' layout; Sec. 3.2 with the principal point appended):
0 focal, 1-3 the position, 4-6 the angular velocity in the camera frame (the rotation updated as
q <- exp(omega / 2) . q, Sec. 3.1), 7-8 the principal point, 9.. the coefficients of the lens
distortion in its model's order. A `Layout` is the free columns of a solve in the order of its
unknowns, and says where each parameter sits among them: no column number is written by hand
anywhere else.
"""

from __future__ import annotations

PARAMETERS = ("focal", "position", "rotation", "principal_point", "distortion")
LENS = ("focal", "principal_point", "distortion")
POSE = ("position", "rotation")
START = {"focal": 0, "position": 1, "rotation": 4, "principal_point": 7}  # each parameter's first column
SIZE = {"focal": 1, "position": 3, "rotation": 3, "principal_point": 2}
BASE = 9  # columns before the distortion coefficients
COLUMNS = {name: tuple(range(START[name], START[name] + SIZE[name])) for name in START}
_NAME = {c: name for name, cs in COLUMNS.items() for c in cs}
SPAN = {name: slice(START[name], START[name] + SIZE[name]) for name in START}
PAPER = 7  # the paper's columns (Sec. 3.2) come first: focal, position, rotation
POSE_COLUMNS = slice(START["position"], START["rotation"] + SIZE["rotation"])  # position and rotation, together
FOCAL, POSITION, ROTATION, PRINCIPAL_POINT = (START[n] for n in ("focal", "position", "rotation", "principal_point"))


def width(distortion) -> int:
    """Columns of one view for a lens: BASE and its distortion's coefficients (None: a pinhole)."""
    return BASE + (0 if distortion is None else len(distortion.names))


def coefficient_column(i: int) -> int:
    """The column of the lens's coefficient i (in its model's order)."""
    return BASE + i


def parameter_columns(names, coefficients=()) -> tuple:
    """The columns of the parameters `names` (in PARAMETERS' order), the distortion's being those of
    `coefficients` (indices in the model's order)."""
    out = ()
    for name in PARAMETERS:
        if name in names:
            out += tuple(BASE + i for i in coefficients) if name == "distortion" else COLUMNS[name]
    return out


class Layout:
    """The free columns of a solve, in the order of its unknowns: where each parameter is among them
    (`at(name)`: the first unknown's index, None when not free), which coefficients are solved."""

    __slots__ = ("columns", "_at", "coefficients", "coefficient_at")

    def __init__(self, columns):
        self.columns = tuple(columns)
        where = {c: j for j, c in enumerate(self.columns)}
        self._at = {name: where.get(START[name]) for name in START}
        self.coefficients = tuple(c - BASE for c in self.columns if c >= BASE)  # in the order of the unknowns
        self.coefficient_at = tuple(j for j, c in enumerate(self.columns) if c >= BASE)

    def __len__(self) -> int:
        return len(self.columns)

    def at(self, name):
        """The index of the parameter's first unknown (None when it is not among them)."""
        return self._at[name]

    def span(self, name):
        """slice of the parameter's unknowns (None when not among them)."""
        j = self._at[name]
        return None if j is None else slice(j, j + SIZE[name])

    def per_unknown(self, values: dict) -> list:
        """values[name] of each unknown's parameter, in the order of the unknowns (any value: a
        number, an array per view)."""
        return [values[_NAME.get(c, "distortion")] for c in self.columns]
