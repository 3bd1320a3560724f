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
