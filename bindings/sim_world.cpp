// dapcf._core: world geometry, tunnel/room specs and their corridor, near-wall aerodynamics,
// LiDAR, collision, and numpy batch queries for plots and probes.
#include <pybind11/numpy.h>

#include "dapcf/core/error.hpp"
#include "dapcf/model/corridor.hpp"
#include "dapcf/sim/aerodynamics.hpp"
#include "dapcf/sim/collision.hpp"
#include "dapcf/sim/lidar.hpp"
#include "dapcf/sim/lio_odometry.hpp"
#include "dapcf/sim/world.hpp"
#include "params_binding.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace dapcf;

namespace {
using Points = Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>;
using RowsX3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowsX4 = Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>;

py::list surfacesList(const World& w, const Vec3& p, double range) {
  LocalSurfaces ls;
  w.surfaces(p, range, &ls);
  py::list out;
  for (int i = 0; i < ls.count; ++i) out.append(ls.patch[static_cast<std::size_t>(i)]);
  return out;
}

// Hover probe: evaluate the effect every dt for `steps` steps at a fixed state; per-step total
// wrench by the simulator's ground-truth definition.
py::dict sampleWrench(AerodynamicEffect& fx, const VehicleState& s, int steps, double dt) {
  if (steps < 1) throw ConfigError("steps", "must be >= 1");
  if (!(dt > 0.0)) throw ConfigError("dt_s", "must be > 0");
  if (!s.finite()) throw ConfigError("state", "must be finite");
  RowsX3 f(steps, 3), tau(steps, 3);
  RowsX4 dT(steps, 4);
  {
    py::gil_scoped_release release;
    for (int k = 0; k < steps; ++k) {
      const EffectOutput o = fx.evaluate(k * dt, s, dt);
      const ExternalWrench w = fx.totalWrench(o, s);
      f.row(k) = w.f_ext_W.transpose();
      tau.row(k) = w.tau_ext_B.transpose();
      dT.row(k) = o.delta_thrust_N.transpose();
    }
  }
  py::dict out;
  out["t"] = Eigen::VectorXd(Eigen::VectorXd::LinSpaced(steps, 0.0, (steps - 1) * dt));
  out["force_W"] = f;
  out["torque_B"] = tau;
  out["delta_thrust_N"] = dT;
  return out;
}

// Steady field at many points (level vehicle at hover thrust, velocity v): steady total force,
// steady torque and the turbulent vertical-force spread σ_Fz.
py::dict steadyField(const AerodynamicEffect& fx, const Points& pts, double thrust_per_rotor, const Vec3& v) {
  const Eigen::Index n = pts.rows();
  RowsX3 f(n, 3), tau(n, 3);
  Eigen::VectorXd sfz(n), gamma(n);
  {
    py::gil_scoped_release release;
    AeroDetails d;
    for (Eigen::Index i = 0; i < n; ++i) {
      VehicleState s = VehicleState::hover(pts.row(i).transpose(), thrust_per_rotor);
      s.v_W = v;
      const EffectOutput o = fx.evaluateSteady(s, &d);
      const ExternalWrench w = fx.totalWrench(o, s);
      f.row(i) = w.f_ext_W.transpose();
      tau.row(i) = w.tau_ext_B.transpose();
      sfz(i) = d.sigma_fz_N;
      gamma(i) = d.confinement;
    }
  }
  py::dict out;
  out["force_W"] = f;
  out["torque_B"] = tau;
  out["sigma_fz_N"] = sfz;
  out["confinement"] = gamma;
  return out;
}
}  // namespace

