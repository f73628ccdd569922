#pragma once
// The narrow-space world (DESIGN §7, §8): tunnels and rooms with boxes, fans and side
// openings, queried by the aerodynamics (per-rotor surface distances), the LiDAR (ray casts),
// collision checking and the runtime (centre line, cross-section, projection).
//
// Frames and units: world frame W (z up), metres. Signed distance is positive in free space.
//
// A tunnel is an open tube swept along a corridor (model/corridor.hpp: a centre line along the
// middle of its FLOOR made of straight, arc and sloped pieces, and a rectangular cross-section of
// width w(s) and height h(s) that may vary along it). The floor, ceiling and both side walls
// bound the tube; outside them everything is solid (the real tunnel is a closed box of walls).
// Entry (s = 0) and exit (s = L) are open: beyond the entry face and the exit face lies open air
// (add a ground plane with `ground_outside`). Side openings cut holes through a wall.
// The sloped paper tunnel (DESIGN §8: 3.6 m long, 0.6 m wide, 0.6→1.2 m high) is a flat floor
// with a ceiling that rises from 0.6 m to 1.2 m at mid-length and falls back to 0.6 m at the exit
// (configs/tunnels/sloped.yaml; docs/aerodynamics.md).
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "dapcf/core/types.hpp"
#include "dapcf/model/corridor.hpp"

namespace dapcf {

enum class WallSide { kLeft = 0, kRight = 1 };

// An axis-aligned solid box in the world frame (obstacles, the circle-test boxes).
struct BoxSpec {
  Vec3 min_m = Vec3(0.0, 0.0, 0.0);
  Vec3 max_m = Vec3(0.6, 0.6, 0.6);
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("min_m", &BoxSpec::min_m, "lower corner, world frame, m");
    v.field("max_m", &BoxSpec::max_m, "upper corner, world frame, m");
  }
  void validate() const;
};

// A fan blowing a round turbulent jet (the lemniscate test: up to 6.9 m/s).
struct FanSpec {
  Vec3 position_m = Vec3(0.0, 0.0, 0.6);  // centre of the fan outlet
  Vec3 axis = Vec3(1.0, 0.0, 0.0);        // blowing direction (normalised on use)
  double speed_m_s = 6.9;                 // jet speed at the outlet
  double diameter_m = 0.4;                // outlet diameter
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("position_m", &FanSpec::position_m, "centre of the fan outlet");
    v.field("axis", &FanSpec::axis, "blowing direction (normalised on use)");
    v.field("speed_m_s", &FanSpec::speed_m_s, "jet speed at the outlet");
    v.field("diameter_m", &FanSpec::diameter_m, "outlet diameter");
  }
  void validate() const;
};

// A rectangular hole in a side wall of a tunnel: free space continues outward through it.
struct OpeningSpec {
  WallSide side = WallSide::kLeft;
  double s_start_m = 1.0;    // along the centre line
  double s_end_m = 1.5;
  double bottom_m = 0.0;     // above the tunnel floor
  double top_m = 0.6;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("side", &OpeningSpec::side, "left or right wall (seen along the centre line)");
    v.field("s_start_m", &OpeningSpec::s_start_m, "along the centre line");
    v.field("s_end_m", &OpeningSpec::s_end_m, "end along the centre line, m");
    v.field("bottom_m", &OpeningSpec::bottom_m, "above the tunnel floor");
    v.field("top_m", &OpeningSpec::top_m, "top edge above the tunnel floor, m");
  }
  void validate() const;
};

// A wall of a room: the half-space behind the plane through point_m is solid; normal points
// into free space.
struct WallSpec {
  Vec3 point_m = Vec3(0.0, 0.0, 0.0);
  Vec3 normal = Vec3(0.0, 1.0, 0.0);
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("point_m", &WallSpec::point_m, "a point on the wall plane, m");
    v.field("normal", &WallSpec::normal, "normal into free space");
  }
  void validate() const;
};

