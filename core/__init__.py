"""tltc core: through-the-lens camera control (Kyung, Kim & Hong 1995) in pure numpy.

Stable entry points: Camera, solve, Solution, initialize, diagnose. Convention: computer vision
(x right, y down, z forward), pixels from the image's top-left, rotation (w, x, y, z) maps world
to camera, position is the camera centre in world coordinates.
"""

from .bundle import BundleSolution, Refusal, solve_bundle
from .camera import PROJECTIONS, Camera
from .diagnostics import Warning
from .distortion import MODELS, Distortion
from .initialize import initialize
from .jacobian import jacobian
from .line_diagnostics import diagnose  # core.diagnostics.diagnose, with line pins too
from .solver import PARAMETERS, FocalSpread, Solution, focal_spread, solve
from .triangulation import triangulate
from .uncertainty import Sigma
from .views import ViewsSolution, outliers_warning, solve_views

__all__ = ["Camera", "PROJECTIONS", "Solution", "Sigma", "Warning", "solve", "initialize", "diagnose", "jacobian",
           "PARAMETERS", "Distortion", "MODELS", "solve_views", "ViewsSolution", "focal_spread",
           "FocalSpread", "triangulate", "solve_bundle", "BundleSolution", "Refusal", "outliers_warning"]  # fmt: skip
