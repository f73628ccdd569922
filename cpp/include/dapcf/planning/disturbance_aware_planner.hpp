#pragma once
// The disturbance-aware planner (paper §III-C): front end (A* or OMPL) → MINCO back end →
// dense certificate, with the paper's replanning rules:
//  - v_max (from the speed scheduler, eq. (v_max)) changed by more than retime_threshold_m_s:
//    re-time the remaining trajectory keeping its topology — the MINCO problem is warm-started
//    with the remaining via-points of the current trajectory and durations scaled by
//    v_old/v_new; the front end is not run;
//  - the map changed and the remaining trajectory no longer keeps its clearance (intersects
//    newly mapped obstacles or leaves known free space): replan front and back end (the paper's
//    collision-triggered replan);
//  - a partial plan (it stops short of the goal, at the edge of the mapped free space) is
//    extended by a replan once less than extend_partial_within_s of it remains and the map has
//    grown since it was planned — not on every map change, which would replan at the LiDAR
//    rate and make planner noise as large as the policy effects measured with it;
//  - on failure keep the last certified trajectory while its remainder is still clear, else
//    report stop-and-hover (PlannerEvent::kStopAndHover, Status::kInfeasible) to the supervisor.
// Every replan starts at the current reference state (p, v, a) at time t, so the reference
// never jumps. Near the start the speed limit holds the current speed for 0.25 s, then ramps
// down to v_max at a_max/2, so
// that a lower v_max can be certified from a faster state.
// Planning is a set-up-rate activity (runs at the LiDAR/disturbance rate, not in the 1 kHz
// loop); its solvers allocate.
#include <memory>

#include "dapcf/planning/astar.hpp"
#include "dapcf/planning/minco.hpp"
#include "dapcf/planning/ompl_front_end.hpp"
#include "dapcf/planning/trajectory_certifier.hpp"

namespace dapcf {

enum class FrontEndKind : std::uint8_t { kAStar = 0, kOmpl = 1 };

enum class PlannerEvent : std::uint8_t {
  kNone = 0,       // nothing to do, current trajectory kept
  kPlanned,        // plan() succeeded
  kRetimed,        // v_max change: re-timed with the same via-points
  kReplanned,      // map change: front end + back end
  kKeptLast,       // (re)planning failed, last certified trajectory still clear and kept
  kStopAndHover,   // no certified trajectory that is safe: the supervisor must stop and hover
};
const char* toString(PlannerEvent e);

struct PlannerParams {
  FrontEndKind front_end = FrontEndKind::kAStar;
  AStarParams astar;
  OmplFrontEndParams ompl;
  MincoParams minco;
  CertifierParams certifier;
  double retime_threshold_m_s = 0.08;
  double initial_speed_fraction = 0.8;  // initial durations: length / (fraction · v_max)
  double min_piece_duration_s = 0.08;
  int max_attempts = 3;                 // back-end attempts: 2nd stiffer J_d, J_c; 3rd also 2x pieces
  double goal_tolerance_m = 0.05;
  // Extend a partial plan when less than this remains (ours: the rest-to-rest end of a partial
  // plan brakes from v_nom = 1.05 m/s at a_max/2 = 1 m/s² over ≈ 1.05 s; 1.5 s replans before
  // the braking starts; docs/planning.md sweeps it). +inf: extend on every map change.
  double extend_partial_within_s = 1.5;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("front_end", &PlannerParams::front_end, "path search: A* or OMPL");
    v.field("astar", &PlannerParams::astar, "A* front end");
    v.field("ompl", &PlannerParams::ompl, "OMPL front end");
    v.field("minco", &PlannerParams::minco, "MINCO back end");
    v.field("certifier", &PlannerParams::certifier, "dense trajectory certificate");
    v.field("retime_threshold_m_s", &PlannerParams::retime_threshold_m_s, "a v_max change larger than this re-times the trajectory, m/s");
    v.field("initial_speed_fraction", &PlannerParams::initial_speed_fraction, "initial durations: length / (fraction · v_max)");
    v.field("min_piece_duration_s", &PlannerParams::min_piece_duration_s, "shortest trajectory piece, s");
    v.field("max_attempts", &PlannerParams::max_attempts, "back-end attempts: 2nd stiffer J_d, J_c; 3rd also 2x pieces");
    v.field("goal_tolerance_m", &PlannerParams::goal_tolerance_m, "a plan ending this near the goal reaches it, m");
    v.field("extend_partial_within_s", &PlannerParams::extend_partial_within_s, "a partial plan (short of the goal) is extended by a replan once less than this remains and the map has grown since it was planned (the rest-to-rest end brakes from v_nom = 1.05 m/s at a_max/2 over ≈ 1.05 s), s; +inf: on every map change");
  }
  void validate() const;
};