struct TunnelSpec {
  std::string name = "tunnel";
  Vec3 entry_m = Vec3(0.0, 0.0, 0.0);   // floor centre of the entry face
  double heading_deg = 0.0;             // initial heading, from +x toward +y
  double width_m = 0.6;                 // cross-section when `profile` is empty
  double height_m = 0.6;
  std::vector<TunnelPiece> pieces{TunnelPiece{}};
  std::vector<ProfilePoint> profile;    // optional varying cross-section
  std::vector<BoxSpec> boxes;
  std::vector<FanSpec> fans;
  std::vector<OpeningSpec> openings;
  bool ground_outside = true;           // ground plane z = floor of the entry outside the tube
  // The centre line and cross-section of the tube (the fields above of the same names).
  CorridorSpec corridor() const;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("name", &TunnelSpec::name, "the tunnel's name (logs, figures)");
    v.field("entry_m", &TunnelSpec::entry_m, "floor centre of the entry face");
    v.field("heading_deg", &TunnelSpec::heading_deg, "initial heading, from +x toward +y");
    v.field("width_m", &TunnelSpec::width_m, "cross-section when `profile` is empty");
    v.field("height_m", &TunnelSpec::height_m, "cross-section height when profile is empty, m");
    v.field("pieces", &TunnelSpec::pieces, "the centre line's pieces, in order");
    v.field("profile", &TunnelSpec::profile, "optional varying cross-section");
    v.field("boxes", &TunnelSpec::boxes, "solid boxes in or around the tube");
    v.field("fans", &TunnelSpec::fans, "fans blowing round jets");
    v.field("openings", &TunnelSpec::openings, "holes in the side walls");
    v.field("ground_outside", &TunnelSpec::ground_outside, "ground plane z = floor of the entry outside the tube");
  }
  // Throws ConfigError naming the field: the corridor's checks (CorridorSpec::validate), bad
  // boxes, fans or openings (within [0, L]), open ends that look into the tube, a floor below
  // the ground plane.
  void validate() const;
};

struct RoomSpec {
  std::string name = "room";
  bool has_floor = true;
  double floor_z_m = 0.0;
  bool has_ceiling = false;
  double ceiling_z_m = 1.2;
  std::vector<WallSpec> walls;
  std::vector<BoxSpec> boxes;
  std::vector<FanSpec> fans;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("name", &RoomSpec::name, "the room's name (logs, figures)");
    v.field("has_floor", &RoomSpec::has_floor, "a floor plane at floor_z_m");
    v.field("floor_z_m", &RoomSpec::floor_z_m, "floor height, m");
    v.field("has_ceiling", &RoomSpec::has_ceiling, "a ceiling plane at ceiling_z_m");
    v.field("ceiling_z_m", &RoomSpec::ceiling_z_m, "ceiling height, m");
    v.field("walls", &RoomSpec::walls, "wall planes");
    v.field("boxes", &RoomSpec::boxes, "solid boxes");
    v.field("fans", &RoomSpec::fans, "fans blowing round jets");
  }
  void validate() const;
};

enum class SurfaceKind : std::uint8_t { kFloor = 0, kCeiling = 1, kWall = 2 };

// A locally planar piece of boundary seen from a query point.
struct SurfacePatch {
  Vec3 normal = Vec3::UnitZ();  // unit, pointing into free space
  double distance_m = kNaN;     // perpendicular distance from the query point (> 0 in free space)
  SurfaceKind kind = SurfaceKind::kWall;  // by the normal: up-facing floor, down-facing ceiling
};

inline constexpr int kMaxSurfaces = 16;
struct LocalSurfaces {
  std::array<SurfacePatch, kMaxSurfaces> patch{};
  int count = 0;
};

// Distances from a point to the boundary of its cross-section: floor and ceiling along the local
// up axis, left and right walls along the local lateral axis (infinity where there is none).
struct CrossSectionDistances {
  double floor_m = kNaN, ceiling_m = kNaN, left_m = kNaN, right_m = kNaN;
  Vec3 tangent = Vec3::UnitX(), lateral = Vec3::UnitY(), up = Vec3::UnitZ();  // local frame (lateral = left)
};

struct RayHit {
  bool hit = false;
  double distance_m = kNaN;
  Vec3 point_W = nanVec3();
  Vec3 normal_W = nanVec3();   // surface normal facing the ray origin
};

