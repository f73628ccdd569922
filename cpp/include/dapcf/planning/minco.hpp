#pragma once
// MINCO-style back end (paper §III-C; Wang et al., "Geometrically constrained trajectory
// optimization for multicopters", T-RO 2022). The trajectory r(t) ∈ R³ is M quintic pieces
// (D = 2k − 1, k = 3) r_g(τ) = H_gᵀ φ(τ), φ = [1, τ, …, τ⁵]ᵀ, τ ∈ [0, Δ_g]. Given the via-points
// W ∈ R^{3×(M−1)}, the durations Δ ∈ R^M_{>0} and fixed start and end states (p, v, a), the
// coefficient matrix H ∈ R^{6M×3} of the minimum-jerk trajectory is the solution of one banded
// linear system A(Δ) H = b(W) (start/end conditions, via-point positions, C⁴ continuity), solved
// in O(M) by a banded LU with partial pivoting; the gradient of any cost of (H, Δ) with respect
// to (W, Δ) follows from one transposed banded solve (adjoint).
//
// Cost (paper): J = λ_t J_t + λ_s J_s + λ_d J_d + λ_c J_c with
//   J_t = Σ Δ_g, J_s = ∫ ‖r⁽³⁾‖² dt (exact),
//   J_d = Σ_samples ω h(‖ṙ‖² − v_max(t)²) + h(‖r̈‖² − a_max²) + h(‖r⃛‖² − j_max²),
//   J_c = Σ_samples ω max(C_o − d_o(r), 0)², d_o from the obstacle hyperplane (ObstacleMap::nearest),
// sampled at samples_per_piece+1 points of each piece with trapezoidal time weights ω (so the
// sums approximate time integrals). h is the paper's max(x, 0) made C¹ (quadratic for
// 0 < x < μ); max(·, 0)² of J_c is already C¹. Limits inside the cost are scaled by limit_scale
// so the dense certificate, which checks the unscaled limits, has some room.
// Durations are unconstrained through Δ = τ²/2 + τ + 1 (τ > 0), 1/(τ²/2 − τ + 1) (τ ≤ 0), the
// C¹ map of the T-RO paper. Minimised with L-BFGS (LBFGS++, Nocedal–Wright strong-Wolfe line search).
#include <vector>

#include <Eigen/Core>

#include "dapcf/core/status.hpp"
#include "dapcf/model/trajectory.hpp"
#include "dapcf/planning/obstacle_map.hpp"

namespace dapcf {

// Position, velocity, acceleration of a trajectory end (W frame, SI).
struct BoundaryState {
  Vec3 p_W = nanVec3();
  Vec3 v_W = Vec3::Zero();
  Vec3 a_W = Vec3::Zero();
  bool finite() const { return p_W.allFinite() && v_W.allFinite() && a_W.allFinite(); }
};

// Speed limit v_max along the trajectory, piecewise linear in time since the trajectory start
// (held constant outside the knots). Empty knots: constant value_m_s. This is how the speed
// scheduler's v_max(t) (paper eq. (v_max)) enters J_d.
struct SpeedLimitProfile {
  double value_m_s = 1.0;
  std::vector<double> t_s;    // increasing
  std::vector<double> v_m_s;  // same size, > 0
  static SpeedLimitProfile constant(double v) {
    SpeedLimitProfile p;
    p.value_m_s = v;
    return p;
  }
  double at(double t, double* slope = nullptr) const noexcept;
  bool valid() const noexcept;
};

// Unconstrained duration map and its derivative.
double durationFromTau(double tau) noexcept;
double durationFromTauDerivative(double tau) noexcept;
double tauFromDuration(double T) noexcept;

// Banded matrix with lower bandwidth kl and upper ku, LU-factorised in place with partial
// pivoting (fill-in widens U to kl + ku). O(n (kl + ku) kl) factorisation, O(n (kl + ku)) solves.
class BandedMatrix {
 public:
  void create(int n, int kl, int ku);
  void setZero();
  int size() const { return n_; }
  double& operator()(int r, int c) { return a_[static_cast<std::size_t>(r) * w_ + (c - r + kl_)]; }
  double operator()(int r, int c) const { return a_[static_cast<std::size_t>(r) * w_ + (c - r + kl_)]; }
  bool factorize() noexcept;  // false if singular
  void solve(Eigen::Ref<Eigen::MatrixXd> b) const noexcept;           // A x = b in place
  void solveTranspose(Eigen::Ref<Eigen::MatrixXd> b) const noexcept;  // Aᵀ x = b in place