struct PlannerOutput {
  PlannerEvent event = PlannerEvent::kNone;
  Status status = Status::kNotReady;
  double t_s = kNaN;
  bool reaches_goal = false;  // the current trajectory ends at the goal (not a partial plan)
  int pieces = 0;
  int attempts = 0;
  MincoInfo minco;
  CertificateReport certificate;
  FrontEndResult front_end;
  // Which stage a failed (re)plan or retime stopped at: "front end" (no traversable path),
  // "MINCO" (the optimiser failed) or the certificate's failure ("clearance", "speed", ...);
  // "" when nothing failed.
  const char* failed_stage = "";
};

class DisturbanceAwarePlanner {
 public:
  explicit DisturbanceAwarePlanner(const PlannerParams& params = PlannerParams());
  ~DisturbanceAwarePlanner();
  void reset(const PlannerParams& params);
  const PlannerParams& params() const { return params_; }

  // Full plan from the reference state at time t to the goal under the speed limit v_max.
  Status plan(double t_s, const BoundaryState& start, const Vec3& goal_W, double v_max_m_s, const ObstacleMap& map,
              PlannerOutput* out);
  // Replanning rules (see above); `current` is the reference state at t (normally the current
  // trajectory sampled at t).
  Status step(double t_s, const BoundaryState& current, double v_max_m_s, bool map_changed, const ObstacleMap& map,
              PlannerOutput* out);

  bool hasTrajectory() const { return !traj_.empty(); }
  const PolynomialTrajectory& trajectory() const { return traj_; }
  double plannedSpeedLimit() const { return v_plan_; }
  const Vec3& goal() const { return goal_; }
  bool stopAndHover() const { return stop_; }
  // Via-points (junctions) of the current trajectory, W frame.
  std::vector<Vec3> viaPoints() const;

 private:
  Status backEnd(double t_s, const BoundaryState& start, std::vector<Vec3> points, const Eigen::VectorXd* T0_in,
                 double v_max, const ObstacleMap& map, PlannerOutput* out, PolynomialTrajectory* result);
  Status replan(double t_s, const BoundaryState& start, double v_max, const ObstacleMap& map, PlannerOutput* out,
                PlannerEvent success_event);
  Status retime(double t_s, const BoundaryState& start, double v_max, const ObstacleMap& map, PlannerOutput* out);
  Status fallback(double t_s, const ObstacleMap& map, PlannerOutput* out);
  KinematicLimits limitsFor(const BoundaryState& start, double v_max) const;

  PlannerParams params_;
  AStarFrontEnd astar_;
  std::unique_ptr<OmplFrontEnd> ompl_;
  MincoOptimizer minco_;
  TrajectoryCertifier certifier_;
  PolynomialTrajectory traj_;
  KinematicLimits traj_limits_;
  Vec3 goal_ = nanVec3();
  bool map_grew_ = false;  // the map changed since the current plan was made
  double v_plan_ = kNaN;
  bool reaches_goal_ = false;
  bool stop_ = false;
};

}  // namespace dapcf
