#pragma once
// The flying system (issue 7, DESIGN §1): every component composed into fixed-rate loops on
// their own threads, exchanging latest-value mailboxes:
//   vehicle I/O + physics  1 kHz   sensors → queues, rotor command → vehicle, LiDAR scans
//   observers + inner INDI 500 Hz  f̂_ext, τ̂_ext, d, d̂_p; state estimate; rotor commands
//   MDNMPC                 100 Hz  rate command (ω_d, ω̇_d, T) from the active trajectory
//   disturbance risk       100 Hz  v_max(t) from d̂_p (or a fixed speed)
//   supervisor             100 Hz  mission state machine, watchdogs, fallbacks, telemetry
//   planner                10 Hz   plan / re-time / replan on the OctoMap distance field
//   LiDAR (simulated)      10 Hz   ray casts from the true pose, off the 1 kHz physics loop
//   mapping                LiDAR rate  scans → OctoMap + dynamicEDT3D
// The runtime is the only layer with threads and clocks (executor.hpp); components get time
// as an argument. Lockstep runs are bit-reproducible for a seed.
#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "dapcf/control/geometric_controller.hpp"
#include "dapcf/control/indi_rate_loop.hpp"
#include "dapcf/control/mdnmpc.hpp"
#include "dapcf/estimation/dual_loop_observer.hpp"
#include "dapcf/planning/disturbance_aware_planner.hpp"
#include "dapcf/planning/occupancy_map.hpp"
#include "dapcf/planning/speed_scheduler.hpp"
#include "dapcf/runtime/executor.hpp"
#include "dapcf/runtime/geofence.hpp"
#include "dapcf/runtime/mission.hpp"
#include "dapcf/runtime/recorder.hpp"
#include "dapcf/runtime/simulated_vehicle.hpp"

namespace dapcf {

enum class ControllerKind { kMdnmpcIndi = 0, kMdnmpc = 1 };
enum class SpeedPolicy { kAdaptive = 0, kFixed = 1 };

struct LoopRates {
  double vehicle_hz = 1000.0;
  double inner_hz = 500.0;
  double mpc_hz = 100.0;
  double risk_hz = 100.0;
  double supervisor_hz = 100.0;
  double planner_hz = 10.0;
  double mapping_hz = 10.0;
  void validate() const;
};

// Faults injected on purpose, for the supervisor's tests.
struct FaultParams {
  double planner_failure_after_s = -1.0;  // ≥ 0: the planner reports stop-and-hover from then on
  double odometry_nan_after_s = -1.0;     // ≥ 0: odometry samples turn NaN from then on
  void validate() const;
};

struct FlightParams {
  ControllerKind controller = ControllerKind::kMdnmpcIndi;
  SpeedPolicy speed_policy = SpeedPolicy::kAdaptive;
  double fixed_speed_m_s = 0.6;
  ClockMode clock = ClockMode::kLockstep;
  // Real time: SCHED_FIFO base priority of the ≥ 100 Hz loops (rate-monotonic above it) where
  // the system permits it; 0 = default scheduler. Below a MAVLink link's threads (35, 40).
  int realtime_priority = 20;
  std::uint64_t seed = 0;
  LoopRates rates;
  VehicleParams vehicle;
  SimulatedVehicleParams sim;
  ObserverParams observer;
  IndiParams indi;
  MdnmpcParams mpc;
  GeometricControllerParams fallback;
  SpeedSchedulerParams speed;
  // The planner's own λ_t = 100. A larger time weight (500, used before) left L-BFGS stalled
  // at slower partial plans (the final duration then depends on the initial one: 2.2–3.0 s for
  // the same 1.4 m plan), so fixed speed limits above the adaptive one flew no faster.
  // A* detours of at most 1 m: the paper's tunnels bring the vehicle monotonically nearer the
  // goal along their centre line, and while the goal lies beyond the map an unbounded search
  // expands the whole mapped tunnel behind the vehicle (2 000 → 5 400 cells over a curved
  // flight); a search that does not reach a traversable goal inside the bound, or makes no
  // progress, is repeated without it.
  PlannerParams planner = [] {
    PlannerParams p;
    p.astar.max_detour_m = 1.0;
    return p;
  }();
  // Flights clear free space 2 m along each beam (the planner needs ≈ 2 s of look-ahead at
  // tunnel speeds) and keep distances up to 0.6 m (A*'s preferred clearance; the certificate
  // needs 0.2 m): longer carving and a farther-reaching distance field cost map-update time for
  // no gain in a 0.6 m tunnel. A 0.5 log-odds hysteresis keeps the ≈ 100 wall voxels per scan
  // that 1 cm range noise and grazing beams move around p = 0.5 from flipping the distance
  // field, each flip re-running a distance wave (sloped tunnel, seed 0: mapping loop 8.4 →
  // 5.9 ms per scan); a voxel saturated free still turns occupied after three returns.
  // New free space enters the distance field every second scan (up to 0.1 s late; obstacles
  // at every scan): the 2880-beam pattern leaves gaps that the next scan fills, and each gap
  // committed as an obstacle costs a distance wave when it clears (sloped, seed 0: mapping
  // −16 % of its instructions under callgrind, −18 % of its CPU time; three scans: another
  // −12 %, but slower plans).
  OccupancyMapParams map = [] {
    OccupancyMapParams m;
    m.max_range_m = 2.0;
    m.max_distance_m = 0.6;
    m.hysteresis_log_odds = 0.5;
    m.free_space_commit_scans = 2;
    return m;
  }();
  // Map bounds from the world (its bounding box with start and goal, grown by the margin)
  // instead of map.bounds_*: the distance field costs grow with the mapped volume.
  bool map_bounds_from_world = true;
  double map_margin_m = 0.5;
  // Tunnel missions: the planner's map carries the mission geofence (geofence.hpp).
  bool geofence_enabled = true;
  // ... and scans map only the geofenced volume (the planner treats the rest as an obstacle
  // anyway): carving the open hall around a tunnel costs distance-field time for nothing.
  bool map_geofence_only = true;
  TunnelGeofenceParams geofence;
  MissionParams mission;
  FaultParams faults;
  void validate() const;
};

struct LoopSummary {
  std::string name;
  double rate_hz = 0.0;
  std::uint64_t steps = 0;
  std::uint64_t deadline_misses = 0;
  double mean_latency_ms = 0.0;
  double max_latency_ms = 0.0;
};

struct FlightSummary {
  bool success = false;
  bool collided = false;
  bool reached_goal = false;
  bool aborted = false;
  std::string reason;              // why the flight ended
  double duration_s = kNaN;        // tunnel traverse (entry → exit) or trajectory duration
  double avg_speed_m_s = kNaN;
  double max_speed_m_s = kNaN;
  double avg_disturbance = kNaN;   // mean of d(t) over the traverse
  double min_clearance_m = kNaN;
  double tracking_rmse_m = kNaN;
  double max_tracking_error_m = kNaN;
  double max_velocity_error_m_s = kNaN;
  std::uint64_t deadline_misses = 0;
  double realtime_factor = kNaN;   // simulated over wall seconds
  double flight_time_s = kNaN;     // simulated seconds flown
  double wall_time_s = kNaN;
  int replans = 0;
  std::vector<LoopSummary> loops;
};

class FlightSystem {
 public:
  // A tunnel mission through `world`, or (MissionKind::kTrajectory) a user trajectory given by
  // setTrajectory() started at `initial` hover. Throws ConfigError for bad parameters.
  FlightSystem(std::shared_ptr<const World> world, const FlightParams& params);
  // Flies `vehicle` (e.g. a flight controller over MAVLink) instead of the built-in simulator;
  // `world` still gives the mission geometry. Such a vehicle has no ground truth.
  FlightSystem(std::shared_ptr<const World> world, const FlightParams& params,
               std::shared_ptr<VehicleInterface> vehicle);
  ~FlightSystem();

