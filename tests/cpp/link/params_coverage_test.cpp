// Every params struct's one description (core/params.hpp) covers all of its members: a member
// the description forgot leaves bytes that no described field occupies.
#include <gtest/gtest.h>

#include "dapcf/core/params.hpp"
#include "dapcf/link/companion_link.hpp"
#include "dapcf/link/external_vehicle.hpp"
#include "dapcf/link/mavlink_sim_vehicle.hpp"
#include "dapcf/planning/voxel_grid.hpp"
#include "dapcf/runtime/flight_params.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {
namespace {

template <class T>
void expectCovered(const char* name) {
  const std::vector<std::string> gaps = undescribedGaps<T>();
  EXPECT_TRUE(gaps.empty()) << name << ": " << (gaps.empty() ? "" : gaps.front());
}

struct Forgetful {
  double a = 1.0;
  int b = 2;
  double c = 3.0;
  template <class V>
  static void describe(V& v) {
    v.field("a", &Forgetful::a, "a");
    v.field("c", &Forgetful::c, "c");
  }
};

TEST(ParamsCoverage, AForgottenMemberIsFound) { EXPECT_FALSE(undescribedGaps<Forgetful>().empty()); }

TEST(ParamsCoverage, EveryDescribedStructIsCovered) {
#define DAPCF_COVERED(T) expectCovered<T>(#T)
  DAPCF_COVERED(VehicleParams);
  DAPCF_COVERED(FlightParams);
  DAPCF_COVERED(LoopRates);
  DAPCF_COVERED(FaultParams);
  DAPCF_COVERED(MissionParams);
  DAPCF_COVERED(TunnelGeofenceParams);
  DAPCF_COVERED(SimulatedVehicleParams);
  DAPCF_COVERED(SimulatorParams);
  DAPCF_COVERED(SensorParams);
  DAPCF_COVERED(ImuParams);
  DAPCF_COVERED(RotorSpeedParams);
  DAPCF_COVERED(OdometryParams);
  DAPCF_COVERED(AeroParams);
  DAPCF_COVERED(WindParams);
  DAPCF_COVERED(LidarParams);
  DAPCF_COVERED(Mid360Params);
  DAPCF_COVERED(LioOdometryParams);
  DAPCF_COVERED(CollisionParams);
  DAPCF_COVERED(ObserverParams);
  DAPCF_COVERED(ButterworthParams);
  DAPCF_COVERED(ForceObserverParams);
  DAPCF_COVERED(TorqueObserverParams);
  DAPCF_COVERED(DisturbanceIntensityParams);
  DAPCF_COVERED(IndiParams);
  DAPCF_COVERED(MdnmpcParams);
  DAPCF_COVERED(MpcParams);
  DAPCF_COVERED(GeometricControllerParams);
  DAPCF_COVERED(PidCascadeParams);
  DAPCF_COVERED(PositionIntegratorParams);
  DAPCF_COVERED(EmergencyDescentParams);
  DAPCF_COVERED(SpeedSchedulerParams);
  DAPCF_COVERED(PlannerParams);
  DAPCF_COVERED(AStarParams);
  DAPCF_COVERED(OmplFrontEndParams);
  DAPCF_COVERED(MincoParams);
  DAPCF_COVERED(CertifierParams);
  DAPCF_COVERED(OccupancyMapParams);
  DAPCF_COVERED(VoxelGridParams);
  DAPCF_COVERED(TunnelSpec);
  DAPCF_COVERED(TunnelPiece);
  DAPCF_COVERED(CorridorSpec);
  DAPCF_COVERED(ProfilePoint);
  DAPCF_COVERED(BoxSpec);
  DAPCF_COVERED(FanSpec);
  DAPCF_COVERED(OpeningSpec);
  DAPCF_COVERED(WallSpec);
  DAPCF_COVERED(RoomSpec);
  DAPCF_COVERED(ExternalVehicleParams);
  DAPCF_COVERED(CompanionLinkParams);
  DAPCF_COVERED(LivoxSdk2Params);
  DAPCF_COVERED(MavlinkSimVehicleParams);
  DAPCF_COVERED(RatePidParams);
#undef DAPCF_COVERED
}

}  // namespace
}  // namespace dapcf
