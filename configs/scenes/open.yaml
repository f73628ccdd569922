# Open space over a floor: no walls, no ceiling (reference scene).
name: open
has_floor: true
floor_z_m: 0.0
has_ceiling: false