  // For MissionKind::kTrajectory: the trajectory to follow (absolute times from 0) and the
  // initial hover position (the trajectory's first point when omitted).
  void setTrajectory(const PolynomialTrajectory& trajectory);
  // Extra simulated effects on top of the world (pushes, wind).
  void addEffect(std::shared_ptr<ExternalEffect> effect);

  // Runs the whole mission; blocks. Always returns a summary (a failed flight included).
  FlightSummary run();
  // Non-blocking variant: start() runs the mission on a background thread; finished() tells
  // when it is over; wait() joins and returns the summary.
  void start();
  bool finished() const { return finished_.load(); }
  FlightSummary wait();
  void requestStop() { stop_requested_.store(true); }

  Recorder& recorder() { return recorder_; }
  const FlightParams& params() const { return p_; }
  const MissionGeometry& geometry() const { return geometry_; }
  const World& world() const { return *world_; }
  // Occupied voxel centres of the current map (for logs); takes the map lock.
  std::vector<Vec3> mapPoints() const;

 private:
  struct Channels;
  struct Shared;
  void build();
  void vehicleStep(double t);
  void innerStep(double t);
  void mpcStep(double t);
  void riskStep(double t);
  void supervisorStep(double t);
  void plannerStep(double t);
  void mappingStep(double t);
  void lidarStep(double t);
  void publishScan(const LidarScan& scan);
  FlightSummary summarize();
  void setPhase(double t, MissionPhase phase, const std::string& reason);

  std::shared_ptr<const World> world_;
  FlightParams p_;
  std::shared_ptr<VehicleInterface> external_vehicle_;
  MissionGeometry geometry_;
  PolynomialTrajectory user_trajectory_;
  std::vector<std::shared_ptr<ExternalEffect>> extra_effects_;
  Recorder recorder_;
  std::unique_ptr<Channels> ch_;
  std::unique_ptr<Shared> s_;
  std::unique_ptr<Executor> exec_;
  std::thread bg_;
  std::atomic<bool> finished_{false};
  std::atomic<bool> stop_requested_{false};
  FlightSummary result_;
  std::exception_ptr bg_error_;
};

}  // namespace dapcf
