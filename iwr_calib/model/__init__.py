"""The robot model: configs, the Pinocchio model, its geometry as arrays, and exact kinematics.

``config`` (YAML geometry) -> ``robot`` (Pinocchio model from the xacro + loop closures) ->
``geometry`` (plain arrays the kinematics and error models work on) -> ``kinematics``
(inverse: legs from poses; forward: poses from readings), ``closure`` (the same loops through
Pinocchio constraints), ``fastkin`` (compiled population kernels), ``workspace`` (sampling),
``se3`` (rigid-motion helpers); under load: ``cylinders`` (Eq. 26, the legs as springs),
``stiffness`` (the ten joints' stiffness and its parameters ``s``), ``elastostatics`` (loaded
poses and their Jacobians; docs/stiffness.md).
"""
