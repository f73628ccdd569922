# Paper straight tunnel (DESIGN §8): 3.6 m long, 0.6 m wide, 0.6 m high.
name: straight
width_m: 0.6
height_m: 0.6
pieces:
  - kind: straight
    length_m: 3.6
