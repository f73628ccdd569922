// dapcf._core: the MDNMPC (control layer): OCP params, the controller component, the OCP's
// cost for scoring, and the closed-loop benchmark problems of bench/mpc_scenarios.hpp.
#include <memory>

#include "../bench/mpc_scenarios.hpp"
#include "dapcf/control/mdnmpc.hpp"
#include "dapcf/control/mpc_solver.hpp"
#include "params_binding.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace dapcf;

namespace {

Eigen::MatrixXd stack(const std::vector<StateVector>& v) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(v.size()), kNx);
  for (std::size_t i = 0; i < v.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
  return m;
}
Eigen::MatrixXd stack(const std::vector<InputVector>& v) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(v.size()), kNu);
  for (std::size_t i = 0; i < v.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
  return m;
}

py::dict closedLoop(const std::string& scenario, const MdnmpcParams& params, const VehicleParams& vehicle,
                    double rate_hz, const Vec3& f_plant_W, bool feed_force) {
  mpc_scenarios::ClosedLoopResult r;
  {
    py::gil_scoped_release release;
    SimulatorParams sp;
    sp.sensors_enabled = false;
    Simulator sim(vehicle, sp);
    if (f_plant_W.squaredNorm() > 0.0) sim.addEffect(std::make_shared<ConstantWrenchEffect>(f_plant_W, Vec3::Zero()));
    Mdnmpc mpc(vehicle, params);
    const auto sc = mpc_scenarios::make(scenario, vehicle);
    r = mpc_scenarios::run(mpc, sim, sc, rate_hz, feed_force ? f_plant_W : Vec3::Zero());
  }
  const auto n = static_cast<Eigen::Index>(r.t_s.size());
  Eigen::MatrixXd p(n, 3), pr(n, 3), u(n, 4);
  for (Eigen::Index i = 0; i < n; ++i) {
    p.row(i) = r.p_W[i].transpose();
    pr.row(i) = r.p_ref_W[i].transpose();
    u.row(i) = r.u_N[i].transpose();
  }
  py::dict d;
  d["t_s"] = Eigen::Map<const Eigen::VectorXd>(r.t_s.data(), n).eval();
  d["p_W"] = p;
  d["p_ref_W"] = pr;
  d["u_N"] = u;
  d["solve_ms"] = Eigen::Map<const Eigen::VectorXd>(r.solve_ms.data(), n).eval();
  d["closed_loop_cost"] = r.closed_loop_cost;
  d["fails"] = r.fails;
  d["rmse_m"] = r.rmse_m;
  d["max_error_m"] = r.max_error_m;
  d["bounds_ok"] = r.bounds_ok;
  return d;
}

}  // namespace

