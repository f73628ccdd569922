#pragma once
// Differential flatness of the model of dynamics.hpp, including rotor drag: from position
// derivatives up to snap and yaw, the reference attitude, body rates and their derivatives,
// collective thrust and rotor thrusts (Mellinger & Kumar 2011; drag as in Faessler et al.,
// RA-L 2018). Yaw convention: heading x_C = [cos ψ, sin ψ, 0], y_B ∝ z_B × x_C.
#include "dapcf/model/allocation.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

class DifferentialFlatness {
 public:
  explicit DifferentialFlatness(const VehicleParams& params);

  // f_ext_W (an estimate held constant, as in the NMPC) is added to the force balance so that
  // the reference thrust accounts for it. Returns false for non-finite input or a thrust
  // direction that degenerates (commanded free fall).
  bool compute(const FlatOutput& flat, ReferenceState* out, const Vec3& f_ext_W = Vec3::Zero()) const noexcept;

 private:
  VehicleParams params_;
  Allocation alloc_;
};

}  // namespace dapcf
