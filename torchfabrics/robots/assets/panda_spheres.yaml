# Collision spheres of the Franka Emika Panda (torchfabrics' kinematics-only panda.urdf), written for torchfabrics:
# a coarse, conservative cover of each link (real link radius ~0.06 m), placed along the kinematic skeleton in the
# Craig-DH link frames of panda.urdf. Units: m.
spheres:            # link name: list of [x, y, z, radius] in the link frame
  panda_link0:      # base column
    - [0.0, 0.0, 0.05, 0.08]
  panda_link1:      # shoulder column below joint 2 (frame 1 sits 0.333 above the base, z up)
    - [0.0, 0.0, -0.19, 0.07]
    - [0.0, 0.0, -0.08, 0.07]
  panda_link2:      # joint-2 housing and the upper arm, which runs along -y2
    - [0.0, 0.0, 0.0, 0.075]
    - [0.0, -0.12, 0.0, 0.07]
  panda_link3:      # upper arm (along -z3) up to joint 3; the elbow (0.0825 along x3) is link 4's
    - [0.0, 0.0, -0.15, 0.065]
    - [0.0, 0.0, -0.05, 0.065]
  panda_link4:      # elbow housing and the start of the forearm (forearm axis at x4 = -0.0825, along +y4)
    - [0.0, 0.0, 0.0, 0.07]
    - [-0.06, 0.07, 0.0, 0.06]
  panda_link5:      # forearm, along -z5 below the wrist
    - [0.0, 0.0, -0.27, 0.065]
    - [0.0, 0.0, -0.17, 0.06]
    - [0.0, 0.0, -0.07, 0.06]
  panda_link6:      # wrist housing (joint 6) and the offset to joint 7 (0.088 along x6)
    - [0.0, 0.0, 0.0, 0.065]
    - [0.088, 0.0, 0.0, 0.055]
  panda_link7:      # last link up to the flange (0.107 along z7)
    - [0.0, 0.0, 0.07, 0.05]
  panda_hand:       # gripper body (fingers open along y) and the fingers around the TCP (0.1034 along z)
    - [0.0, 0.04, 0.04, 0.05]
    - [0.0, -0.04, 0.04, 0.05]
    - [0.0, 0.0, 0.085, 0.03]
self_collision:     # link pairs (two or more joints apart) whose spheres must stay apart
  - [panda_hand, panda_link0]
  - [panda_hand, panda_link1]
  - [panda_hand, panda_link2]
  - [panda_hand, panda_link3]
  - [panda_hand, panda_link4]
  - [panda_hand, panda_link5]
  - [panda_link7, panda_link0]
  - [panda_link7, panda_link1]
  - [panda_link7, panda_link2]
  - [panda_link7, panda_link3]
  - [panda_link6, panda_link0]
  - [panda_link6, panda_link1]
  - [panda_link6, panda_link2]
  - [panda_link5, panda_link0]
  - [panda_link5, panda_link1]
