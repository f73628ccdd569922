#pragma once
// Simulated 3-D LiDAR, two presets (LidarParams::model):
//  - spinning16: a rotating multi-beam grid, 360° × ±30° (180 × 16 = 2880 beams, like a 16-line
//    sensor at 2° azimuth steps), every beam of a scan from one pose (an instantaneous scan);
//  - mid360: a Livox Mid-360 (Mid360Params): 360° × −7°…+52°, 200 000 points/s in 10 Hz frames,
//    every point fired at its own time from the pose the vehicle had then (StateHistory), so a
//    moving vehicle's frame is distorted as a real sweeping sensor's is, and each point carries
//    its time (LidarScan::point_t_s) for deskewing.
// Gaussian range noise, min/max range, seeded. Rays are cast against the World; points come out
// in the body frame B (x forward, y left, z up) of their own time, metres. Buffers are sized in
// reset(); scans write into them and allocate nothing.
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "dapcf/core/status.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {

enum class LidarModel { kSpinning16 = 0, kMid360 = 1 };

// Livox Mid-360 figures. Sources: Livox Mid-360 datasheet / user manual v1.0 (2023-01),
// "Specifications" (FOV, point rate, frame rate, blind zone, range and angular precision,
// detection range), and livox_ros_driver2's MID360 launch default publish_freq = 10 Hz.
struct Mid360Params {
  double points_per_s = 200000.0;   // datasheet: 200 000 points/s (first return)
  double frame_rate_hz = 10.0;      // datasheet "10 Hz (typical)"; livox_ros_driver2 publish_freq
  double fov_up_deg = 52.0;         // datasheet vertical FOV −7°…+52°
  double fov_down_deg = -7.0;
  double min_range_m = 0.1;         // datasheet close-proximity blind zone 0.1 m
  double max_range_m = 40.0;        // datasheet detection range 40 m at 10 % reflectivity
  // Range noise 1σ, linear in range between the datasheet's two figures (≤ 3 cm at 0.2 m,
  // ≤ 2 cm at 10 m, taken at their bounds), held constant outside them (chosen).
  double range_noise_near_m = 0.03;
  double range_noise_near_range_m = 0.2;
  double range_noise_far_m = 0.02;
  double range_noise_far_range_m = 10.0;
  double angular_noise_deg = 0.15;  // datasheet angular precision (1σ) < 0.15°, at its bound
  // Keep every k-th fired point (1 = the real 200 000 points/s). The ray casts cost what
  // docs/perception.md measures; a decimated frame keeps the per-point times of the real one.
  int decimation = 1;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("points_per_s", &Mid360Params::points_per_s, "fired points per second (datasheet 200 000)");
    v.field("frame_rate_hz", &Mid360Params::frame_rate_hz, "frames per second (datasheet 10 Hz typical; livox_ros_driver2 publish_freq)");
    v.field("fov_up_deg", &Mid360Params::fov_up_deg, "highest elevation, deg (datasheet +52°)");
    v.field("fov_down_deg", &Mid360Params::fov_down_deg, "lowest elevation, deg (datasheet −7°)");
    v.field("min_range_m", &Mid360Params::min_range_m, "blind zone: closer returns are dropped, m (datasheet 0.1 m)");
    v.field("max_range_m", &Mid360Params::max_range_m, "detection range, m (datasheet 40 m at 10 % reflectivity)");
    v.field("range_noise_near_m", &Mid360Params::range_noise_near_m, "range noise 1σ at range_noise_near_range_m, m (datasheet ≤ 3 cm at 0.2 m)");
    v.field("range_noise_near_range_m", &Mid360Params::range_noise_near_range_m, "range of the near noise figure, m");
    v.field("range_noise_far_m", &Mid360Params::range_noise_far_m, "range noise 1σ at range_noise_far_range_m, m (datasheet ≤ 2 cm at 10 m); linear in between, constant outside");
    v.field("range_noise_far_range_m", &Mid360Params::range_noise_far_range_m, "range of the far noise figure, m");
    v.field("angular_noise_deg", &Mid360Params::angular_noise_deg, "1σ of each direction angle, deg (datasheet < 0.15°)");
    v.field("decimation", &Mid360Params::decimation, "keep every k-th fired point (1: the real point rate)");
  }
  void validate() const;
  // 1σ range noise at range r (the linear model above).
  double rangeNoise(double r_m) const noexcept;
  // Points one frame keeps (after decimation).
  int pointsPerFrame() const noexcept;
};

