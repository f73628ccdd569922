// Collision checking by sampling the body cylinder against the world's signed distance.
#include "dapcf/sim/collision.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void CollisionParams::validate() const {
  if (azimuth_samples < 8 || azimuth_samples > 4096)
    throw ConfigError("azimuth_samples", "must be in [8, 4096], got " + detail::str(azimuth_samples));
  requireNonNegative("margin_m", margin_m);
}

CollisionChecker::CollisionChecker(std::shared_ptr<const World> world, const VehicleParams& vehicle,
                                   const CollisionParams& params)
    : world_(std::move(world)), p_(params) {
  if (!world_) throw ConfigError("world", "a collision checker needs a world");
  vehicle.validate();
  p_.validate();
  r_ = vehicle.collision_radius_m;
  hh_ = 0.5 * vehicle.collision_height_m;
  constexpr double kTwoPi = 6.283185307179586;
  const int n = p_.azimuth_samples;
  std::vector<Vec3> all;
  for (double z : {-hh_, 0.0, hh_})
    for (int i = 0; i < n; ++i) all.emplace_back(r_ * std::cos(kTwoPi * i / n), r_ * std::sin(kTwoPi * i / n), z);
  // Caps: centre and two inner rings (a box edge can poke into a cap away from the rim).
  for (double z : {-hh_, hh_}) {
    all.emplace_back(0.0, 0.0, z);
    for (double f : {0.33, 0.67})
      for (int i = 0; i < n / 2; ++i)
        all.emplace_back(f * r_ * std::cos(2 * kTwoPi * i / n), f * r_ * std::sin(2 * kTwoPi * i / n), z);
  }
  // Groups: azimuth sectors × lower / upper half (the middle rim with the lower half).
  std::vector<std::vector<Vec3>> by_group(2 * kSectors);
  for (const Vec3& x : all) {
    const double a = std::atan2(x.y(), x.x());  // (−π, π]; the caps' centres land in a sector too
    const int sector = std::clamp(static_cast<int>(std::floor((a + 0.5 * kTwoPi) / kTwoPi * kSectors)), 0, kSectors - 1);
    by_group[static_cast<std::size_t>(sector + (x.z() > 0.0 ? kSectors : 0))].push_back(x);
  }
  for (const auto& members : by_group) {
    if (members.empty()) continue;
    Group g;
    g.begin = static_cast<int>(samples_B_.size());
    Vec3 c = Vec3::Zero();
    for (const Vec3& x : members) c += x;
    g.centre_B = c / static_cast<double>(members.size());
    for (const Vec3& x : members) {
      g.radius_m = std::max(g.radius_m, (x - g.centre_B).norm());
      samples_B_.push_back(x);
    }
    g.end = static_cast<int>(samples_B_.size());
    groups_.push_back(g);
  }
  reset();
}

void CollisionChecker::reset() {
  first_ = CollisionReport{};
  max_pen_ = 0.0;
  last_clearance_ = kNaN;
}

double CollisionChecker::clearance(const Vec3& p, const Vec4& q, Vec3* deepest) const noexcept {
  const double centre = world_->signedDistance(p);
  if (!std::isfinite(centre)) return centre;
  const Mat3 R = rotationFromWxyz(Vec4(q.normalized()));
  // Lower bounds of the groups, nearest first; a group whose bound is not below the best
  // sample so far cannot hold the minimum (nor can any after it).
  std::array<std::pair<double, int>, 2 * kSectors> order;
  const int ng = static_cast<int>(groups_.size());
  for (int g = 0; g < ng; ++g)
    order[static_cast<std::size_t>(g)] = {world_->signedDistance(p + R * groups_[g].centre_B) - groups_[g].radius_m, g};
  std::sort(order.begin(), order.begin() + ng);
  double best = std::numeric_limits<double>::infinity();
  for (int o = 0; o < ng; ++o) {
    const auto [lower, g] = order[static_cast<std::size_t>(o)];
    if (!(lower < best)) break;
    for (int i = groups_[g].begin; i < groups_[g].end; ++i) {
      const Vec3 x = p + R * samples_B_[static_cast<std::size_t>(i)];
      const double d = world_->signedDistance(x);
      if (d < best) {
        best = d;
        if (deepest) *deepest = x;
      }
    }
  }
  return best;
}

Status CollisionChecker::step(double t, const VehicleState& s, CollisionReport* out) noexcept {
  CollisionReport rep;
  last_clearance_ = kNaN;
  if (!std::isfinite(t) || !s.p_W.allFinite() || !s.q_WB.allFinite() || !(s.q_WB.norm() > 0.0)) {
    if (out) *out = rep;
    return Status::kInvalidInput;
  }
  Vec3 deepest;
  const double c = clearance(s.p_W, s.q_WB, &deepest);
  last_clearance_ = c;
  if (c < p_.margin_m) {
    rep.collided = true;
    rep.t_s = t;
    rep.point_W = deepest;
    rep.penetration_m = -c;
    Vec3 n;
    world_->nearestSurface(deepest, nullptr, &n);
    rep.normal_W = n;
    if (!first_.collided) first_ = rep;
    max_pen_ = std::max(max_pen_, -c);
  }
  if (out) *out = rep;
  return Status::kOk;
}

}  // namespace dapcf