 private:
  int n_ = 0, kl_ = 0, ku_ = 0, w_ = 0;
  std::vector<double> a_;
  std::vector<int> piv_;
};

// The minimum-jerk MINCO map (W, Δ) → H with its adjoint.
class MincoQuintic {
 public:
  void setConditions(const BoundaryState& head, const BoundaryState& tail, int pieces);
  int pieces() const { return m_; }
  // false for non-finite input, non-positive durations or a singular system.
  bool generate(const Eigen::Ref<const Eigen::Matrix3Xd>& W, const Eigen::Ref<const Eigen::VectorXd>& T) noexcept;
  const Eigen::MatrixX3d& coeffs() const { return c_; }  // rows 6g..6g+5: piece g, row j ↔ τ^j
  const Eigen::VectorXd& durations() const { return T_; }
  double jerkEnergy() const noexcept;
  // Adds ∂J_s/∂H and ∂J_s/∂Δ.
  void addJerkEnergyGrad(Eigen::MatrixX3d* gc, Eigen::VectorXd* gT) const noexcept;
  // Chain rule through A(Δ) H = b(W): from ∂J/∂H (gc) and the explicit ∂J/∂Δ (gT, updated in
  // place to the total derivative) to ∂J/∂W (gW).
  void propagateGrad(const Eigen::MatrixX3d& gc, Eigen::VectorXd* gT, Eigen::Matrix3Xd* gW) noexcept;
  PolynomialTrajectory toTrajectory(double t0_s, double yaw_rad) const;

