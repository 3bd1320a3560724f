# IWR geometry: the CAD robot behind the thesis' Solidworks data (thesis Ch. 5, Tables 11-12).
# The thesis prints hexapod coordinates (Tables 3/8) that are not those of its CAD model; these
# values reproduce the CAD data at the 0.01 mm noise floor of the wire rounding.
# Units: SI (m, rad). Frames: see README "Conventions".
format: iwr-calib/robot
version: 1
robot: iwr
name: iwr
description: CAD robot behind the thesis' Solidworks data (default geometry)
# Pose of the robot base frame S in the measurement frame M (nominal: M = S).
base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
carriage:
  # Chain order. origin = placement of the joint frame in the parent joint frame (q1: in S).
  # Model joint value = reading + offset.  Ranges are for the readings.
  # The q1 direction and the q3 axis are from thesis Table 7 (the Solidworks data never move them).
  # Strokes: q1 (along x, the rail) 0.8 m and q2 (along z) 0.3 m, the thesis' 0 < d1 < 800 mm,
  # 0 < d2 < 300 mm (Publication 4, Table 2's d1, d2); q2 reads negative (down), as Table 11's readings.
  joints:
    - {name: q1, type: prismatic, axis: x, xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], offset: 0.0, range: [0.0, 0.8]}
    - {name: q2, type: prismatic, axis: z, xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], offset: 0.0, range: [-0.3, 0.0]}
    - {name: q3, type: revolute, axis: y, xyz: [0.0, 0.0, -0.62878], rpy: [0.0, 0.0, 0.0], offset: 0.0, range: [0.0, 3.141592653589793]}
    - {name: q4, type: revolute, axis: x, xyz: [0.0, -0.31326, 0.252], rpy: [0.0, 0.0, 0.0], offset: 0.0, range: [0.0, 1.5707963267948966]}
  # Pose of the hexapod base frame H ({5}) in the q4 joint frame; H sits 0.25994 m below S at q = 0.
  tip: {xyz: [0.0, 0.31326, 0.11684], rpy: [0.0, 0.0, 0.0]}
hexapod:
  # Universal-joint centres A_i in H and spherical-joint centres B_i in the tool frame T (m).
  A:
    - [0.085000, 0.320230, 0.0]
    - [-0.085000, 0.320230, 0.0]
    - [-0.319827, -0.086503, 0.0]
    - [-0.234827, -0.233727, 0.0]
    - [0.234827, -0.233727, 0.0]
    - [0.319827, -0.086503, 0.0]
  B:
    - [0.088759, 0.085886, 0.0]
    - [-0.088759, 0.085886, 0.0]
    - [-0.118759, 0.033924, 0.0]
    - [-0.030000, -0.119810, 0.0]
    - [0.030000, -0.119810, 0.0]
    - [0.118759, 0.033924, 0.0]
  # Model leg length (distance A_i-B_i) = reading + offset (m).
  leg_offsets: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  leg_range: [0.350, 0.600]
  # Pose of T in H at the home configuration (all passive joints zero, loops closed).
  home: {xyz: [0.0, 0.0, 0.25994], rpy: [0.0, 0.0, 0.0]}
# Stiffness of the ten actuated joints under load (docs/stiffness.md; the model of issue 25 after
# Publication 4, Eqs. 19-27).  The thesis gives no stiffness or cylinder data: these are the
# project's documented defaults (issue 25), to be replaced by identified values (calibrate).
# Every key is optional (a missing key or block takes these defaults).  Units SI; write
# exponents with a dot and a sign (5.0e+7): YAML reads 5e7 as text.
stiffness:
  # Equivalent stiffness lambda_j of the carriage joints (Eqs. 19-23): N/m for the prismatic
  # q1, q2; N m/rad for the revolute q3, q4.
  carriage: {q1: 5.0e+7, q2: 4.0e+7, q3: 2.0e+7, q4: 1.0e+7}
  # Effective bulk modulus B_h of each cylinder's hose (Pa; one number or six for l1..l6): the
  # uncertain part of Eq. 26 (entrained air), identified per cylinder.
  hose_bulk_modulus: 0.7e+9
  # The six (identical) water-hydraulic cylinders of Eq. 26.
  cylinder:
    bore: 0.063                   # m, piston diameter: A1 = pi bore^2 / 4
    rod: 0.036                    # m, rod diameter: A2 = pi (bore^2 - rod^2) / 4 (annulus)
    dead_volume: 2.0e-4           # m^3, hose and dead volume V_h per chamber (0.2 L)
    water_bulk_modulus: 2.2e+9    # Pa, B_w (water)
    cylinder_bulk_modulus: 1.5e+10  # Pa, B_c (cylinder wall)
    stroke_zero: 0.350            # m, the leg READING at stroke x = 0 (fully retracted)
    length: 0.250                 # m, cylinder length l (full stroke): x = reading - 0.350 in [0, l]
