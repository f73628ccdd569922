#pragma once
// The flight's figures from its telemetry, as a pure function (DESIGN §4.12): one
// implementation for the flight summary, the experiments and the baselines.
//   tracking   e = ‖p_true − p_ref‖ and ‖v_true − v_ref‖ over the tracked samples: every
//              airborne sample of a tunnel mission (not landed, aborted or in the emergency
//              descent), or the samples inside [t0, t1] of a trajectory mission;
//              RMSE, mean, standard deviation and maximum;
//   traverse   tunnel missions: from the first sample with s ≥ 0 (entry) to the first with
//              s ≥ L (exit) along the corridor (the paper's Table III duration); speed ‖v_true‖
//              and disturbance d(t) averaged over the samples in between, and the speed limit
//              v_max the planner was given there (minimum and mean: how far the risk function
//              brought the limit down);
//   clearance  the minimum of the recorded (exact narrow-phase) clearance: tunnel missions over
//              the samples inside the tunnel (true position at 0 ≤ s ≤ L), with take-off,
//              approach and landing as a separate figure; trajectory missions over the whole
//              flight. Also the minimum of the planner's map distance at the estimate while
//              flying the mission (approach, traverse, exit);
//   split      the tracking error split into its vertical part |e_z| and its lateral part: the
//              horizontal error across the reference's horizontal direction of travel (the
//              whole horizontal error where the reference moves slower than 5 cm/s
//              horizontally, e.g. in a hover); RMS and maximum of each. In a tunnel the lateral
//              part is what brings the vehicle towards the side walls, the vertical part
//              towards the floor or the ceiling;
//   exit       tunnel missions: the time from the flight's start (t = 0) to the tunnel exit;
//   odometry   the state estimate's position error ‖p_est − p_true‖ over the tracked samples
//              (RMS and maximum), and the share of them with a degenerate odometry direction.
#include <cstdint>
#include <vector>

#include <string>

#include "dapcf/runtime/executor.hpp"
#include "dapcf/runtime/recorder.hpp"

namespace dapcf {

struct MetricsWindow {
  bool tunnel = true;
  double tunnel_length_m = kNaN;  // tunnel missions
  double t0_s = kNaN, t1_s = kNaN;  // trajectory missions: the measured span
};

struct FlightMetrics {
  bool traversed = false;          // tunnel: the exit was reached
  double t_entry_s = kNaN, t_exit_s = kNaN;
  double duration_s = kNaN;        // traverse (tunnel) or t1 − t0 (trajectory)
  double avg_speed_m_s = kNaN, max_speed_m_s = kNaN;
  double avg_disturbance = kNaN;
  double v_max_min_m_s = kNaN, v_max_mean_m_s = kNaN;  // the speed limit over the traverse
  double min_clearance_m = kNaN;          // in the tunnel (tunnel) or the whole flight
  double min_clearance_outside_m = kNaN;  // tunnel: take-off, approach, exit and landing
  double min_map_distance_m = kNaN;
  double tracking_rmse_m = kNaN, mean_tracking_error_m = kNaN, std_tracking_error_m = kNaN;
  double max_tracking_error_m = kNaN, max_velocity_error_m_s = kNaN;
  double lateral_error_rms_m = kNaN, lateral_error_max_m = kNaN;
  double vertical_error_rms_m = kNaN, vertical_error_max_m = kNaN;
  double time_to_exit_s = kNaN;    // tunnel: flight start → exit
  std::uint64_t tracked_samples = 0;
  double odometry_error_rms_m = kNaN, odometry_error_max_m = kNaN;
  double degenerate_time_fraction = kNaN;
};

FlightMetrics summarize(const std::vector<TelemetryRecord>& telemetry, const MetricsWindow& window);

// A flight's outcome (the supervisor's) and figures (summarize()), as fly prints it.
struct FlightSummary {
  bool success = false;
  bool collided = false;
  bool reached_goal = false;
  bool aborted = false;
  bool refused = false;            // a passage the planner rejected was refused safely
  std::string reason;              // why the flight ended
  double duration_s = kNaN;        // tunnel traverse (entry → exit) or trajectory duration
  double avg_speed_m_s = kNaN;
  double max_speed_m_s = kNaN;
  double avg_disturbance = kNaN;   // mean of d(t) over the traverse
  double v_max_min_m_s = kNaN;     // the planner's speed limit over the traverse: minimum …
  double v_max_mean_m_s = kNaN;    // … and mean
  double min_clearance_m = kNaN;   // exact; tunnel missions: inside the tunnel only
  double min_clearance_outside_m = kNaN;  // tunnel missions: outside it (take-off, landing)
  double min_map_distance_m = kNaN;  // planner's map distance at the estimate, mission legs
  double tracking_rmse_m = kNaN;
  double max_tracking_error_m = kNaN;
  double max_velocity_error_m_s = kNaN;
  double lateral_error_rms_m = kNaN, lateral_error_max_m = kNaN;    // across the direction of travel
  double vertical_error_rms_m = kNaN, vertical_error_max_m = kNaN;
  double time_to_exit_s = kNaN;    // tunnel missions: flight start → tunnel exit
  double odometry_error_rms_m = kNaN;   // state estimate vs truth, position (simulated flights)
  double odometry_error_max_m = kNaN;
  double degenerate_time_fraction = kNaN;  // share of the tracked samples with a degenerate direction
  std::uint64_t deadline_misses = 0;
  double realtime_factor = kNaN;   // simulated over wall seconds
  double flight_time_s = kNaN;     // simulated seconds flown
  double wall_time_s = kNaN;
  int replans = 0;
  std::vector<LoopSummary> loops;
  void setFigures(const FlightMetrics& m);  // the figures of the flight's telemetry
};

}  // namespace dapcf
