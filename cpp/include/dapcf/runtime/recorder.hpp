#pragma once
// Flight recorder: telemetry at the supervisor rate, supervisor events, planned trajectories
// and LiDAR map snapshots. Loops append (storage reserved up front for the mission's
// maximum duration, so appends do not allocate in flight); a reader thread (the Python `fly`
// front end writing MCAP) drains what is new while the flight runs, so a crash loses at most
// the last drain period.
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "dapcf/core/types.hpp"
#include "dapcf/model/trajectory.hpp"

namespace dapcf {

struct TelemetryRecord {
  double t_s = kNaN;
  int phase = 0;                      // MissionPhase
  // Ground truth (NaN on a real vehicle).
  Vec3 p_true = nanVec3(), v_true = nanVec3(), w_true = nanVec3();
  Vec4 q_true = nanVec4();
  Vec3 f_true_W = nanVec3(), tau_true_B = nanVec3();
  double clearance_m = kNaN;
  // Estimates and references.
  Vec3 p_est = nanVec3(), v_est = nanVec3();
  Vec4 q_est = nanVec4();
  double position_std_max_m = kNaN;   // the estimator's largest position 1σ (eskf)
  int degenerate_directions = 0;      // position directions the odometry did not constrain
  Vec3 p_ref = nanVec3(), v_ref = nanVec3(), a_ref = nanVec3();
  Vec3 f_hat_W = nanVec3(), tau_hat_B = nanVec3();
  double intensity = kNaN, peak_intensity = kNaN, v_max_m_s = kNaN;
  double tunnel_s_m = kNaN;
  // Commands and solver statistics.
  Vec4 thrust_cmd_N = nanVec4(), rpm_cmd = nanVec4();
  Vec3 w_des_B = nanVec3();
  double collective_N = kNaN;
  double mpc_solve_ms = kNaN;
  int mpc_status = 0, mpc_iterations = 0, controller = 0;  // controller: 0 MDNMPC, 1 fallback
  int rate_loop_status = 0;           // Status of the inner rate loop (fallback: INDI gave way)
  int vehicle_status = 0;             // Status of the vehicle's last step
  double map_distance_m = kNaN;       // planner's map distance at the estimate
};

struct EventRecord {
  double t_s = kNaN;
  std::string source;
  std::string text;
};

struct PlanRecord {
  double t_s = kNaN;
  std::string event;
  int pieces = 0;
  double duration_s = kNaN;
  double v_limit_m_s = kNaN;
  std::vector<Vec3> path_W;        // the trajectory sampled every 50 ms
  std::vector<Vec3> via_points_W;
  // A plan's record: the trajectory sampled every 50 ms.
  static PlanRecord of(double t_s, const std::string& event, int pieces, double v_limit_m_s,
                       const PolynomialTrajectory& trajectory, std::vector<Vec3> via_points_W);
};

struct MapRecord {
  double t_s = kNaN;
  std::vector<Vec3> occupied_W;    // occupied voxel centres
};

class Recorder {
 public:
  explicit Recorder(std::size_t telemetry_capacity = 100000);
  // Capacity of the telemetry store; records beyond it are dropped (and counted).
  void reserve(std::size_t telemetry_capacity);
  std::size_t droppedTelemetry() const;

  void telemetry(const TelemetryRecord& r);
  void event(double t_s, const std::string& source, const std::string& text);
  void plan(PlanRecord r);
  void map(MapRecord r);

  // Everything since the last drain of that stream (the full history stays available).
  std::vector<TelemetryRecord> drainTelemetry();
  std::vector<EventRecord> drainEvents();
  std::vector<PlanRecord> drainPlans();
  std::vector<MapRecord> drainMaps();

  std::vector<TelemetryRecord> telemetryHistory() const;
  std::vector<EventRecord> eventHistory() const;
  std::size_t telemetryCount() const;

 private:
  mutable std::mutex m_;
  std::vector<TelemetryRecord> telemetry_;
  std::vector<EventRecord> events_;
  std::vector<PlanRecord> plans_;
  std::vector<MapRecord> maps_;
  std::size_t dropped_ = 0;
  std::size_t telemetry_read_ = 0, events_read_ = 0, plans_read_ = 0, maps_read_ = 0;
};

}  // namespace dapcf
