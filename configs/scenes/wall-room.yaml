# Hover experiment (paper Fig. hovering): floor at z = 0, ceiling at 1.2 m, one side wall at
# y = 0 (free space at y > 0), open beyond. Hover points: (0, 0.3, 0.2 / 0.6 / 1.0).
name: wall-room
has_floor: true
floor_z_m: 0.0
has_ceiling: true
ceiling_z_m: 1.2
walls:
  - {point_m: [0.0, 0.0, 0.0], normal: [0.0, 1.0, 0.0]}
