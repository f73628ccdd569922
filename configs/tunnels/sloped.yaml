# Paper sloped tunnel (DESIGN §8): 3.6 m long, 0.6 m wide, height ranging 0.6 → 1.2 m.
# Our reading: a flat floor and a ceiling that rises linearly from 0.6 m at the entry to 1.2 m at
# mid-length and falls back to 0.6 m at the exit (so the height "ranges" over 0.6–1.2 m and the
# disturbance fluctuates along the tunnel, as the paper's sloped-tunnel figure shows).
name: sloped
width_m: 0.6
height_m: 0.6
pieces:
  - kind: straight
    length_m: 3.6
profile:
  - {s_m: 0.0, width_m: 0.6, height_m: 0.6}
  - {s_m: 1.8, width_m: 0.6, height_m: 1.2}
  - {s_m: 3.6, width_m: 0.6, height_m: 0.6}