DAPCF_BINDING(45, control_mpc) {
  bindParams<MpcParams>(m, "MpcParams", "MDNMPC optimal control problem (paper §III-B, Table II)");

  bindParams<MdnmpcParams>(m, "MdnmpcParams", "MDNMPC controller component");

  py::class_<MdnmpcOutput>(m, "MdnmpcOutput")
      .def(py::init<>())
      .def_readonly("t_s", &MdnmpcOutput::t_s)
      .def_readonly("thrust_N", &MdnmpcOutput::thrust_N)
      .def_readonly("rate", &MdnmpcOutput::rate)
      .def_readonly("solver_status", &MdnmpcOutput::solver_status)
      .def_readonly("iterations", &MdnmpcOutput::iterations)
      .def_readonly("qp_iterations", &MdnmpcOutput::qp_iterations)
      .def_readonly("fallback_steps", &MdnmpcOutput::fallback_steps)
      .def_readonly("cost", &MdnmpcOutput::cost)
      .def_readonly("solve_time_ms", &MdnmpcOutput::solve_time_ms)
      .def_readonly("preparation_time_ms", &MdnmpcOutput::preparation_time_ms)
      .def_readonly("feedback_time_ms", &MdnmpcOutput::feedback_time_ms);

  py::class_<Mdnmpc>(m, "Mdnmpc", "Motor-dynamics NMPC with a solver back end chosen by name (rti | ipopt)")
      .def(py::init<const VehicleParams&, const MdnmpcParams&>(), py::arg("vehicle"), py::arg("params"))
      .def("reset", &Mdnmpc::reset)
      .def(
          "step",
          [](Mdnmpc& c, double t, const VehicleState& state, const PolynomialTrajectory& traj, const Vec3& f_ext_W,
             const Vec3& tau_ext_B) {
            MdnmpcInput in;
            in.state = state;
            in.trajectory = &traj;
            in.disturbance.f_ext_W = f_ext_W;
            in.disturbance.tau_ext_B = tau_ext_B;
            MdnmpcOutput out;
            Status s;
            {
              py::gil_scoped_release release;
              s = c.step(t, in, &out);
            }
            return py::make_tuple(s, out);
          },
          py::arg("t"), py::arg("state"), py::arg("trajectory"), py::arg("f_ext_W") = Vec3::Zero(),
          py::arg("tau_ext_B") = Vec3::Zero(), "Returns (Status, MdnmpcOutput)")
      .def(
          "build_reference",
          [](const Mdnmpc& c, double t, const PolynomialTrajectory& traj, const Vec3& f_ext_W) {
            MpcReference ref;
            ref.resize(c.params().mpc.horizon_steps);
            if (!c.buildReference(t, traj, f_ext_W, &ref)) throw ConfigError("trajectory", "non-finite flat output");
            std::vector<StateVector> xs;
            for (const auto& s : ref.states) xs.push_back(s.toStateVector());
            return py::make_tuple(stack(xs), stack(ref.inputs));
          },
          py::arg("t"), py::arg("trajectory"), py::arg("f_ext_W") = Vec3::Zero(),
          "Reference of a solve at t: (states (N+1)x17, rotor thrusts Nx4)")
      .def(
          "stage_cost",
          [](const Mdnmpc& c, const StateVector& x, const StateVector& x_ref, const Vec4& u, const Vec4& u_ref,
             const Vec3& cross_track_W) {
            const ReferenceState r = [&] {
              ReferenceState s;
              s.p_W = x_ref.segment<3>(sx::kP);
              s.q_WB = x_ref.segment<4>(sx::kQ);
              s.v_W = x_ref.segment<3>(sx::kV);
              s.w_B = x_ref.segment<3>(sx::kW);
              s.thrust_N = x_ref.segment<4>(sx::kT);
              s.cross_track_W = cross_track_W;
              return s;
            }();
            return c.problem().stateCost(x, r) + c.problem().inputCost(u, u_ref);
          },
          py::arg("x"), py::arg("x_ref"), py::arg("u"), py::arg("u_ref"), py::arg("cross_track_W") = Vec3::Zero(),
          "OCP stage cost yᵀQy + (u−u_ref)ᵀQ_u(u−u_ref); cross_track_W: the node's direction across its path (zero: none)")
      .def_property_readonly("predicted_states", [](const Mdnmpc& c) { return stack(c.solution().x); })
      .def_property_readonly("predicted_inputs", [](const Mdnmpc& c) { return stack(c.solution().u); })
      .def_property_readonly("params", &Mdnmpc::params);

  m.def("mpc_solver_names", &mpcSolverNames);
  m.def("mpc_scenario_names", &mpc_scenarios::names);
  m.def(
      "mpc_scenario",
      [](const std::string& name, const VehicleParams& vehicle) {
        const auto sc = mpc_scenarios::make(name, vehicle);
        return py::make_tuple(sc.trajectory, sc.initial, sc.duration_s);
      },
      py::arg("name"), py::arg("vehicle"), "(trajectory, initial state, duration) of a benchmark problem");
  m.def("run_mpc_closed_loop", &closedLoop, py::arg("scenario"), py::arg("params"), py::arg("vehicle"),
        py::arg("rate_hz") = 100.0, py::arg("f_plant_W") = Vec3::Zero(), py::arg("feed_force") = true,
        "Flies a benchmark problem with the simulator (true state, sensors off, u_0 held): dict of "
        "t_s, p_W, p_ref_W, u_N, solve_ms, closed_loop_cost, fails, rmse_m, max_error_m, bounds_ok");
}
