# 3-2-1 wire-based pose measurement system of the thesis' Solidworks simulation (Ch. 5.1-5.3,
# Table 10, Figure 24), in SI metres.  Read by iwr_calib.wires.load_wire_system(); the same
# geometry is built in as load_wire_system(None).
#
# Source: thesis Table 10, with the errata found by checking Tables 10-12 against each other
# (shared/data/README.md):
#   * P_e2 is (-103.92, -60) mm (120 mm x cos 30 deg), not the printed (-130.92, -60);
#   * the three effector points lie 64.511 mm along +z of the tool frame T (Table 10 prints z = 0).
# With this geometry the printed Table 12 poses reproduce the wire lengths, and the poses computed
# from the wires match the printed ones to 0.005 rad / 0.0075 mm (the printing precision).
format: iwr-calib/wire-system
version: 1
name: thesis-solidworks-321

# Wire exit points P_w1..P_w6 in the wire frame {w} (m); a hexagon of radius 130 mm in z_w = 0.
base_points:
  P_w1: [0.130, 0.0, 0.0]
  P_w2: [0.065, 0.11258, 0.0]
  P_w3: [-0.065, 0.11258, 0.0]
  P_w4: [-0.130, 0.0, 0.0]
  P_w5: [-0.065, -0.11258, 0.0]
  P_w6: [0.065, -0.11258, 0.0]

# Wire attachment points in the tool frame T (m).
effector_points:
  P_e1: [0.0, 0.120, 0.064511]
  P_e2: [-0.10392, -0.060, 0.064511]
  P_e3: [0.0, -0.120, 0.064511]

# wire: [base point, effector point]; 3 wires meet at P_e1, 2 at P_e2, 1 at P_e3.
wires:
  r1: [P_w1, P_e1]
  r2: [P_w2, P_e1]
  r3: [P_w3, P_e1]
  r4: [P_w4, P_e2]
  r5: [P_w5, P_e2]
  r6: [P_w6, P_e3]

# The three consecutive trilaterations and the mirror rule.  For each step the solution p is the
# intersection point with sign(det[c2 - c1, c3 - c1, p - c1]) = side, c1..c3 the centres in the
# order listed (side = +1: on the side of the oriented normal (c2 - c1) x (c3 - c1) of the centre
# plane; -1: the other side).  Effector centres use the rigid edge lengths of the triangle as
# radii.  side = -1 everywhere puts P_e1 below the wire base plane (z_w < 0) and is the thesis'
# "negative sign in both eq. (52) and (60)"; it is the only choice that reproduces Table 12.
sequence:
  - {solve: P_e1, centres: [P_w1, P_w2, P_w3], side: -1}
  - {solve: P_e2, centres: [P_w4, P_w5, P_e1], side: -1}
  - {solve: P_e3, centres: [P_w6, P_e1, P_e2], side: -1}

# Wire-length uncertainty: Solidworks prints lengths to 0.01 mm, i.e. a uniform rounding error of
# +/-0.005 mm, sigma = 0.01 mm / sqrt(12).
wire_length_uncertainty:
  distribution: uniform
  half_width: 5.0e-6
  sigma: 2.886751345948129e-06

# How far (m) the three spheres of a trilateration may miss each other (rounding) before the wire
# lengths are rejected as inconsistent; misses up to this are clamped to the tangent point.
intersection_tolerance: 1.0e-5