struct LidarParams {
  // Which sensor: spinning16 uses the grid fields below (horizontal_beams … range_noise_m);
  // mid360 uses `mid360`. The mount and the two flags at the end apply to both.
  LidarModel model = LidarModel::kSpinning16;
  int horizontal_beams = 180;       // azimuth samples over 360°
  int vertical_beams = 16;          // elevation lines between fov_down_deg and fov_up_deg
  double fov_up_deg = 30.0;
  double fov_down_deg = -30.0;
  double rate_hz = 10.0;
  double min_range_m = 0.1;         // returns closer than this are dropped (own frame)
  double max_range_m = 20.0;
  double range_noise_m = 0.01;      // std of the range error
  Mid360Params mid360;
  Vec3 mount_position_B = Vec3(0.0, 0.0, 0.05);  // sensor origin in the body frame
  // Sensor frame S in the body frame as roll, pitch, yaw (deg, applied z-y-x): (0, 0, 0) is the
  // sensor upright on top, its x forward. With the Mid-360's −7° lower edge, a sensor 0.3 m
  // above a tunnel floor first sees the floor 0.3 / tan 7° ≈ 2.4 m ahead.
  Vec3 mount_rpy_deg = Vec3::Zero();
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
    v.field("model", &LidarParams::model, "sensor preset: spinning16 (the grid fields below) or mid360 (the mid360 fields)");
    v.field("horizontal_beams", &LidarParams::horizontal_beams, "azimuth samples over 360°");
    v.field("vertical_beams", &LidarParams::vertical_beams, "elevation lines between fov_down_deg and fov_up_deg");
    v.field("fov_up_deg", &LidarParams::fov_up_deg, "highest beam elevation, deg");
    v.field("fov_down_deg", &LidarParams::fov_down_deg, "lowest beam elevation (negative: below the horizon), deg");
    v.field("rate_hz", &LidarParams::rate_hz, "scan rate, Hz");
    v.field("min_range_m", &LidarParams::min_range_m, "returns closer than this are dropped (own frame)");
    v.field("max_range_m", &LidarParams::max_range_m, "longest range reported, m");
    v.field("range_noise_m", &LidarParams::range_noise_m, "std of the range error");
    v.field("mid360", &LidarParams::mid360, "Livox Mid-360 figures (model mid360)");
    v.field("mount_position_B", &LidarParams::mount_position_B, "sensor origin in the body frame");
    v.field("mount_rpy_deg", &LidarParams::mount_rpy_deg, "sensor orientation in the body frame: roll, pitch, yaw, deg (z-y-x); 0 = upright, x forward");
    v.field("non_repetitive", &LidarParams::non_repetitive, "Non-repetitive coverage: every scan shifts the pattern by a low-discrepancy fraction of one beam spacing in azimuth and elevation (golden-ratio and √2 sequences), so successive scans fill the gaps between beams, as Livox-type sensors (e.g. the Mid-360, 360° × 59°) do with their rosette pattern. false: every scan repeats the same beams.");
    v.field("report_no_return", &LidarParams::report_no_return, "Beams without a return come out as points at max_range_m (the convention of drivers that report no-return beams at maximum range). Maps use them to clear free space along the beam without marking an obstacle, which is how open air beyond a tunnel exit becomes known.");
  }
  void validate() const;
  // Frames per second and the most points one frame holds, for either model.
  double frameRateHz() const noexcept;
  int maxPoints() const noexcept;
  // Sensor orientation in the body frame (from mount_rpy_deg).
  Mat3 mountRotation() const noexcept;
};

