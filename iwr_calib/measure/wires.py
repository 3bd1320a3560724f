"""The 3-2-1 wire-based pose measurement system (thesis Ch. 5.1-5.3, eq. 44-67, Tables 10-12).

Six wires run from points ``P_w1..P_w6`` fixed in the wire frame {w} (the measurement frame ``M``
of the package) to three points ``P_e1..P_e3`` fixed in the tool frame ``T``.  In the thesis
setup three wires (r1, r2, r3) meet at ``P_e1``, two (r4, r5) at ``P_e2`` and one (r6) ends at
``P_e3``, so the pose follows from three consecutive trilaterations (three-sphere intersections):

1. ``P_e1`` from the spheres about ``P_w1, P_w2, P_w3`` with radii ``r1, r2, r3``;
2. ``P_e2`` from ``P_w4, P_w5, P_e1`` with ``r4, r5`` and the rigid edge ``|P_e1 P_e2|``;
3. ``P_e3`` from ``P_w6, P_e1, P_e2`` with ``r6`` and the rigid edges ``|P_e1 P_e3|``,
   ``|P_e2 P_e3|``;

then the pose ``T_w_T`` from the three points (eq. 63-66, done here as an SVD/Kabsch fit so that
the rotation is exactly orthonormal), optionally polished by Gauss-Newton on the six wires.

Mirror rule.  Three spheres meet in two points, mirror images of each other in the plane through
the three centres ``c1, c2, c3``.  Each trilateration step of a :class:`WireSystem` names its
centres in order and a ``side`` s in {+1, -1}: the solution is the point ``p`` with
``sign(det[c2 - c1, c3 - c1, p - c1]) = s``, i.e. on the side of the centre plane that its
oriented normal ``(c2 - c1) x (c3 - c1)`` points to (s = +1) or away from (s = -1).  That sign
is the chirality (oriented volume) of the tetrahedron ``c1 c2 c3 p``.  For the thesis setup the
Solidworks poses of Table 12 are reproduced by ``side = -1`` in all three steps (and by no other
of the 8 choices): ``P_e1`` below the wire base plane z_w = 0 (the thesis' negative sign in
eq. 60, z_-), ``P_e2`` behind the plane ``P_w4 P_w5 P_e1`` and ``P_e3`` behind the plane
``P_w6 P_e1 P_e2`` with respect to their oriented normals (for this geometry the thesis'
negative sign in eq. 52, the smaller y_w).  With that choice the tool z axis points up towards
the wire base (z_T . z_w >= 0.26 on all 45 Solidworks poses); see
``robots/config/wires_thesis.yaml``.

Units are SI (m, rad) throughout; wire frame {w}, tool frame T.
"""

from __future__ import annotations

from iwr_calib.measure.trilateration import (  # noqa: F401
    _MAX_LENGTH,
    DEFAULT_INTERSECTION_TOL,
    _rows,
    _trilaterate,
    euler_zyx_to_matrix,
    matrix_to_euler_zyx,
    trilaterate,
    trilaterate_thesis,
)
from iwr_calib.measure.wire_pose import (  # noqa: F401
    _as_poses,
    _refine,
    _wire_jacobian,
    _wire_vectors,
    pose_covariance,
    pose_from_wires,
    pose_std,
    wire_lengths,
)
from iwr_calib.measure.wire_system import (  # noqa: F401
    _THESIS_DEFAULT,
    FORMAT,
    VERSION,
    TrilaterationStep,
    WireSystem,
    _build,
    _points,
    load_wire_system,
)

__all__ = [
    "TrilaterationStep",
    "WireSystem",
    "euler_zyx_to_matrix",
    "load_wire_system",
    "matrix_to_euler_zyx",
    "pose_covariance",
    "pose_from_wires",
    "pose_std",
    "trilaterate",
    "trilaterate_thesis",
    "wire_lengths",
]

