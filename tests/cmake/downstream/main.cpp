// Uses an installed header and a compiled function of the model layer: hover thrust of the
// default vehicle, m g, printed so that the test can compare it with the parameters.
#include <cstdio>

#include "dapcf/model/trajectory.hpp"
#include "dapcf/model/vehicle_params.hpp"

int main() {
  const dapcf::VehicleParams v;
  const dapcf::PolynomialTrajectory traj = dapcf::restToRest(dapcf::Vec3(0, 0, 1), dapcf::Vec3(2, 0, 1), 2.0, 0.0, 0.0);
  std::printf("mass_kg=%.6f end_x=%.6f\n", v.mass_kg, traj.sample(traj.endTime()).p.x());
  return 0;
}
