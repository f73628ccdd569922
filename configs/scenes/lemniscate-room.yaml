# Lemniscate experiment (paper §tracking): 8 × 4 m figure-eight, 0.3–0.9 m high, with a fan of up
# to 6.9 m/s blowing across the crossing point at the origin from 1.5 m away.
name: lemniscate-room
has_floor: true
floor_z_m: 0.0
has_ceiling: false
fans:
  - {position_m: [0.0, -1.5, 0.6], axis: [0.0, 1.0, 0.0], speed_m_s: 6.9, diameter_m: 0.4}
