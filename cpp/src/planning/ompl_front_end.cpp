#include "dapcf/planning/ompl_front_end.hpp"

#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/informedtrees/BITstar.h>
#include <ompl/geometric/planners/rrt/InformedRRTstar.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace dapcf {

void OmplFrontEndParams::validate() const {
  requirePositive("time_limit_s", time_limit_s);
  requireNonNegative("required_clearance_m", required_clearance_m);
  requirePositive("range_m", range_m);
  requirePositive("max_segment_length_m", max_segment_length_m);
}

OmplFrontEnd::OmplFrontEnd(const OmplFrontEndParams& params) { reset(params); }
OmplFrontEnd::~OmplFrontEnd() = default;

void OmplFrontEnd::reset(const OmplFrontEndParams& params) {
  params.validate();
  params_ = params;
  // OMPL logs through its own console; errors come back to us as statuses instead.
  ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
}

void OmplFrontEnd::setGlobalSeed(std::uint32_t seed) {
  ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
  ompl::RNG::setSeed(seed);
}

Status OmplFrontEnd::search(const ObstacleMap& map, const Vec3& start_W, const Vec3& goal_W, FrontEndResult* out) {
  out->waypoints.clear();
  out->reached_goal = false;
  out->path_length_m = 0.0;
  out->expansions = 0;
  if (!start_W.allFinite() || !goal_W.allFinite() || !map.inBounds(start_W)) return Status::kInvalidInput;
  if (map.distance(start_W) < 0.0 || !map.isFree(start_W)) return Status::kInfeasible;

  auto space = std::make_shared<ob::RealVectorStateSpace>(3);
  ob::RealVectorBounds bounds(3);
  const Vec3 lo = map.boundsMin(), hi = map.boundsMax();
  for (int a = 0; a < 3; ++a) {
    bounds.setLow(a, lo(a));
    bounds.setHigh(a, hi(a) - 1e-6);
  }
  space->setBounds(bounds);
  og::SimpleSetup ss(space);
  const double need = params_.required_clearance_m;
  const Vec3 start = start_W;
  // The start may sit slightly inside the required clearance (the vehicle is where it is):
  // accept states within a voxel of it if they are not inside an obstacle.
  const double res = map.resolution();
  ss.setStateValidityChecker([&map, need, start, res](const ob::State* s) {
    const auto* r = s->as<ob::RealVectorStateSpace::StateType>();
    const Vec3 p(r->values[0], r->values[1], r->values[2]);
    const double d = map.distance(p);
    if ((p - start).norm() < 2.0 * res) return d > 0.0;
    return d >= need;
  });
  ss.getSpaceInformation()->setStateValidityCheckingResolution(res / space->getMaximumExtent());
  ob::ScopedState<> s(space), g(space);
  for (int a = 0; a < 3; ++a) {
    s[a] = start_W(a);
    g[a] = goal_W(a);
  }
  ss.setStartAndGoalStates(s, g, 0.5 * res);
  ss.getProblemDefinition()->setOptimizationObjective(
      std::make_shared<ob::PathLengthOptimizationObjective>(ss.getSpaceInformation()));
  if (params_.planner == OmplPlannerKind::kBitStar) {
    ss.setPlanner(std::make_shared<og::BITstar>(ss.getSpaceInformation()));
  } else {
    auto p = std::make_shared<og::InformedRRTstar>(ss.getSpaceInformation());
    p->setRange(params_.range_m);
    ss.setPlanner(p);
  }
  const ob::PlannerStatus st = ss.solve(params_.time_limit_s);
  if (st != ob::PlannerStatus::EXACT_SOLUTION && st != ob::PlannerStatus::APPROXIMATE_SOLUTION)
    return Status::kTimeout;
  if (params_.simplify) ss.simplifySolution(0.25 * params_.time_limit_s);
  og::PathGeometric& path = ss.getSolutionPath();
  std::vector<Vec3> pts;
  for (std::size_t i = 0; i < path.getStateCount(); ++i) {
    const auto* r = path.getState(i)->as<ob::RealVectorStateSpace::StateType>();
    pts.emplace_back(r->values[0], r->values[1], r->values[2]);
  }
  if (pts.size() < 2) return Status::kSolverFailed;
  out->reached_goal = st == ob::PlannerStatus::EXACT_SOLUTION;
  pts.front() = start_W;
  if (out->reached_goal) pts.back() = goal_W;
  out->waypoints.push_back(pts.front());
  for (std::size_t i = 1; i < pts.size(); ++i) {
    const double len = (pts[i] - pts[i - 1]).norm();
    const int n = std::max(1, static_cast<int>(std::ceil(len / params_.max_segment_length_m)));
    for (int k = 1; k <= n; ++k) out->waypoints.push_back(pts[i - 1] + (pts[i] - pts[i - 1]) * (double(k) / n));
    out->path_length_m += len;
  }
  ob::PlannerData pd(ss.getSpaceInformation());
  ss.getPlannerData(pd);
  out->expansions = static_cast<int>(pd.numVertices());
  return Status::kOk;
}

}  // namespace dapcf
