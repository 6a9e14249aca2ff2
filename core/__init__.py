"""tltc core: through-the-lens camera control (Kyung, Kim & Hong 1995) in pure numpy.

Stable entry points: Camera, solve, Solution. Convention: computer vision (x right, y down,
z forward), pixels from the image's top-left, rotation (w, x, y, z) maps world to camera,
position is the camera centre in world coordinates.
"""

from .camera import Camera
from .jacobian import jacobian
from .solver import PARAMETERS, Solution, solve

__all__ = ["Camera", "Solution", "solve", "jacobian", "PARAMETERS"]