struct Aabb {
  Vec3 min_m = nanVec3();
  Vec3 max_m = nanVec3();
};

namespace detail {
struct TriangleMesh;
}  // namespace detail

class World {
 public:
  explicit World(const TunnelSpec& spec);  // validates the spec
  explicit World(const RoomSpec& spec);
  ~World();
  World(const World&);
  World& operator=(const World&);

  const std::string& name() const { return name_; }
  bool hasTunnel() const { return corridor_ != nullptr; }
  // The tunnel's corridor (null for rooms); shared for holders that may outlive the world.
  const Corridor* corridor() const noexcept { return corridor_.get(); }
  std::shared_ptr<const Corridor> sharedCorridor() const noexcept { return corridor_; }

  // Signed distance to the nearest surface, positive in free space. Exact for planes, boxes and
  // straight tunnels; within millimetres near arc-to-straight and pitch junctions.
  double signedDistance(const Vec3& p_W) const noexcept;
  // Nearest surface point and unit normal pointing into free space (from the distance gradient).
  void nearestSurface(const Vec3& p_W, Vec3* point_W, Vec3* normal_W) const noexcept;
  // First surface along the ray within max_range_m (dir need not be unit).
  RayHit raycast(const Vec3& origin_W, const Vec3& dir_W, double max_range_m) const noexcept;

  // Surface patches around p within range_m (analytic surfaces are always reported): the
  // per-rotor inputs of the aerodynamics (AERO.md) and of collision checks.
  void surfaces(const Vec3& p_W, double range_m, LocalSurfaces* out) const noexcept;
  // Cross-section distances from the vehicle centre for the confinement ratio Γ (AERO.md).
  CrossSectionDistances crossSection(const Vec3& p_W, double range_m) const noexcept;
  // Air velocity of the fans at p (round turbulent jet, see world.cpp).
  Vec3 fanVelocity(const Vec3& p_W) const noexcept;

  // The corridor's queries (model/corridor.hpp) for tunnel worlds; NaN or zero for rooms.
  double tunnelLength() const noexcept;
  Vec3 centerlinePoint(double s_m) const noexcept;   // middle of the cross-section at s
  Vec3 centerlineTangent(double s_m) const noexcept;
  Vec2 crossSectionSize(double s_m) const noexcept;  // (width, height) at s
  TunnelCoords project(const Vec3& p_W) const noexcept;
  Vec3 entryPoint() const noexcept;  // middle of the entry cross-section
  Vec3 exitPoint() const noexcept;
  // Of the tunnel tube or the room's boxes and walls' points (computed once: the world does not
  // change after construction, and the supervisor asks at 100 Hz).
  Aabb bounds() const noexcept { return bounds_; }

  const std::vector<BoxSpec>& boxes() const { return boxes_; }
  const std::vector<FanSpec>& fans() const { return fans_; }
  int meshTriangleCount() const noexcept;

 private:
  struct Plane {
    Vec3 n;      // into free space
    double d;    // n·p - d = signed distance
  };
  void finishSetup();
  Aabb computeBounds() const noexcept;
  bool surfacesAt(const Vec3& p, double range, LocalSurfaces* out, CorridorLocation* loc) const noexcept;
  double tubeDistance(const Vec3& p) const noexcept;
  bool tubeSurfaces(const Vec3& p, LocalSurfaces* out, CorridorLocation* where) const noexcept;
  bool inOpening(WallSide side, double s, double u) const noexcept;
  double planesDistance(const Vec3& p) const noexcept;
  double boxesDistance(const Vec3& p) const noexcept;

  std::string name_;
  std::shared_ptr<const Corridor> corridor_;           // tunnel worlds only
  std::vector<OpeningSpec> openings_;
  std::shared_ptr<const detail::TriangleMesh> mesh_;  // tunnel walls, for ray casts
  std::vector<Plane> planes_;
  std::vector<BoxSpec> boxes_;
  std::vector<FanSpec> fans_;
  std::vector<Vec3> fan_axis_;
  Aabb bounds_;
};

}  // namespace dapcf
