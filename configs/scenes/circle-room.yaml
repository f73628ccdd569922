# Circle experiment (paper §tracking): a 4 m circle centred at the origin flown at 0.85 m, four
# 0.6 m boxes: two under the path (at ±x, ground effect) and two beside it (at ±y, 0.3 m outside
# the path, side-wall effect on the lower rotors' wake).
name: circle-room
has_floor: true
floor_z_m: 0.0
has_ceiling: false
boxes:
  - {min_m: [1.7, -0.3, 0.0], max_m: [2.3, 0.3, 0.6]}
  - {min_m: [-2.3, -0.3, 0.0], max_m: [-1.7, 0.3, 0.6]}
  - {min_m: [-0.3, 2.3, 0.0], max_m: [0.3, 2.9, 0.6]}
  - {min_m: [-0.3, -2.9, 0.0], max_m: [0.3, -2.3, 0.6]}