 private:
  int m_ = 0;
  BoundaryState head_, tail_;
  BandedMatrix A_;
  Eigen::MatrixX3d b_, c_, adj_;
  Eigen::VectorXd T_;
};

struct MincoParams {
  double weight_time = 100.0;        // λ_t, 1/s
  double weight_smoothness = 1.0;    // λ_s, s⁵/m²
  double weight_dynamics = 1.0e4;    // λ_d
  double weight_collision = 1.0e5;   // λ_c, 1/(m²·s)
  double a_max_m_s2 = 2.0;
  double j_max_m_s3 = 15.0;
  double safety_margin_m = 0.28;     // C_o: penalty starts when the distance field drops below
  int samples_per_piece = 10;        // sample intervals per piece for J_d and J_c
  double penalty_smoothing = 1.0e-2; // μ of the C¹ hinge, in the squared units of each limit
  double limit_scale = 0.95;         // fraction of v/a/j limits used inside the cost
  int max_iterations = 300;
  // Stop when J changed relatively by less over 3 iterations. With the stencil's continuous
  // J_c, 1e-3 ends within 0.5 % of the cost that 1e-4 reaches, in 2–3× fewer evaluations
  // (planner_bench, paper tunnels).
  double rel_cost_tolerance = 1.0e-3;
  double grad_tolerance = 1.0e-6;      // ‖∂J/∂x‖ relative to max(1, ‖x‖)
  int memory = 8;                      // L-BFGS history
  // J_c's obstacle distance for a sample: the smallest over the 8 voxels around the sample of
  // the distance to the nearest obstacle point that the distance field holds for each voxel's
  // centre (true), or the field's hyperplane at the sample itself (false). The field keeps one
  // nearest obstacle per voxel, so looked up at the sample it switches at voxel faces and d_o(p)
  // jumps there, which stalls line searches; the 8-voxel minimum is continuous except where the
  // stencil's best obstacle changes (≈ half the cost evaluations in the paper tunnels). Voxel
  // centres inside an obstacle (or outside a geofence) contribute their hyperplane
  // d(c) + n·(p − c) instead, so a sample there is pushed out along n. Lookups are cached per
  // optimisation (the map is constant during one).
  bool collision_stencil = true;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("weight_time", &MincoParams::weight_time, "λ_t, 1/s");
    v.field("weight_smoothness", &MincoParams::weight_smoothness, "λ_s, s⁵/m²");
    v.field("weight_dynamics", &MincoParams::weight_dynamics, "λ_d");
    v.field("weight_collision", &MincoParams::weight_collision, "λ_c, 1/(m²·s)");
    v.field("a_max_m_s2", &MincoParams::a_max_m_s2, "acceleration limit a_max, m/s²");
    v.field("j_max_m_s3", &MincoParams::j_max_m_s3, "jerk limit j_max, m/s³");
    v.field("safety_margin_m", &MincoParams::safety_margin_m, "C_o: penalty starts when the distance field drops below");
    v.field("samples_per_piece", &MincoParams::samples_per_piece, "sample intervals per piece for J_d and J_c");
    v.field("penalty_smoothing", &MincoParams::penalty_smoothing, "μ of the C¹ hinge, in the squared units of each limit");
    v.field("limit_scale", &MincoParams::limit_scale, "fraction of v/a/j limits used inside the cost");
    v.field("max_iterations", &MincoParams::max_iterations, "L-BFGS iteration limit");
    v.field("rel_cost_tolerance", &MincoParams::rel_cost_tolerance, "Stop when J changed relatively by less over 3 iterations. With the stencil's continuous J_c, 1e-3 ends within 0.5 % of the cost that 1e-4 reaches, in 2–3× fewer evaluations (planner_bench, paper tunnels).");
    v.field("grad_tolerance", &MincoParams::grad_tolerance, "‖∂J/∂x‖ relative to max(1, ‖x‖)");
    v.field("memory", &MincoParams::memory, "L-BFGS history");
    v.field("collision_stencil", &MincoParams::collision_stencil, "J_c's obstacle distance for a sample: the smallest over the 8 voxels around the sample of the distance to the nearest obstacle point that the distance field holds for each voxel's centre (true), or the field's hyperplane at the sample itself (false). The field keeps one nearest obstacle per voxel, so looked up at the sample it switches at voxel faces and d_o(p) jumps there, which stalls line searches; the 8-voxel minimum is continuous except where the stencil's best obstacle changes (≈ half the cost evaluations in the paper tunnels). Voxel centres inside an obstacle (or outside a geofence) contribute their hyperplane d(c) + n·(p − c) instead, so a sample there is pushed out along n. Lookups are cached per optimisation (the map is constant during one).");
  }
  void validate() const;
};

struct MincoInfo {
  int iterations = 0;
  int evaluations = 0;
  double cost = kNaN;
  double cost_time = kNaN, cost_smoothness = kNaN, cost_dynamics = kNaN, cost_collision = kNaN;
  bool converged = false;  // false: stopped by the iteration cap or a line-search failure
  bool line_search_failed = false;  // L-BFGS stopped early; the best point evaluated is returned
};

class MincoOptimizer {
 public:
  explicit MincoOptimizer(const MincoParams& params = MincoParams());
  void reset(const MincoParams& params);
  const MincoParams& params() const { return params_; }

