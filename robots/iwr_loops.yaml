# Loop closures of the IWR hexapod (the URDF cannot express loops; Pinocchio's URDF parser
# silently corrupts a link with two parents).  Each entry joins a frame at the end of leg i
# (leg{i}_end, the spherical-joint centre as seen from the leg) to the platform frame at B_i
# (platform_b{i}).  type 3d: the two points coincide (3 equations); the spherical joint leaves
# the relative orientation free.  Leg 1 carries the platform through its own spherical joint.
format: iwr-calib/loops
version: 1
loops:
  - {name: leg2, frame1: leg2_end, frame2: platform_b2, type: 3d}
  - {name: leg3, frame1: leg3_end, frame2: platform_b3, type: 3d}
  - {name: leg4, frame1: leg4_end, frame2: platform_b4, type: 3d}
  - {name: leg5, frame1: leg5_end, frame2: platform_b5, type: 3d}
  - {name: leg6, frame1: leg6_end, frame2: platform_b6, type: 3d}