// Preallocated ring of true states, oldest first, for a sweeping sensor: the vehicle pushes one
// per physics step, the LiDAR reads the pose at each point's time. push() drops the oldest when
// full and allocates nothing.
class StateHistory {
 public:
  explicit StateHistory(std::size_t capacity = 2);
  void clear() noexcept { size_ = head_ = 0; }
  std::size_t size() const noexcept { return size_; }
  std::size_t capacity() const noexcept { return t_.size(); }
  // Times must increase; a push at or before the newest time replaces nothing and is ignored.
  void push(double t_s, const VehicleState& s) noexcept;
  double oldestTime() const noexcept;
  double newestTime() const noexcept;
  // State at t: position, velocity and rate linear, attitude slerped between the two entries
  // around t; clamped to the oldest/newest entry outside them. false when empty.
  bool at(double t_s, VehicleState* out) const noexcept;
  // The two entries around t (both the same one when t is outside the history) and their
  // times; false when empty.
  bool bracket(double t_s, const VehicleState** a, const VehicleState** b, double* ta, double* tb) const noexcept;
  // Replaces this history with the entries of src that cover [t0, t1] (one beyond each end
  // when there is one). Fails (false, cleared) when they do not fit.
  bool copyWindow(const StateHistory& src, double t0_s, double t1_s) noexcept;

 private:
  std::size_t index(std::size_t i) const noexcept { return (head_ + i) % t_.size(); }
  std::vector<double> t_;
  std::vector<VehicleState> s_;
  std::size_t head_ = 0, size_ = 0;
};

class Lidar {
 public:
  Lidar(std::shared_ptr<const World> world, const LidarParams& params);
  // Seeds the noise, restarts the scan clock and sizes `scan` for a full scan.
  void reset(std::uint64_t seed, LidarScan* scan);
  // Points one scan can hold (grid: beams; mid360: points per frame after decimation).
  int beamCount() const { return p_.maxPoints(); }
  // A scan is taken when t_s reaches the next scan time (rate_hz); otherwise kNotReady and the
  // buffer is left as it was. kInvalidInput for a non-finite state or an unsized buffer.
  Status step(double t_s, const VehicleState& truth, LidarScan* scan) noexcept;
  // Unconditional scan at this state (no rate check). mid360: a frame ending at t_s with every
  // point from this one state (a vehicle at rest).
  Status scanNow(double t_s, const VehicleState& truth, LidarScan* scan) noexcept;
  // A frame ending at t_s, each point from the state `history` has at its time (spinning16: all
  // from the state at t_s). The history must reach back over the frame (it is clamped).
  Status scanSweep(double t_s, const StateHistory& history, LidarScan* scan) noexcept;
  // Of the last scan, per point: the surface normal of the hit (world frame, facing the sensor)
  // and the range noise 1σ; NaN normal for a no-return point. What an odometry model reads;
  // a real sensor reports neither.
  const Eigen::Matrix3Xd& lastNormalsW() const noexcept { return normals_W_; }
  const Eigen::VectorXd& lastRangeSigma() const noexcept { return sigma_m_; }
  const LidarParams& params() const noexcept { return p_; }

 private:
  Status gridScan(double t_s, const VehicleState& s, LidarScan* scan) noexcept;
  Status mid360Frame(double t_s, const StateHistory* history, const VehicleState* fixed, LidarScan* scan) noexcept;
  // Mid-360 direction of fired point `fired` (index within the frame) in frame `frame`, sensor frame.
  Vec3 mid360Direction(std::uint64_t frame, int fired) const noexcept;
  // The pose at t, from the history segment around t (cached: a frame's points come in time
  // order, a few hundred per physics step) or from `fixed`.
  struct PoseCursor {
    double ta = 1.0, tb = 0.0;  // empty: ta > tb
    Vec3 pa, pb;
    Quat qa, qb;
  };
  bool poseAt(double t, const StateHistory* history, const VehicleState* fixed, PoseCursor* c, Mat3* R, Vec3* p) const noexcept;

  std::shared_ptr<const World> world_;
  LidarParams p_;
  Mat3 R_BS_ = Mat3::Identity();
  Eigen::Matrix3Xd normals_W_;
  Eigen::VectorXd sigma_m_;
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
