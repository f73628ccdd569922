#pragma once
// The flight system's channels: the messages its loops exchange (each written by exactly one
// loop), the mailboxes that carry them, and the two readers that look at all of them at once:
// the supervisor's inputs and the telemetry record. Private to the flight system.
#include <cstdint>
#include <memory>

#include "dapcf/estimation/state_estimator.hpp"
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
};

struct ActiveMsg {
  std::shared_ptr<const PolynomialTrajectory> trajectory;
  MissionPhase phase = MissionPhase::kTakeoff;
  bool planning = false;
  bool use_fallback = false;
  bool emergency = false;
  bool motors_off = false;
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

inline ActiveMsg activeFrom(const SupervisorDecision& d) {
  ActiveMsg a;
  a.trajectory = d.trajectory;
  a.phase = d.phase;
  a.planning = d.planning;
  a.use_fallback = d.use_fallback;
  a.emergency = d.emergency;
  a.motors_off = d.motors_off;
  return a;
}

struct FlightChannels {
  SampleQueue<ImuSample> imu{64};
  SampleQueue<RotorSpeedSample> rpm{32};
  SampleQueue<OdometrySample> odom{16};
  Mailbox<std::shared_ptr<const ScanW>> scan;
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
    for (Committable* c : std::initializer_list<Committable*>{&imu, &rpm, &odom, &scan, &truth, &rotor_cmd, &estimate,
                                                               &state, &rate, &inner, &vmax, &planner, &active})
      e.addChannel(c);
  }
};


struct FlightSite;

// What the readers need besides the channels.
struct ChannelContext {
  const FlightSite* site = nullptr;       // tunnel progress and bounds
  const TunnelGeofence* fence = nullptr;  // null: the world's bounds are the fence
  double planner_hz = 10.0;
  bool stop_requested = false;
};

SupervisorInputs supervisorInputs(double t, const FlightChannels& ch, const ChannelContext& ctx);
TelemetryRecord telemetryRecord(double t, const FlightChannels& ch, const ChannelContext& ctx,
                                const SupervisorDecision& d);

}  // namespace dapcf
