#pragma once
// The paper tunnels as configs/tunnels/{straight,sloped,curved}.yaml define them, for the
// benchmarks that need a world without the Python loader: 0 straight, 1 sloped (a 1.2 m high
// middle section), 2 curved (a 2 m radius arc of 103.13°).
#include <memory>

#include "dapcf/sim/world.hpp"

namespace dapcf::bench {

inline std::shared_ptr<World> paperTunnel(int which) {
  TunnelSpec t;
  t.pieces[0].length_m = 3.6;
  if (which == 1) {
    ProfilePoint a, b, c;
    b.s_m = 1.8;
    b.height_m = 1.2;
    c.s_m = 3.6;
    t.profile = {a, b, c};
  } else if (which == 2) {
    t.pieces[0].kind = PieceKind::kArc;
    t.pieces[0].radius_m = 2.0;
    t.pieces[0].angle_deg = 103.13;
  }
  return std::make_shared<World>(t);
}

}  // namespace dapcf::bench
