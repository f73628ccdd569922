#pragma once
// Collision of the vehicle body (DESIGN §2: a cylinder of radius collision_radius_m and height
// collision_height_m centred on the CoM, its axis along body z) with the world geometry. The
// body surface is sampled (rims, mid ring, caps) against the world's signed distance; with the
// default 64 azimuth samples the sampling misses at most r(1 − cos(π/64)) ≈ 0.2 mm of depth.
// The checker latches the first contact (time, place, depth) and tracks the deepest one.
#include <memory>
#include <vector>

#include "dapcf/core/status.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/model/vehicle_params.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {

struct CollisionParams {
  int azimuth_samples = 64;   // points around each rim
  double margin_m = 0.0;      // contact when the body comes closer than this
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("azimuth_samples", &CollisionParams::azimuth_samples, "points around each rim");
    v.field("margin_m", &CollisionParams::margin_m, "contact when the body comes closer than this");
  }
  void validate() const;
};


class CollisionChecker {
 public:
  CollisionChecker(std::shared_ptr<const World> world, const VehicleParams& vehicle,
                   const CollisionParams& params = CollisionParams{});
  void reset();
  // Smallest signed distance of the body surface samples at this pose (negative: penetration
  // depth). Exact over the samples wherever the body is: the groups' bounds only skip patches
  // that cannot hold the minimum (a centre-distance-minus-radius bound is not a clearance).
  double clearance(const Vec3& p_W, const Vec4& q_WB, Vec3* deepest_W = nullptr) const noexcept;
  // This step's contact in *out (collided false when clear); latches the first contact.
  Status step(double t_s, const VehicleState& state, CollisionReport* out) noexcept;
  // The clearance step() found (NaN before the first step or for an invalid state).
  double lastClearance() const { return last_clearance_; }
  const CollisionReport& firstContact() const { return first_; }
  double maxPenetration() const { return max_pen_; }
  bool collided() const { return first_.collided; }
  // The body surface samples (body frame) whose nearest one clearance() finds.
  const std::vector<Vec3>& samples() const { return samples_B_; }

 private:
  std::shared_ptr<const World> world_;
  CollisionParams p_;
  double r_, hh_;
  // Body samples, stored group by group: a group is a patch of the surface (an azimuth sector
  // of the upper or lower half) inside a ball, whose centre's distance bounds every sample of
  // it (the signed distance is 1-Lipschitz), so patches that cannot beat the nearest sample
  // found so far are skipped.
  static constexpr int kSectors = 8;  // groups: kSectors azimuth sectors × lower / upper half
  struct Group {
    Vec3 centre_B;
    double radius_m = 0.0;
    int begin = 0, end = 0;  // samples_B_[begin, end)
  };
  std::vector<Vec3> samples_B_;
  std::vector<Group> groups_;
  CollisionReport first_;
  double max_pen_ = 0.0;
  double last_clearance_ = kNaN;
};

}  // namespace dapcf
