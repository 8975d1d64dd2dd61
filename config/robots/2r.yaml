# The 2R robot of seed 001, eqs. 22-48: it holds the workpiece {S}.
# q5 rotates about y0 through the base origin, q6 about the (rotated) z axis
# through the same origin; the point G is at (0, 0, d7) and the workpiece frame
# {S} at (a8, -b8, d7 + d8), oriented like {0}, at the zero configuration, so
# R_S0 = Ry(q5) Rz(q6) and p_S = Ry(q5) (Rz(q6) (a8, -b8, 0) + (0, 0, d7 + d8)).
# The paper gives the lengths as symbols; the values are plausible dimensions of
# a small positioner, chosen here.
name: 2r
description: 2R workpiece robot of seed 001 (q5 about y0, q6 about z; part frame S)
lengths:
  d7: 0.45   # height of G
  d8: 0.15   # height of the part frame above G
  a8: 0.12   # part frame offset along x
  b8: 0.08   # part frame offset along -y
base_frame: base_link
tip_frame: part
# Joint limits (not in the paper, chosen here like the lengths): the tilt q5 a quarter
# circle either way, the turntable q6 a full circle; rates of a small positioner.
joints:
  - {name: q5, type: R, axis: [0, 1, 0], point: [0, 0, 0],
     limits: {lower: -pi/2, upper: pi/2, velocity: 1.5, acceleration: 5.0}}
  - {name: q6, type: R, axis: [0, 0, 1], point: [0, 0, 0],
     limits: {lower: -pi, upper: pi, velocity: 3.0, acceleration: 10.0}}
tip:
  position: [a8, -b8, d7 + d8]
# Collision shapes (metres; chosen here to match the lengths above), each in the frame of the
# body it belongs to (frames {1}, {2} start at the base origin, on both axes): the base below
# the tilt axis, the cradle along the tilt axis y, the turntable's column up to G and its
# table just below G (d7); the workpiece itself is given with the cell.
collision:
  - {name: base, frame: base_link, shape: box, size: [0.4, 0.3, 0.1], xyz: [0, 0, -0.2]}
  - {name: cradle, frame: q5, shape: cylinder, radius: 0.06, length: 0.3, rpy: [pi/2, 0, 0]}
  - {name: column, frame: q6, shape: cylinder, radius: 0.06, length: d7 - 0.09,
     xyz: [0, 0, (d7 + 0.01)/2]}
  - {name: table, frame: q6, shape: cylinder, radius: 0.2, length: 0.04, xyz: [0, 0, d7 - 0.02]}
