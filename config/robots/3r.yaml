# The 3R articulated arm of seed 000 ("The kinematic model of 3R robot based on
# function exponentials"), Table 1: the matrix of nominal geometry.
# The paper gives the lengths only as symbols; the values below are plausible
# dimensions of a small articulated arm (base height 0.45 m, reach about 0.6 m),
# chosen here, not taken from the paper.
name: 3r
description: 3R arm of seed 000 (Table 1); tool frame turned +90 deg about z0 (eq. 37)
lengths:
  l0: 0.45   # height of joints 1-3 above the base
  l1: 0.15   # x offset of joints 2 and 3
  l2: 0.40   # y offset of joint 3
  l3: 0.25   # tool length along z0 beyond joint 3
base_frame: base_link
tip_frame: tool
# Joint limits (not in the paper, chosen here like the lengths): the base turns a full
# circle, the shoulder q2 and the wrist q3 a quarter circle either way; rates of a small
# electric arm (about 115 deg/s, 6 rad/s^2).
joints:
  - {name: q1, type: R, axis: [0, 1, 0], point: [0, 0, l0],
     limits: {lower: -pi, upper: pi, velocity: 2.0, acceleration: 6.0}}
  - {name: q2, type: R, axis: [1, 0, 0], point: [l1, 0, l0],
     limits: {lower: -pi/2, upper: pi/2, velocity: 2.0, acceleration: 6.0}}
  - {name: q3, type: R, axis: [0, 0, 1], point: [l1, l2, l0],
     limits: {lower: -pi/2, upper: pi/2, velocity: 3.0, acceleration: 10.0}}
tip:
  position: [l1, l2, l0 + l3]   # eq. 38 at q = 0
  rpy: [0, 0, pi/2]             # x_tool along y0, y_tool along -x0: reproduces eq. 37
# Collision shapes (metres; chosen here to match the lengths above): each in the frame of the
# link it belongs to (frame {i}: origin at the joint's point p_i, axes aligned with the base
# at q = 0). A pedestal up to just below joint 1, the hub from joint 1 to joint 2 along x,
# the upper arm from joint 2 to joint 3 along y, the wrist from joint 3 up to the tool point.
collision:
  - {name: pedestal, frame: base_link, shape: cylinder, radius: 0.08, length: l0 - 0.08,
     xyz: [0, 0, (l0 - 0.08)/2]}
  - {name: hub, frame: q1, shape: capsule, radius: 0.05, length: l1, xyz: [l1/2, 0, 0],
     rpy: [0, pi/2, 0]}
  - {name: upper_arm, frame: q2, shape: capsule, radius: 0.045, length: l2 - 0.06,
     xyz: [0, (l2 + 0.06)/2, 0], rpy: [pi/2, 0, 0]}
  - {name: wrist, frame: q3, shape: capsule, radius: 0.035, length: l3 - 0.08,
     xyz: [0, 0, l3/2], rpy: [0, 0, 0]}
