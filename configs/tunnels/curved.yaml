# Paper curved tunnel (DESIGN §8): centre-line radius 2.0 m, 0.6 m wide, 0.6 m high. The paper
# gives no arc angle; we sweep 103.13° so the centre line is 3.6 m long like the other two.
name: curved
width_m: 0.6
height_m: 0.6
pieces:
  - kind: arc
    radius_m: 2.0
    angle_deg: 103.13
    turn: left
