#pragma once
// Simulated 3-D LiDAR: a rotating multi-beam pattern, 360° horizontally × ±30°
// vertically (defaults: 180 × 16 = 2880 beams per scan, like a 16-line sensor at 2° azimuth
// steps), 10 Hz, Gaussian range noise, min/max range, seeded. Rays are cast against the World;
// points come out in the body frame B (x forward, y left, z up), metres. Buffers are sized in
// reset(); scan() writes into them and allocates nothing.
#include <cstdint>
#include <memory>
#include <random>

#include "dapcf/core/status.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {

struct LidarParams {
  int horizontal_beams = 180;       // azimuth samples over 360°
  int vertical_beams = 16;          // elevation lines between fov_down_deg and fov_up_deg
  double fov_up_deg = 30.0;
  double fov_down_deg = -30.0;
  double rate_hz = 10.0;
  double min_range_m = 0.1;         // returns closer than this are dropped (own frame)
  double max_range_m = 20.0;
  double range_noise_m = 0.01;      // std of the range error
  Vec3 mount_position_B = Vec3(0.0, 0.0, 0.05);  // sensor origin in the body frame
  // Non-repetitive coverage: every scan shifts the pattern by a low-discrepancy fraction of
  // one beam spacing in azimuth and elevation (golden-ratio and √2 sequences), so successive
  // scans fill the gaps between beams, as Livox-type sensors (e.g. the Mid-360, 360° × 59°)
  // do with their rosette pattern. false: every scan repeats the same beams.
  bool non_repetitive = true;
  // Beams without a return come out as points at max_range_m (the convention of drivers that
  // report no-return beams at maximum range). Maps use them to clear free space along the beam
  // without marking an obstacle, which is how open air beyond a tunnel exit becomes known.
  bool report_no_return = true;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("horizontal_beams", &LidarParams::horizontal_beams, "azimuth samples over 360°");
    v.field("vertical_beams", &LidarParams::vertical_beams, "elevation lines between fov_down_deg and fov_up_deg");
    v.field("fov_up_deg", &LidarParams::fov_up_deg, "highest beam elevation, deg");
    v.field("fov_down_deg", &LidarParams::fov_down_deg, "lowest beam elevation (negative: below the horizon), deg");
    v.field("rate_hz", &LidarParams::rate_hz, "scan rate, Hz");
    v.field("min_range_m", &LidarParams::min_range_m, "returns closer than this are dropped (own frame)");
    v.field("max_range_m", &LidarParams::max_range_m, "longest range reported, m");
    v.field("range_noise_m", &LidarParams::range_noise_m, "std of the range error");
    v.field("mount_position_B", &LidarParams::mount_position_B, "sensor origin in the body frame");
    v.field("non_repetitive", &LidarParams::non_repetitive, "Non-repetitive coverage: every scan shifts the pattern by a low-discrepancy fraction of one beam spacing in azimuth and elevation (golden-ratio and √2 sequences), so successive scans fill the gaps between beams, as Livox-type sensors (e.g. the Mid-360, 360° × 59°) do with their rosette pattern. false: every scan repeats the same beams.");
    v.field("report_no_return", &LidarParams::report_no_return, "Beams without a return come out as points at max_range_m (the convention of drivers that report no-return beams at maximum range). Maps use them to clear free space along the beam without marking an obstacle, which is how open air beyond a tunnel exit becomes known.");
  }
  void validate() const;
};


class Lidar {
 public:
  Lidar(std::shared_ptr<const World> world, const LidarParams& params);
  // Seeds the noise, restarts the scan clock and sizes `scan` for a full scan.
  void reset(std::uint64_t seed, LidarScan* scan);
  int beamCount() const { return static_cast<int>(dirs_B_.cols()); }
  // A scan is taken when t_s reaches the next scan time (rate_hz); otherwise kNotReady and the
  // buffer is left as it was. kInvalidInput for a non-finite state or an unsized buffer.
  Status step(double t_s, const VehicleState& truth, LidarScan* scan) noexcept;
  // Unconditional scan at this state (no rate check).
  Status scanNow(double t_s, const VehicleState& truth, LidarScan* scan) noexcept;

 private:
  std::shared_ptr<const World> world_;
  LidarParams p_;
  Eigen::Matrix3Xd dirs_B_;
  Eigen::VectorXd az_rad_, el_rad_;  // nominal angles of the columns (azimuth) and lines (elevation)
  // cos and sin of this scan's shifted angles: one per column and line, not per beam.
  Eigen::ArrayXd cos_az_, sin_az_, cos_el_, sin_el_;
  double az_step_rad_ = 0.0, el_step_rad_ = 0.0;
  std::uint64_t scan_index_ = 0;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  double next_t_ = 0.0;
};

}  // namespace dapcf
