# The marker of FIGAROH's TIAGo example (tiago_config.yaml, tip_pose xyz) in the tip frame
# wrist_ft_tool_link: nominal position, identified with the robot.
targets:
  - name: target1
    kind: point
    xyz: [0.2163, 0.03484, 0.004]
