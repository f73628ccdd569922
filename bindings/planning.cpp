// dapcf._core: planning layer (obstacle maps, front ends, MINCO back end, certifier, speed
// scheduler, disturbance-aware planner). Thin: long calls release the GIL.
#include <pybind11/numpy.h>

#include "dapcf/core/error.hpp"
#include "dapcf/planning/astar.hpp"
#include "dapcf/planning/disturbance_aware_planner.hpp"
#include "dapcf/planning/minco.hpp"
#include "dapcf/planning/occupancy_map.hpp"
#include "dapcf/planning/ompl_front_end.hpp"
#include "dapcf/planning/speed_scheduler.hpp"
#include "dapcf/planning/trajectory_certifier.hpp"
#include "dapcf/planning/voxel_grid.hpp"
#include "params_binding.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace dapcf;

namespace {
using Release = py::call_guard<py::gil_scoped_release>;

Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> fromPoints(const std::vector<Vec3>& v) {
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> a(v.size(), 3);
  for (std::size_t i = 0; i < v.size(); ++i) a.row(i) = v[i].transpose();
  return a;
}
}  // namespace

DAPCF_BINDING(50, planning) {
  py::enum_<Occupancy>(m, "Occupancy")
      .value("free", Occupancy::kFree)
      .value("occupied", Occupancy::kOccupied)
      .value("unknown", Occupancy::kUnknown);
  py::class_<ObstacleQuery>(m, "ObstacleQuery")
      .def(py::init<>())
      .def_readonly("distance_m", &ObstacleQuery::distance_m)
      .def_readonly("nearest_W", &ObstacleQuery::nearest_W)
      .def_readonly("normal_W", &ObstacleQuery::normal_W)
      .def_readonly("has_obstacle", &ObstacleQuery::has_obstacle);
  py::class_<ObstacleMap>(m, "ObstacleMap", "Obstacle queries of the planner (distance field, occupancy)")
      .def("distance", &ObstacleMap::distance, py::arg("p_W"))
      .def("nearest",
           [](const ObstacleMap& map, const Vec3& p) {
             ObstacleQuery q;
             map.nearest(p, &q);
             return q;
           },
           py::arg("p_W"))
      .def("distances",
           [](const ObstacleMap& map, const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>& pts) {
             Eigen::VectorXd d(pts.rows());
             for (Eigen::Index i = 0; i < pts.rows(); ++i) d(i) = map.distance(pts.row(i).transpose());
             return d;
           },
           py::arg("points_W"), "distance() for an (N, 3) array")
      .def("occupancy", &ObstacleMap::occupancy, py::arg("p_W"))
      .def("is_free", &ObstacleMap::isFree, py::arg("p_W"))
      .def("in_bounds", &ObstacleMap::inBounds, py::arg("p_W"))
      .def_property_readonly("resolution", &ObstacleMap::resolution)
      .def_property_readonly("bounds_min", &ObstacleMap::boundsMin)
      .def_property_readonly("bounds_max", &ObstacleMap::boundsMax)
      .def_property_readonly("max_distance", &ObstacleMap::maxDistance)
      .def_property_readonly("revision", &ObstacleMap::revision);

  bindParams<VoxelGridParams>(m, "VoxelGridParams");
  py::class_<VoxelGrid, ObstacleMap>(m, "VoxelGrid", "Dense voxel grid with an exact EDT")
      .def(py::init<const VoxelGridParams&>(), py::arg("params") = VoxelGridParams())
      .def("reset", &VoxelGrid::reset, py::arg("params"))
      .def("fill", &VoxelGrid::fill, py::arg("state"))
      .def("set_cell", &VoxelGrid::setCell, py::arg("i"), py::arg("j"), py::arg("k"), py::arg("state"))
      .def("set_point", &VoxelGrid::setPoint, py::arg("p_W"), py::arg("state"))
      .def("set_box", &VoxelGrid::setBox, py::arg("min_W"), py::arg("max_W"), py::arg("state"))
      .def("set_free_mask",
           [](VoxelGrid& g, py::array_t<bool, py::array::c_style | py::array::forcecast> mask) {
             if (mask.ndim() != 3 || mask.shape(0) != g.nx() || mask.shape(1) != g.ny() || mask.shape(2) != g.nz())
               throw ConfigError("mask", "must have shape (nx, ny, nz)");
             auto v = mask.unchecked<3>();
             for (int i = 0; i < g.nx(); ++i)
               for (int j = 0; j < g.ny(); ++j)
                 for (int k = 0; k < g.nz(); ++k) g.setCell(i, j, k, v(i, j, k) ? Occupancy::kFree : Occupancy::kOccupied);
           },
           py::arg("mask"), "Boolean (nx, ny, nz) array: True free, False occupied")
      .def("cell_centres",
           [](const VoxelGrid& g) {
             Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> c(static_cast<Eigen::Index>(g.nx()) * g.ny() * g.nz(), 3);
             Eigen::Index r = 0;
             for (int i = 0; i < g.nx(); ++i)
               for (int j = 0; j < g.ny(); ++j)
                 for (int k = 0; k < g.nz(); ++k) c.row(r++) = g.cellCentre(i, j, k).transpose();
             return c;
           },
           "(nx·ny·nz, 3) centres in (i, j, k) C order")
      .def("update_distance_field", &VoxelGrid::updateDistanceField, Release())
      .def_property_readonly("shape", [](const VoxelGrid& g) { return py::make_tuple(g.nx(), g.ny(), g.nz()); })
      .def("cell_centre", &VoxelGrid::cellCentre, py::arg("i"), py::arg("j"), py::arg("k"));

  bindParams<OccupancyMapParams>(m, "OccupancyMapParams");
  py::class_<OccupancyMap, ObstacleMap>(m, "OccupancyMap", "OctoMap + dynamicEDT3D distance field")
      .def(py::init<const OccupancyMapParams&>(), py::arg("params") = OccupancyMapParams())
      .def("reset", &OccupancyMap::reset, py::arg("params"))
      .def("insert_scan",
           [](OccupancyMap& map, const Vec3& origin,
              const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>& pts) {
             const Eigen::Matrix3Xd p = pts.transpose();
             py::gil_scoped_release release;
             return map.insertScan(origin, p);
           },
           py::arg("sensor_origin_W"), py::arg("points_W"), "Ray-casts one scan ((N, 3) world points)")
      .def("set_box", &OccupancyMap::setBox, py::arg("min_W"), py::arg("max_W"), py::arg("state"))
      .def_property_readonly("num_leaf_nodes", &OccupancyMap::numLeafNodes);

  py::class_<FrontEndResult>(m, "FrontEndResult")
      .def(py::init<>())
      .def_property_readonly("waypoints", [](const FrontEndResult& r) { return fromPoints(r.waypoints); })
      .def_readonly("reached_goal", &FrontEndResult::reached_goal)
      .def_readonly("path_length_m", &FrontEndResult::path_length_m)
      .def_readonly("expansions", &FrontEndResult::expansions);
  bindParams<AStarParams>(m, "AStarParams");
  py::class_<AStarFrontEnd>(m, "AStarFrontEnd", "Dynamic A* on the map's voxel grid")
      .def(py::init<const AStarParams&>(), py::arg("params") = AStarParams())
      .def("reset", &AStarFrontEnd::reset, py::arg("params"))
      .def("search",
           [](AStarFrontEnd& a, const ObstacleMap& map, const Vec3& s, const Vec3& g) {
             FrontEndResult r;
             Status st;
             {
               py::gil_scoped_release release;
               st = a.search(map, s, g, &r);
             }
             return py::make_tuple(st, r);
           },
           py::arg("map"), py::arg("start_W"), py::arg("goal_W"), "-> (Status, FrontEndResult)")
      .def_property_readonly("raw_path", [](const AStarFrontEnd& a) { return fromPoints(a.rawPath()); });

  py::enum_<OmplPlannerKind>(m, "OmplPlannerKind")
      .value("informed_rrt_star", OmplPlannerKind::kInformedRrtStar)
      .value("bit_star", OmplPlannerKind::kBitStar);
  bindParams<OmplFrontEndParams>(m, "OmplFrontEndParams");
  py::class_<OmplFrontEnd>(m, "OmplFrontEnd", "OMPL Informed RRT* / BIT* front end")
      .def(py::init<const OmplFrontEndParams&>(), py::arg("params") = OmplFrontEndParams())
      .def("search",
           [](OmplFrontEnd& a, const ObstacleMap& map, const Vec3& s, const Vec3& g) {
             FrontEndResult r;
             Status st;
             {
               py::gil_scoped_release release;
               st = a.search(map, s, g, &r);
             }
             return py::make_tuple(st, r);
           },
           py::arg("map"), py::arg("start_W"), py::arg("goal_W"), "-> (Status, FrontEndResult)")
      .def_static("set_global_seed", &OmplFrontEnd::setGlobalSeed, py::arg("seed"));

  py::class_<BoundaryState>(m, "BoundaryState")
      .def(py::init<>())
      .def(py::init([](const Vec3& p, const Vec3& v, const Vec3& a) {
             BoundaryState s;
             s.p_W = p;
             s.v_W = v;
             s.a_W = a;
             return s;
           }),
           py::arg("p_W"), py::arg("v_W") = Vec3::Zero(), py::arg("a_W") = Vec3::Zero())
      .def_readwrite("p_W", &BoundaryState::p_W)
      .def_readwrite("v_W", &BoundaryState::v_W)
      .def_readwrite("a_W", &BoundaryState::a_W);
  py::class_<SpeedLimitProfile>(m, "SpeedLimitProfile")
      .def(py::init<>())
      .def(py::init([](double v) { return SpeedLimitProfile::constant(v); }), py::arg("value_m_s"))
      .def_readwrite("value_m_s", &SpeedLimitProfile::value_m_s)
      .def_readwrite("t_s", &SpeedLimitProfile::t_s)
      .def_readwrite("v_m_s", &SpeedLimitProfile::v_m_s)
      .def("at", [](const SpeedLimitProfile& p, double t) { return p.at(t); }, py::arg("t_s"));
  bindParams<MincoParams>(m, "MincoParams");
  py::class_<MincoInfo>(m, "MincoInfo")
      .def(py::init<>())
      .def_readonly("iterations", &MincoInfo::iterations)
      .def_readonly("evaluations", &MincoInfo::evaluations)
      .def_readonly("cost", &MincoInfo::cost)
      .def_readonly("cost_time", &MincoInfo::cost_time)
      .def_readonly("cost_smoothness", &MincoInfo::cost_smoothness)
      .def_readonly("cost_dynamics", &MincoInfo::cost_dynamics)
      .def_readonly("cost_collision", &MincoInfo::cost_collision)
      .def_readonly("converged", &MincoInfo::converged)
      .def_readonly("line_search_failed", &MincoInfo::line_search_failed);
  py::class_<MincoOptimizer>(m, "MincoOptimizer", "MINCO back end: J = λt Jt + λs Js + λd Jd + λc Jc")
      .def(py::init<const MincoParams&>(), py::arg("params") = MincoParams())
      .def("reset", &MincoOptimizer::reset, py::arg("params"))
      .def("optimize",
           [](MincoOptimizer& o, const BoundaryState& head, const BoundaryState& tail,
              const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>& via,
              const Eigen::VectorXd& T0, const ObstacleMap* map, const SpeedLimitProfile& v, double t0, double yaw) {
             const Eigen::Matrix3Xd W = via.transpose();
             PolynomialTrajectory tr;
             MincoInfo info;
             Status st;
             {
               py::gil_scoped_release release;
               st = o.optimize(head, tail, W, T0, map, v, t0, yaw, &tr, &info);
             }
             return py::make_tuple(st, tr, info);
           },
           py::arg("head"), py::arg("tail"), py::arg("via_points_W"), py::arg("durations_s"), py::arg("map"),
           py::arg("v_max"), py::arg("t0_s") = 0.0, py::arg("yaw_rad") = 0.0,
           "via_points_W (M-1, 3), durations_s (M) -> (Status, PolynomialTrajectory, MincoInfo)");

  bindParams<CertifierParams>(m, "CertifierParams");
  py::class_<KinematicLimits>(m, "KinematicLimits")
      .def(py::init<>())
      .def_readwrite("v_max", &KinematicLimits::v_max)
      .def_readwrite("a_max_m_s2", &KinematicLimits::a_max_m_s2)
      .def_readwrite("j_max_m_s3", &KinematicLimits::j_max_m_s3);
  py::enum_<CertificateFailure>(m, "CertificateFailure")
      .value("none", CertificateFailure::kNone)
      .value("speed", CertificateFailure::kSpeed)
      .value("acceleration", CertificateFailure::kAcceleration)
      .value("jerk", CertificateFailure::kJerk)
      .value("clearance", CertificateFailure::kClearance)
      .value("invalid", CertificateFailure::kInvalid);
  py::class_<CertificateReport>(m, "CertificateReport")
      .def(py::init<>())
      .def_readonly("certified", &CertificateReport::certified)
      .def_readonly("failure", &CertificateReport::failure)
      .def_readonly("failure_time_s", &CertificateReport::failure_time_s)
      .def_readonly("min_clearance_m", &CertificateReport::min_clearance_m)
      .def_readonly("max_speed_m_s", &CertificateReport::max_speed_m_s)
      .def_readonly("max_acc_m_s2", &CertificateReport::max_acc_m_s2)
      .def_readonly("max_jerk_m_s3", &CertificateReport::max_jerk_m_s3)
      .def_readonly("max_speed_ratio", &CertificateReport::max_speed_ratio);
  py::class_<TrajectoryCertifier>(m, "TrajectoryCertifier")
      .def(py::init<const CertifierParams&>(), py::arg("params") = CertifierParams())
      .def("certify",
           [](const TrajectoryCertifier& c, const PolynomialTrajectory& tr, const ObstacleMap& map,
              const KinematicLimits& lim, double from_s, bool kin) {
             CertificateReport r;
             Status st;
             {
               py::gil_scoped_release release;
               st = c.certify(tr, map, lim, &r, from_s, kin);
             }
             return py::make_tuple(st, r);
           },
           py::arg("trajectory"), py::arg("map"), py::arg("limits"), py::arg("from_s") = -1e300,
           py::arg("kinematics") = true, "-> (Status, CertificateReport)")
      .def_property_readonly("required_clearance", &TrajectoryCertifier::requiredClearance);

  bindParams<SpeedSchedulerParams>(m, "SpeedSchedulerParams");
  py::class_<SpeedLimit>(m, "SpeedLimit")
      .def(py::init<>())
      .def_readonly("t_s", &SpeedLimit::t_s)
      .def_readonly("v_max_m_s", &SpeedLimit::v_max_m_s)
      .def_readonly("changed", &SpeedLimit::changed);
  py::class_<SpeedContext>(m, "SpeedContext", "inputs of the speed limit's optional terms (NaN: unknown)")
      .def(py::init<>())
      .def_readwrite("clearance_m", &SpeedContext::clearance_m)
      .def_readwrite("free_ahead_m", &SpeedContext::free_ahead_m)
      .def_readwrite("degenerate", &SpeedContext::degenerate);
  py::class_<SpeedScheduler>(m, "SpeedScheduler", "v_max = clamp(v_nom - alpha_v d_p, v_min, v_nom), optional terms")
      .def(py::init<const SpeedSchedulerParams&>(), py::arg("params") = SpeedSchedulerParams())
      .def("limit", &SpeedScheduler::limit, py::arg("peak_intensity"), py::arg("context") = SpeedContext())
      .def("step",
           [](SpeedScheduler& s, double t, double d, const SpeedContext& c) {
             SpeedLimit out;
             const Status st = s.step(t, d, &out, c);
             return py::make_tuple(st, out);
           },
           py::arg("t_s"), py::arg("peak_intensity"), py::arg("context") = SpeedContext())
      .def("commit", &SpeedScheduler::commit, py::arg("v_max_m_s"))
      .def_property_readonly("committed", &SpeedScheduler::committed);

  py::enum_<FrontEndKind>(m, "FrontEndKind").value("astar", FrontEndKind::kAStar).value("ompl", FrontEndKind::kOmpl);
  py::enum_<PlannerEvent>(m, "PlannerEvent")
      .value("none", PlannerEvent::kNone)
      .value("planned", PlannerEvent::kPlanned)
      .value("retimed", PlannerEvent::kRetimed)
      .value("replanned", PlannerEvent::kReplanned)
      .value("kept_last", PlannerEvent::kKeptLast)
      .value("stop_and_hover", PlannerEvent::kStopAndHover);
  bindParams<PlannerParams>(m, "PlannerParams");
  py::class_<PlannerOutput>(m, "PlannerOutput")
      .def(py::init<>())
      .def_readonly("event", &PlannerOutput::event)
      .def_readonly("status", &PlannerOutput::status)
      .def_readonly("t_s", &PlannerOutput::t_s)
      .def_readonly("reaches_goal", &PlannerOutput::reaches_goal)
      .def_readonly("pieces", &PlannerOutput::pieces)
      .def_readonly("attempts", &PlannerOutput::attempts)
      .def_readonly("minco", &PlannerOutput::minco)
      .def_readonly("certificate", &PlannerOutput::certificate)
      .def_readonly("front_end", &PlannerOutput::front_end);
  py::class_<DisturbanceAwarePlanner>(m, "DisturbanceAwarePlanner", "Front end + MINCO + certificate + replanning")
      .def(py::init<const PlannerParams&>(), py::arg("params") = PlannerParams())
      .def("reset", &DisturbanceAwarePlanner::reset, py::arg("params"))
      .def("plan",
           [](DisturbanceAwarePlanner& p, double t, const BoundaryState& s, const Vec3& goal, double v,
              const ObstacleMap& map) {
             PlannerOutput out;
             {
               py::gil_scoped_release release;
               p.plan(t, s, goal, v, map, &out);
             }
             return out;
           },
           py::arg("t_s"), py::arg("start"), py::arg("goal_W"), py::arg("v_max_m_s"), py::arg("map"))
      .def("step",
           [](DisturbanceAwarePlanner& p, double t, const BoundaryState& s, double v, bool changed,
              const ObstacleMap& map) {
             PlannerOutput out;
             {
               py::gil_scoped_release release;
               p.step(t, s, v, changed, map, &out);
             }
             return out;
           },
           py::arg("t_s"), py::arg("current"), py::arg("v_max_m_s"), py::arg("map_changed"), py::arg("map"))
      .def_property_readonly("has_trajectory", &DisturbanceAwarePlanner::hasTrajectory)
      .def_property_readonly("trajectory", &DisturbanceAwarePlanner::trajectory)
      .def_property_readonly("planned_speed_limit", &DisturbanceAwarePlanner::plannedSpeedLimit)
      .def_property_readonly("stop_and_hover", &DisturbanceAwarePlanner::stopAndHover)
      .def_property_readonly("via_points", [](const DisturbanceAwarePlanner& p) { return fromPoints(p.viaPoints()); });
}
