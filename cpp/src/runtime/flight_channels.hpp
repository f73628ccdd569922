#pragma once
// The flight system's channels: the messages its loops exchange (each written by exactly one
// loop), the mailboxes that carry them, the state each loop owns, and the two readers that look
// at all of them at once: the supervisor's inputs and the telemetry record. Private to the
// flight system.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>

#include <array>
#include <mutex>

#include "dapcf/control/emergency_descent.hpp"
#include "dapcf/control/geometric_controller.hpp"
#include "dapcf/control/indi_rate_loop.hpp"
#include "dapcf/control/mdnmpc.hpp"
#include "dapcf/estimation/dual_loop_observer.hpp"
#include "dapcf/estimation/pose_history.hpp"
#include "dapcf/estimation/state_estimator.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/planning/occupancy_map.hpp"
#include "dapcf/runtime/flight_params.hpp"
#include "dapcf/runtime/flight_site.hpp"
#include "dapcf/model/trajectory.hpp"
#include "dapcf/planning/disturbance_aware_planner.hpp"
#include "dapcf/planning/speed_scheduler.hpp"
#include "dapcf/runtime/executor.hpp"
#include "dapcf/runtime/geofence.hpp"
#include "dapcf/runtime/mailbox.hpp"
#include "dapcf/runtime/recorder.hpp"
#include "dapcf/runtime/supervisor.hpp"
#include "dapcf/runtime/vehicle_interface.hpp"

namespace dapcf {


struct StateMsg {
  StateEstimate est;
  bool valid = false;  // every stream fresh and finite
  bool odometry_jumped = false;  // the newest odometry sample was refused as a jump
  bool imu_saturated = false;    // the newest IMU sample was at full scale (dropped)
};

struct RateMsg {
  RateCommand rate;
  bool from_fallback = false;
  Status status = Status::kNotReady;
  double solve_ms = kNaN;
  int iterations = 0;
};

struct InnerMsg {
  Status rate_loop = Status::kNotReady;  // kFallback: INDI gave way to pass-through
};

struct TruthMsg {
  double t_s = kNaN;
  Status vehicle_status = Status::kOk;
  VehicleState state;
  TrueDisturbance disturbance;
  double clearance_m = kNaN;
  bool collided = false;
  CollisionReport contact;
  bool has_truth = false;
};

struct PlannerMsg {
  PlannerReport report;
  double map_distance_m = kNaN;  // at the estimate when the planner last ran
  Vec3 away_W = nanVec3();
  double map_t_s = kNaN;
  // Path length of the planner's trajectory still ahead when it is partial (ends at the edge of
  // the mapped free space); +inf when it reaches the goal. The perception speed term reads it.
  double free_ahead_m = kNaN;
};

struct ActiveMsg {
  std::shared_ptr<const PolynomialTrajectory> trajectory;
  MissionPhase phase = MissionPhase::kTakeoff;
  bool planning = false;
  bool use_fallback = false;
  bool emergency = false;
  bool motors_off = false;
  bool level_trim = false;
};

struct ScanW {
  double t_s = kNaN;
  Vec3 origin_W = nanVec3();
  Vec3 body_W = nanVec3();  // vehicle position at the scan
  Eigen::Matrix3Xd points_W;
  int count = 0;
};

inline BoundaryState boundaryOf(const FlatOutput& f) {
  BoundaryState b;
  b.p_W = f.p;
  b.v_W = f.v;
  b.a_W = f.a;
  return b;
}

// Path length of `tr` from t to its end (+inf when it reaches the goal: nothing to stop for),
// summed over chords of 20 ms (2 cm at 1 m/s); planner rate, not the hot path.
inline double remainingPathLength(const PolynomialTrajectory& tr, double t, bool reaches_goal) {
  if (reaches_goal) return std::numeric_limits<double>::infinity();
  const double t0 = std::max(t, tr.startTime()), t1 = tr.endTime();
  if (!(t1 > t0)) return 0.0;
  const int n = std::clamp(static_cast<int>((t1 - t0) / 0.02), 8, 2000);
  double len = 0.0;
  Vec3 prev = tr.sample(t0).p;
  for (int i = 1; i <= n; ++i) {
    const Vec3 p = tr.sample(t0 + (t1 - t0) * i / n).p;
    len += (p - prev).norm();
    prev = p;
  }
  return len;
}

inline ActiveMsg activeFrom(const SupervisorDecision& d) {
  ActiveMsg a;
  a.trajectory = d.trajectory;
  a.phase = d.phase;
  a.planning = d.planning;
  a.use_fallback = d.use_fallback;
  a.emergency = d.emergency;
  a.motors_off = d.motors_off;
  a.level_trim = d.level_trim;
  return a;
}

struct FlightChannels {
  SampleQueue<ImuSample> imu{64};
  SampleQueue<RotorSpeedSample> rpm{32};
  SampleQueue<OdometrySample> odom{16};
  // The inner loop's estimated poses (and revisions of recent ones after a delayed odometry
  // update) for deskewing the LiDAR frames: 500 Hz, drained at each scan (10 Hz) with margin.
  SampleQueue<StampedPose> poses{1024};
  Mailbox<std::shared_ptr<const ScanW>> scan;
  Mailbox<double> scan_t{kNaN};  // stamp of the newest registered scan (the supervisor's LiDAR watchdog)
  Mailbox<TruthMsg> truth;
  Mailbox<RotorCommand> rotor_cmd;
  Mailbox<DisturbanceEstimate> estimate;
  Mailbox<StateMsg> state;
  Mailbox<RateMsg> rate;
  Mailbox<InnerMsg> inner;
  Mailbox<SpeedLimit> vmax;
  Mailbox<PlannerMsg> planner;
  Mailbox<ActiveMsg> active;

