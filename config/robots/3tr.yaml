# The 3TR robot of seed 001 ("The kinematic equations of two robots of the type
# 3TR-2R in cooperation movements"), eqs. 2-21: it holds the tool {T}.
# Three translations (q1 along y0, q2 along -z0, q3 along x0) and a rotation q4
# about z0 through the tool point, so that 0v_T = (qd3, qd1, -qd2) and
# 0w_T = (0, 0, qd4), R_T0 = Rz(q4) (eqs. 4-11, 20-21).
# The paper does not give the tool point's zero-configuration position (any fixed
# offset is consistent with its equations); the values below are a plausible
# gantry work point chosen here. The translation joints' frames start at the tool
# point too.
name: 3tr
description: 3TR tool robot of seed 001 (q1 y0, q2 -z0, q3 x0 translations; q4 about z0)
lengths:
  lx: 0.60   # tool point at q = 0
  ly: 0.25
  lz: 0.90
base_frame: base_link
tip_frame: tool
# Joint limits (not in the paper, chosen here like the lengths): travels of a small gantry
# around its work point (q2 moves the tool down by at most 0.6 m, up by 0.3 m), the tool
# turning a full circle; 0.5 m/s and 2 m/s^2 on the axes, 3 rad/s and 10 rad/s^2 on q4.
joints:
  - {name: q1, type: T, axis: [0, 1, 0], point: [lx, ly, lz],
     limits: {lower: -0.5, upper: 0.5, velocity: 0.5, acceleration: 2.0}}
  - {name: q2, type: T, axis: [0, 0, -1], point: [lx, ly, lz],
     limits: {lower: -0.3, upper: 0.6, velocity: 0.5, acceleration: 2.0}}
  - {name: q3, type: T, axis: [1, 0, 0], point: [lx, ly, lz],
     limits: {lower: -0.5, upper: 0.5, velocity: 0.5, acceleration: 2.0}}
  - {name: q4, type: R, axis: [0, 0, 1], point: [lx, ly, lz],
     limits: {lower: -pi, upper: pi, velocity: 3.0, acceleration: 10.0}}
tip:
  position: [lx, ly, lz]
# Collision shapes (metres; chosen here to match the lengths and travels above), each in the
# frame of the body it belongs to (every joint frame starts at the tool point, axes aligned
# with the base at q = 0): the column that q1 moves along y (beside the arm, floor to 1.6 m),
# the carriage that q2 moves up and down it (around the column), the horizontal arm that q3
# slides along x beside the carriage (long enough for the whole travel), the spindle that q4
# turns above the tool point. No two of them can come within 5 cm of each other.
collision:
  - {name: column, frame: q1, shape: box, size: [0.12, 0.12, 1.6], xyz: [-0.55, -0.17, -0.1]}
  - {name: carriage, frame: q2, shape: box, size: [0.16, 0.16, 0.2], xyz: [-0.55, -0.17, 0.1]}
  - {name: arm, frame: q3, shape: capsule, radius: 0.04, length: 1.2, xyz: [-0.6, 0, 0.1],
     rpy: [0, pi/2, 0]}
  - {name: spindle, frame: q4, shape: cylinder, radius: 0.035, length: 0.06, xyz: [0, 0, 0.03]}
