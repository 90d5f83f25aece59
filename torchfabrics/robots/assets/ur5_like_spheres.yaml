# Collision spheres of ur5_like.urdf (end link tcp), fitted to its link geometry by
# `python -m torchfabrics.robots.urdf_spheres` (margin 0.03 m, 2000 samples per link;
# self-collision pairs apart at the ready pose [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]).
chain_joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]  # the chain fitted on, base to tip
spheres:            # link name: list of [x, y, z, radius] in the link frame (m)
  base_link:
    - [0.0199, 0.0035, 0.0431, 0.0756]
    - [0.0075, -0.0291, 0.0428, 0.0745]
    - [-0.0014, 0.0277, 0.0430, 0.0759]
    - [-0.0317, -0.0060, 0.0435, 0.0737]
  shoulder_link:
    - [0.0000, 0.0000, -0.0180, 0.0920]
    - [0.0000, -0.0731, 0.0000, 0.0919]
    - [0.0000, 0.0000, 0.0010, 0.0898]
  upper_arm_link:
    - [-0.4250, 0.0000, 0.0722, 0.0818]
    - [-0.2715, 0.0000, 0.1360, 0.0820]
    - [-0.3959, 0.0000, 0.1360, 0.0819]
    - [-0.0298, 0.0000, 0.1360, 0.0819]
    - [-0.1467, 0.0000, 0.1360, 0.0821]
  forearm_link:
    - [-0.3922, 0.0000, 0.0552, 0.0769]
    - [-0.3611, 0.0000, 0.0160, 0.0720]
    - [-0.0298, 0.0000, 0.0160, 0.0720]
    - [-0.1442, 0.0000, 0.0160, 0.0716]
    - [-0.2463, 0.0000, 0.0160, 0.0721]
  wrist_1_link:
    - [0.0000, -0.0448, 0.0000, 0.0691]
  wrist_2_link:
    - [0.0000, 0.0000, -0.0038, 0.0762]
    - [-0.0047, 0.0457, -0.0072, 0.0668]
  wrist_3_link:
    - [0.0000, 0.0000, -0.0200, 0.0470]
    - [-0.0005, 0.0000, 0.0299, 0.0625]
    - [0.0025, -0.0109, 0.0965, 0.0396]
    - [0.0001, 0.0275, 0.0989, 0.0321]
self_collision:     # link pairs (two or more joints apart) whose spheres must stay apart
  - [forearm_link, base_link]
  - [forearm_link, shoulder_link]
  - [wrist_1_link, base_link]
  - [wrist_1_link, shoulder_link]
  - [wrist_1_link, upper_arm_link]
  - [wrist_2_link, base_link]
  - [wrist_2_link, shoulder_link]
  - [wrist_2_link, upper_arm_link]
  - [wrist_3_link, base_link]
  - [wrist_3_link, shoulder_link]
  - [wrist_3_link, upper_arm_link]