  void registerAll(Executor& e) {
    for (Committable* c : std::initializer_list<Committable*>{&imu, &rpm, &odom, &poses, &scan, &scan_t, &truth, &rotor_cmd, &estimate,
                                                               &state, &rate, &inner, &vmax, &planner, &active})
      e.addChannel(c);
  }
};


struct FlightSite;

// State owned by the loops (each block is touched by one loop only, except the map, which the
// mapping and planner loops share under map_m).
struct FlightLoopState {
  // vehicle loop
  std::shared_ptr<VehicleInterface> vehicle;
  std::array<std::shared_ptr<ScanW>, 3> scan_pool;
  // vehicle or LiDAR loop (whichever publishes scans): the estimated poses scans are deskewed by
  std::unique_ptr<PoseHistory> scan_poses;
  // LiDAR loop
  LidarScan lidar_scan;
  // inner loop
  std::unique_ptr<Allocation> alloc;
  std::unique_ptr<DualLoopObserver> observer;
  bool level_trim_started = false;  // the observer's level trim was started (once per flight)
  std::unique_ptr<StateEstimator> estimator;
  std::unique_ptr<PoseHistory> pose_log;  // the poses sent, to revise them after a delayed update
  double pose_revised_t = kNaN;           // the filter update they were last revised for
  std::unique_ptr<IndiRateLoop> indi;
  std::unique_ptr<IndiRateLoop> passthrough;
  std::unique_ptr<EmergencyDescent> emergency;
  // what the emergency law may still use: the newest usable IMU and odometry samples and the
  // last valid estimate
  ImuSample last_imu;
  OdometrySample last_odom;
  bool odom_jumped = false;
  OdometrySample jumped_odom;  // the newest sample refused as a jump: its velocity and attitude still hold
  bool imu_saturated = false;
  VehicleState last_valid_state;
  Vec3 last_f_ext_W = Vec3::Zero();  // the observer's force estimate at the last valid estimate
  // The accelerometer against odometry while both are good: Δv the IMU integrated since the
  // last accepted odometry sample, and the low-passed excess (an IMU misalignment or bias
  // reads as a steady acceleration that dead reckoning would integrate into a drift).
  Vec3 imu_dv_W = Vec3::Zero();
  Vec3 accel_bias_W = Vec3::Zero();
  OdometrySample bias_odom;
  // mpc loop
  std::unique_ptr<Mdnmpc> mpc;
  bool mpc_after_emergency = false;
  std::unique_ptr<GeometricController> fallback;
  // the baselines (FlightParams::controller): their controller and, for the PID cascade, its
  // rate loop in the inner loop
  std::unique_ptr<GeometricController> se3;
  std::unique_ptr<PidCascade> pid;
  std::unique_ptr<PidRateLoop> pid_rate;
  std::unique_ptr<PositionIntegrator> integrator;
  Status baseline_status = Status::kOk;
  // risk loop
  std::unique_ptr<SpeedScheduler> scheduler;
  // planner loop
  std::unique_ptr<DisturbanceAwarePlanner> planner;
  bool planned = false;
  std::uint64_t map_revision_seen = 0;
  std::uint64_t plan_count = 0;
  // mapping loop
  mutable std::mutex map_m;
  std::unique_ptr<OccupancyMap> map;
  std::unique_ptr<TunnelGeofence> fence;
  std::unique_ptr<GeofencedMap> fenced_map;
  const ObstacleMap& planningMap() const { return fenced_map ? static_cast<const ObstacleMap&>(*fenced_map) : *map; }
  std::uint64_t scan_seq_seen = 0;
  double last_map_snapshot_t = -1e9;
  // supervisor loop
  std::unique_ptr<Supervisor> supervisor;
};

// What the readers need besides the channels.
struct ChannelContext {
  const FlightSite* site = nullptr;       // tunnel progress and bounds
  const TunnelGeofence* fence = nullptr;  // null: the world's bounds are the fence
  double planner_hz = 10.0;
  double gravity_m_s2 = 9.81;             // the vehicle's (tilt → acceleration)
  bool stop_requested = false;
};

// The occupancy map, bounded by the site (and the mission's start and goal) and fenced by the
// mission geofence, with the volume around the take-off point that the operator declares clear
// set free (the LiDAR cannot see below its field of view around itself). Returns that volume
// (empty when none is declared). A tunnel mission's goal area (MissionParams::
// goal_free_half_width_m), which the operator declares clear as well, is set free and returned
// in goal_area (empty when none is declared).
Eigen::AlignedBox3d buildFlightMap(FlightLoopState& s, const FlightParams& p, const MissionGeometry& g,
                                   const FlightSite& site, GoalArea* goal_area);

SupervisorInputs supervisorInputs(double t, const FlightChannels& ch, const ChannelContext& ctx);
TelemetryRecord telemetryRecord(double t, const FlightChannels& ch, const ChannelContext& ctx,
                                const SupervisorDecision& d);

}  // namespace dapcf
