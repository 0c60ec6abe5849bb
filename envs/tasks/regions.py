"""Region primitives: smooth functions whose sub-level set ``f(d) <= 0`` is a region.

Conventions (``MATH.md`` section 3):

* ``d`` is a position offset of shape ``(..., 3)`` in metres from the region's
  reference point, in the inertial NED frame. The caller subtracts the moving
  reference ``eta_d(t)`` [A 4]; leading batch axes are arbitrary.
* ``value(d) <= 0`` means inside the region [A 4]. ``grad(d)`` ``(..., 3)`` and
  ``hessian(d)`` ``(..., 3, 3)`` are the analytic derivatives with respect to ``d``.
* ``normalized=True`` (default) makes a function distance-like near its surface:
  the value is in metres and the gradient norm is about 1 at the surface, as
  ``MATH.md`` section 7 recommends (the printed gains are unusable with the raw forms).
  ``normalized=False`` gives the paper's raw form (units of m^2 or dimensionless).
* ``components(d)`` returns the region as a vector inequality ``f_c(d) <= 0`` for
  every component ``c``: shapes ``(..., m)``, ``(..., m, 3)``, ``(..., m, 3, 3)``.
  Scalar regions have ``m = 1``; a :class:`Box` has ``m = 3`` (one band per axis).
  Potentials sum ``max(0, f_c)^2`` over the components.

Parameters are validated once, in ``__post_init__``; the per-call methods only
check that the last axis has size 3.
"""


from __future__ import annotations

from .bands import band_terms
from .flat_regions import Box, HalfSpace, Slab
from .region_base import Complement, Region, check_offset
from .round_regions import Cylinder, Ellipsoid, PlanarCircle, Sphere

__all__ = [
    "Box",
    "Complement",
    "Cylinder",
    "Ellipsoid",
    "HalfSpace",
    "PlanarCircle",
    "Region",
    "Slab",
    "Sphere",
    "band_terms",
    "check_offset",
]
