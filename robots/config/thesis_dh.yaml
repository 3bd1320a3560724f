# The numbers printed in thesis Ch. 3.1: DH Table 1 (Paul convention
# A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha); q1 = d1, q2 = d2, q3 = theta3, q4 = theta4),
# hexapod A_i in DH frame {4} and B_i in {5} (the tool frame) from Table 3 (its rows for A_5, A_6,
# lost in the transcribed thesis text, are printed in Publication 1, Table 3: the values below),
# leg length = 0.350 m + stroke; joint ranges from Publication 4.
# Units: SI (m, rad).
format: iwr-calib/robot
version: 1
robot: iwr
name: thesis_dh
description: DH geometry printed in thesis Ch. 3.1 (Tables 1 and 3)
base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
carriage:
  # theta/d of the variable coordinate are its constant part (the reading is added to it).
  dh:
    - {name: q1, type: prismatic, theta: 0.0, d: 0.0, a: 0.0, alpha: 1.5707963267948966, offset: 0.0, range: [0.0, 0.8]}
    - {name: q2, type: prismatic, theta: 1.5707963267948966, d: 0.0, a: 0.0, alpha: 1.5707963267948966, offset: 0.0, range: [0.0, 0.3]}
    - {name: q3, type: revolute, theta: 0.0, d: 0.422, a: 0.252, alpha: 1.5707963267948966, offset: 0.0, range: [0.0, 3.141592653589793]}
    - {name: q4, type: revolute, theta: 0.0, d: 0.0, a: 0.354, alpha: -1.5707963267948966, offset: 0.0, range: [0.0, 1.5707963267948966]}
hexapod:
  A:
    - [0.2316663, -0.2319022, 0.0]
    - [0.316663, -0.0846778, 0.0]
    - [0.085, 0.31658, 0.0]
    - [-0.085, 0.31658, 0.0]
    - [-0.316663, -0.0846778, 0.0]
    - [-0.2316663, -0.2319022, 0.0]
  B:
    - [0.0325, -0.12593, 0.0]
    - [0.125309, 0.034819, 0.0]
    - [0.092809, 0.091111, 0.0]
    - [-0.092809, 0.091111, 0.0]
    - [-0.125309, 0.034819, 0.0]
    - [-0.0325, -0.12593, 0.0]
  leg_offsets: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  leg_range: [0.350, 0.600]
  # Platform parallel to {4}, centred, legs 0.350 m (to 3 um: Table 3's coordinates are rounded).
  home: {xyz: [0.0, 0.0, 0.2675868], rpy: [0.0, 0.0, 0.0]}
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