  // Problem set-up: fixed ends, obstacle map (nullptr: no collision term) and speed limit.
  void setProblem(const BoundaryState& head, const BoundaryState& tail, int pieces, const ObstacleMap* map,
                  const SpeedLimitProfile& v_max);
  int numVariables() const { return 3 * (m_ - 1) + m_; }
  Eigen::VectorXd pack(const Eigen::Matrix3Xd& W, const Eigen::VectorXd& T) const;
  void unpack(const Eigen::VectorXd& x, Eigen::Matrix3Xd* W, Eigen::VectorXd* T) const;
  // J(x) and ∂J/∂x (grad may be nullptr). Fills the per-term breakdown of the last call.
  double cost(const Eigen::VectorXd& x, Eigen::VectorXd* grad);
  void addPiecePenalties(int g, double t_start, double* Jd, double* Jc);
  const MincoInfo& lastBreakdown() const { return last_; }

  // Full solve from the initial via-points W0 (3×(M−1)) and durations T0 (M). The result
  // starts at absolute time t0_s. Status kOk, kSolverFailed (no finite solution; out untouched)
  // or kInvalidInput.
  Status optimize(const BoundaryState& head, const BoundaryState& tail, const Eigen::Matrix3Xd& W0,
                  const Eigen::VectorXd& T0, const ObstacleMap* map, const SpeedLimitProfile& v_max,
                  double t0_s, double yaw_rad, PolynomialTrajectory* out, MincoInfo* info = nullptr);

  const MincoQuintic& minco() const { return minco_; }
  // d_o(p) and its normal n^o as J_c sees them (MincoParams::collision_stencil), on the map of
  // the last setProblem()/optimize(); requires a map.
  double obstacleDistance(const Vec3& p, Vec3* normal);

 private:
  MincoParams params_;
  MincoQuintic minco_;
  const ObstacleMap* map_ = nullptr;
  SpeedLimitProfile vmax_;
  int m_ = 0;
  MincoInfo last_;
  Eigen::Matrix3Xd W_, gW_;
  Eigen::VectorXd T_, gT_;
  Eigen::MatrixX3d gc_;
  Eigen::VectorXd piece_slope_sum_;
  // Direct-mapped cache of the stencils (what the map says at each voxel centre of a 2×2×2
  // block, keyed by the block's lower corner), valid for one optimize(). Compact: floats are
  // ample for points within a map, and 2^13 entries stay in cache.
  struct VoxelStencil {
    std::uint64_t key = ~std::uint64_t{0};
    std::uint32_t generation = 0;
    std::uint16_t has_obstacle = 0;  // bit c: voxel c has an obstacle within the maximum distance
    std::uint16_t is_plane = 0;      // bit c: voxel c's centre is inside an obstacle: use its plane
    float v[8][3] = {};   // nearest obstacle point s (point) or outward normal n (plane)
    float offset[8] = {};  // point: |c − s| − d(c) (half a voxel for voxels); plane: d(c) − n·c
  };
  const VoxelStencil& stencil(std::int64_t i, std::int64_t j, std::int64_t k) {
    const std::uint64_t key = voxelKey(i, j, k);
    const VoxelStencil& e = voxel_cache_[voxelSlot(key)];
    return (e.key == key && e.generation == generation_) ? e : fillStencil(i, j, k, key);
  }
  static std::uint64_t voxelKey(std::int64_t i, std::int64_t j, std::int64_t k) {
    // 21 bits per axis (±1e6 voxels around the bounds' corner) identify the voxel.
    constexpr std::int64_t kBias = std::int64_t{1} << 20;
    return (static_cast<std::uint64_t>(i + kBias) << 42) | (static_cast<std::uint64_t>(j + kBias) << 21) |
           static_cast<std::uint64_t>(k + kBias);
  }
  std::size_t voxelSlot(std::uint64_t key) const {
    return static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> 51) & (voxel_cache_.size() - 1);
  }
  const VoxelStencil& fillStencil(std::int64_t i, std::int64_t j, std::int64_t k, std::uint64_t key);
  std::vector<VoxelStencil> voxel_cache_;
  // The map's constants, read once per problem (virtual calls in the hot loop otherwise).
  double map_res_ = 0.0, map_max_distance_ = 0.0;
  Vec3 map_min_ = Vec3::Zero();
  std::uint32_t generation_ = 0;
};

}  // namespace dapcf