DAPCF_BINDING(25, sim_world) {
  py::enum_<PieceKind>(m, "PieceKind")
      .value("straight", PieceKind::kStraight)
      .value("arc", PieceKind::kArc)
      .value("sloped", PieceKind::kSloped);
  py::enum_<TurnDirection>(m, "TurnDirection").value("left", TurnDirection::kLeft).value("right", TurnDirection::kRight);
  py::enum_<WallSide>(m, "WallSide").value("left", WallSide::kLeft).value("right", WallSide::kRight);
  py::enum_<SurfaceKind>(m, "SurfaceKind")
      .value("floor", SurfaceKind::kFloor)
      .value("ceiling", SurfaceKind::kCeiling)
      .value("wall", SurfaceKind::kWall);

  bindParams<TunnelPiece>(m, "TunnelPiece");
  bindParams<ProfilePoint>(m, "ProfilePoint");
  bindParams<BoxSpec>(m, "BoxSpec");
  bindParams<FanSpec>(m, "FanSpec");
  bindParams<OpeningSpec>(m, "OpeningSpec");
  bindParams<WallSpec>(m, "WallSpec");
  bindParams<TunnelSpec>(m, "TunnelSpec")
      .def("corridor", &TunnelSpec::corridor, "the CorridorSpec of the tube (centre line and cross-section)");
  bindParams<CorridorSpec>(m, "CorridorSpec");
  bindParams<RoomSpec>(m, "RoomSpec");

  py::class_<SurfacePatch>(m, "SurfacePatch")
      .def_readonly("normal", &SurfacePatch::normal)
      .def_readonly("distance_m", &SurfacePatch::distance_m)
      .def_readonly("kind", &SurfacePatch::kind);
  py::class_<CrossSectionDistances>(m, "CrossSectionDistances")
      .def_readonly("floor_m", &CrossSectionDistances::floor_m)
      .def_readonly("ceiling_m", &CrossSectionDistances::ceiling_m)
      .def_readonly("left_m", &CrossSectionDistances::left_m)
      .def_readonly("right_m", &CrossSectionDistances::right_m)
      .def_readonly("tangent", &CrossSectionDistances::tangent)
      .def_readonly("lateral", &CrossSectionDistances::lateral)
      .def_readonly("up", &CrossSectionDistances::up);
  py::class_<RayHit>(m, "RayHit")
      .def_readonly("hit", &RayHit::hit)
      .def_readonly("distance_m", &RayHit::distance_m)
      .def_readonly("point_W", &RayHit::point_W)
      .def_readonly("normal_W", &RayHit::normal_W);
  py::class_<TunnelCoords>(m, "TunnelCoords")
      .def_readonly("s_m", &TunnelCoords::s_m)
      .def_readonly("lateral_m", &TunnelCoords::lateral_m)
      .def_readonly("height_m", &TunnelCoords::height_m)
      .def_readonly("vertical_offset_m", &TunnelCoords::vertical_offset_m);
  py::class_<Corridor, std::shared_ptr<Corridor>>(
      m, "Corridor", "A site's centre line, projection and cross-section (model/corridor.hpp)")
      .def(py::init<const CorridorSpec&>(), py::arg("spec"))
      .def(py::init([](const TunnelSpec& t) { return std::make_shared<Corridor>(t.corridor()); }), py::arg("tunnel"),
           "the corridor of a tunnel (its boxes, fans and openings are not part of it)")
      .def_property_readonly("length", &Corridor::length)
      .def("centerline_point", &Corridor::centerlinePoint, py::arg("s_m"), "middle of the cross-section at s")
      .def("centerline_tangent", &Corridor::centerlineTangent, py::arg("s_m"))
      .def("cross_section_size", &Corridor::crossSectionSize, py::arg("s_m"), "(width, height) at s")
      .def("project", &Corridor::project, py::arg("p_W"))
      .def_property_readonly("entry_point", &Corridor::entryPoint)
      .def_property_readonly("exit_point", &Corridor::exitPoint);
  py::class_<Aabb>(m, "Aabb").def_readonly("min_m", &Aabb::min_m).def_readonly("max_m", &Aabb::max_m);

  py::class_<World, std::shared_ptr<World>>(m, "World", "Tunnel or room geometry with signed-distance queries")
      .def(py::init<const TunnelSpec&>(), py::arg("tunnel"))
      .def(py::init<const RoomSpec&>(), py::arg("room"))
      .def_property_readonly("name", &World::name)
      .def_property_readonly("has_tunnel", &World::hasTunnel)
      .def(
          "corridor", [](const World& w) { return std::const_pointer_cast<Corridor>(w.sharedCorridor()); },
          "the tunnel's Corridor (None for rooms)")
      .def_property_readonly("boxes", &World::boxes)
      .def_property_readonly("fans", &World::fans)
      .def_property_readonly("mesh_triangle_count", &World::meshTriangleCount)
      .def("signed_distance", &World::signedDistance, py::arg("p_W"))
      .def(
          "nearest_surface",
          [](const World& w, const Vec3& p) {
            Vec3 q, n;
            w.nearestSurface(p, &q, &n);
            return py::make_tuple(q, n);
          },
          py::arg("p_W"), "(nearest surface point, unit normal into free space)")
      .def("raycast", &World::raycast, py::arg("origin_W"), py::arg("dir_W"), py::arg("max_range_m"))
      .def("surfaces", &surfacesList, py::arg("p_W"), py::arg("range_m") = 3.0)
      .def("cross_section", &World::crossSection, py::arg("p_W"), py::arg("range_m") = 3.0)
      .def("fan_velocity", &World::fanVelocity, py::arg("p_W"))
      .def_property_readonly("tunnel_length", &World::tunnelLength)
      .def("centerline_point", &World::centerlinePoint, py::arg("s_m"))
      .def("centerline_tangent", &World::centerlineTangent, py::arg("s_m"))
      .def("cross_section_size", &World::crossSectionSize, py::arg("s_m"))
      .def("project", &World::project, py::arg("p_W"))
      .def_property_readonly("entry_point", &World::entryPoint)
      .def_property_readonly("exit_point", &World::exitPoint)
      .def_property_readonly("bounds", &World::bounds)
      .def(
          "signed_distance_batch",
          [](const World& w, const Points& pts) {
            Eigen::VectorXd d(pts.rows());
            py::gil_scoped_release release;
            for (Eigen::Index i = 0; i < pts.rows(); ++i) d(i) = w.signedDistance(pts.row(i).transpose());
            return d;
          },
          py::arg("points"), "signed distance at each row of an (N, 3) array")
      .def(
          "raycast_batch",
          [](const World& w, const Points& origins, const Points& dirs, double max_range) {
            if (origins.rows() != dirs.rows()) throw ConfigError("dirs", "needs as many rows as origins");
            Eigen::VectorXd d(origins.rows());
            py::gil_scoped_release release;
            for (Eigen::Index i = 0; i < origins.rows(); ++i) {
              const RayHit h = w.raycast(origins.row(i).transpose(), dirs.row(i).transpose(), max_range);
              d(i) = h.hit ? h.distance_m : std::numeric_limits<double>::infinity();
            }
            return d;
          },
          py::arg("origins"), py::arg("dirs"), py::arg("max_range_m"), "hit distance per ray (inf: no hit)")
      .def(
          "centerline_batch",
          [](const World& w, const Eigen::VectorXd& s) {
            RowsX3 out(s.size(), 3);
            for (Eigen::Index i = 0; i < s.size(); ++i) out.row(i) = w.centerlinePoint(s(i)).transpose();
            return out;
          },
          py::arg("s_m"));

  bindParams<WindParams>(m, "WindParams");
  bindParams<AeroParams>(m, "AeroParams");
  py::class_<AeroDetails>(m, "AeroDetails")
      .def_readonly("eta_ground", &AeroDetails::eta_ground)
      .def_readonly("eta_ceiling", &AeroDetails::eta_ceiling)
      .def_readonly("eta_wall", &AeroDetails::eta_wall)
      .def_readonly("floor_distance_m", &AeroDetails::floor_distance_m)
      .def_readonly("ceiling_distance_m", &AeroDetails::ceiling_distance_m)
      .def_readonly("sigma_rel", &AeroDetails::sigma_rel)
      .def_readonly("epsilon", &AeroDetails::epsilon)
      .def_readonly("confinement", &AeroDetails::confinement)
      .def_readonly("speed_factor", &AeroDetails::speed_factor)
      .def_readonly("tau_c_s", &AeroDetails::tau_c_s)
      .def_readonly("blockage", &AeroDetails::blockage)
      .def_readonly("sigma_fz_N", &AeroDetails::sigma_fz_N)
      .def_readonly("wall_force_W", &AeroDetails::wall_force_W)
      .def_readonly("buffet_force_W", &AeroDetails::buffet_force_W)
      .def_readonly("cross_section", &AeroDetails::cross_section);
  py::class_<AerodynamicEffect, ExternalEffect, std::shared_ptr<AerodynamicEffect>>(
      m, "AerodynamicEffect", "Near-wall aerodynamics and wind of AERO.md (an ExternalEffect)")
      .def(py::init([](std::shared_ptr<World> w, const VehicleParams& v, const AeroParams& a) {
             return std::make_shared<AerodynamicEffect>(std::move(w), v, a);
           }),
           py::arg("world"),
           py::arg("vehicle"), py::arg("params") = AeroParams{})
      .def(
          "evaluate_steady",
          [](const AerodynamicEffect& fx, const VehicleState& s) {
            AeroDetails d;
            EffectOutput o = fx.evaluateSteady(s, &d);
            return py::make_tuple(o, d);
          },
          py::arg("state"), "(EffectOutput, AeroDetails) with turbulence and gusts at zero")
      .def("total_wrench", &AerodynamicEffect::totalWrench, py::arg("output"), py::arg("state"))
      .def_property_readonly("last_details", &AerodynamicEffect::lastDetails)
      .def_property_readonly("last_status", &AerodynamicEffect::lastStatus)
      .def_property_readonly("params", &AerodynamicEffect::params)
      .def_property_readonly("world", [](const AerodynamicEffect& fx) { return std::const_pointer_cast<World>(fx.worldPtr()); })
      .def("sample_wrench", &sampleWrench, py::arg("state"), py::arg("steps"), py::arg("dt_s") = 1e-3,
           "evaluate every dt_s at a fixed state; per-step total force_W, torque_B, delta_thrust_N arrays")
      .def("steady_field", &steadyField, py::arg("points"), py::arg("thrust_per_rotor_N"),
           py::arg("v_W") = Vec3(Vec3::Zero()), "steady force/torque and σ_Fz for a level vehicle at each point");

  py::enum_<LidarModel>(m, "LidarModel").value("spinning16", LidarModel::kSpinning16).value("mid360", LidarModel::kMid360);
  bindParams<Mid360Params>(m, "Mid360Params");
  bindParams<LidarParams>(m, "LidarParams");
  bindParams<LioOdometryParams>(m, "LioOdometryParams");
  py::class_<LidarScan>(m, "LidarScan")
      .def(py::init<>())
      .def_readonly("t_s", &LidarScan::t_s)
      .def_readonly("count", &LidarScan::count)
      .def_property_readonly("points_B", [](const LidarScan& s) {
        return Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>(s.points_B.leftCols(s.count).transpose());
      })
      .def_property_readonly("point_t_s", [](const LidarScan& s) {
        return Eigen::VectorXd(s.point_t_s.head(std::min<Eigen::Index>(s.count, s.point_t_s.size())));
      });
  py::class_<Lidar, std::shared_ptr<Lidar>>(m, "Lidar")
      .def(py::init([](std::shared_ptr<World> w, const LidarParams& p) { return std::make_shared<Lidar>(std::move(w), p); }),
           py::arg("world"), py::arg("params") = LidarParams{})
      .def("reset", &Lidar::reset, py::arg("seed"), py::arg("scan"))
      .def_property_readonly("beam_count", &Lidar::beamCount)
      .def("step", &Lidar::step, py::arg("t_s"), py::arg("state"), py::arg("scan"),
           py::call_guard<py::gil_scoped_release>())
      .def("scan_now", &Lidar::scanNow, py::arg("t_s"), py::arg("state"), py::arg("scan"),
           py::call_guard<py::gil_scoped_release>());

  bindParams<CollisionParams>(m, "CollisionParams");
  py::class_<CollisionReport>(m, "CollisionReport")
      .def(py::init<>())
      .def_readonly("collided", &CollisionReport::collided)
      .def_readonly("t_s", &CollisionReport::t_s)
      .def_readonly("point_W", &CollisionReport::point_W)
      .def_readonly("normal_W", &CollisionReport::normal_W)
      .def_readonly("penetration_m", &CollisionReport::penetration_m);
  py::class_<CollisionChecker, std::shared_ptr<CollisionChecker>>(m, "CollisionChecker")
      .def(py::init([](std::shared_ptr<World> w, const VehicleParams& v, const CollisionParams& c) {
             return std::make_shared<CollisionChecker>(std::move(w), v, c);
           }),
           py::arg("world"),
           py::arg("vehicle"), py::arg("params") = CollisionParams{})
      .def("reset", &CollisionChecker::reset)
      .def(
          "clearance",
          [](const CollisionChecker& c, const Vec3& p, const Vec4& q) { return c.clearance(p, q); },
          py::arg("p_W"), py::arg("q_WB"))
      .def(
          "step",
          [](CollisionChecker& c, double t, const VehicleState& s) {
            CollisionReport r;
            c.step(t, s, &r);
            return r;
          },
          py::arg("t_s"), py::arg("state"))
      .def_property_readonly("first_contact", &CollisionChecker::firstContact)
      .def_property_readonly("max_penetration", &CollisionChecker::maxPenetration)
      .def_property_readonly("collided", &CollisionChecker::collided);
}
