#include "dapcf/estimation/error_state_filter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <deque>
#include <functional>
#include <random>

#include "alloc_counter.hpp"
#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

using namespace dapcf;

namespace {

constexpr double kG = 9.81;

Vec3 rotationVectorOf(Vec4 q) {
  q.normalize();
  if (q(0) < 0.0) q = -q;
  const double n = q.tail<3>().norm();
  return n < 1e-12 ? Vec3(2.0 * q.tail<3>()) : Vec3((2.0 * std::atan2(n, q(0)) / n) * q.tail<3>());
}

// A smooth 3-D flight (sinusoids in position, a body rate of a few 0.1 rad/s) with its IMU and
// its odometry, both noisy, the odometry delivered `latency_s` after its stamp.
struct Truth {
  double t = 0.0;
  Vec3 p, v, a;
  Vec4 q = Vec4(1, 0, 0, 0);
  Vec3 w;
  Vec3 ba = Vec3::Zero(), bg = Vec3::Zero();
};

class Flight {
 public:
  struct Config {
    double imu_hz = 200.0;  // the Mid-360's built-in IMU rate
    double odom_hz = 10.0;  // one LIO output per LiDAR frame
    double latency_s = 0.05;
    double pos_std = 0.02, att_std = 0.005;
    bool give_velocity = false;
    double vel_std = 0.02;
    double motion = 1.0;  // scales the trajectory (0: hover)
    ErrorStateFilterParams filter;
  };
  Flight(const Config& c, std::uint64_t seed) : c_(c), rng_(seed) {
    truth_.ba = gauss3(c.filter.initial_accel_bias_std);
    truth_.bg = gauss3(c.filter.initial_gyro_bias_std);
    kinematics(0.0);
  }
  const Truth& truth() const { return truth_; }
  double dt() const { return 1.0 / c_.imu_hz; }

  // Advances the truth by one IMU period (attitude integrated in 20 sub-steps) and returns the
  // IMU sample of the new time; odometry stamped at or before it is queued.
  ImuSample step() {
    const int sub = 20;
    const double h = dt() / sub;
    for (int i = 0; i < sub; ++i) {
      const double tm = truth_.t + (i + 0.5) * h;
      truth_.q = quatMultiply(truth_.q, quatFromRotationVector(h * bodyRate(tm))).normalized();
    }
    truth_.t += dt();
    truth_.ba += gauss3(c_.filter.accel_bias_walk * std::sqrt(dt()));
    truth_.bg += gauss3(c_.filter.gyro_bias_walk * std::sqrt(dt()));
    kinematics(truth_.t);
    const Mat3 R = rotationFromWxyz<double>(truth_.q);
    ImuSample m;
    m.t_s = truth_.t;
    m.specific_force_B = R.transpose() * (truth_.a - Vec3(0, 0, -kG)) + truth_.ba +
                         gauss3(c_.filter.accel_noise_density * std::sqrt(c_.imu_hz));
    m.gyro_B = truth_.w + truth_.bg + gauss3(c_.filter.gyro_noise_density * std::sqrt(c_.imu_hz));
    const long k = std::lround(truth_.t * c_.odom_hz * 1e6);
    if (k % 1000000 == 0) queue_.push_back(odometry());
    return m;
  }
  // The odometry samples whose delivery time has come by t.
  template <class F>
  void deliver(double t, F&& f) {
    while (!queue_.empty() && queue_.front().t_s + c_.latency_s <= t + 1e-9) {
      f(queue_.front());
      queue_.pop_front();
    }
  }
  OdometrySample odometry() {
    OdometrySample o;
    o.t_s = truth_.t;
    o.p_W = truth_.p + gauss3(c_.pos_std);
    o.q_WB = quatMultiply(truth_.q, quatFromRotationVector(gauss3(c_.att_std))).normalized();
    if (c_.give_velocity) o.v_W = truth_.v + gauss3(c_.vel_std);
    o.position_information_W = Mat3::Identity() / (c_.pos_std * c_.pos_std);
    o.attitude_std_rad = c_.att_std;
    return o;
  }
  Vec3 gauss3(double s) { return Vec3(s * n_(rng_), s * n_(rng_), s * n_(rng_)); }

 private:
  Vec3 bodyRate(double t) const {
    return c_.motion * Vec3(0.3 * std::sin(1.1 * t), 0.25 * std::cos(0.7 * t), 0.4 * std::sin(0.5 * t + 0.3));
  }
  void kinematics(double t) {
    const double m = c_.motion;
    const Vec3 A(1.5, 1.0, 0.4), W(0.6, 0.9, 1.3);
    for (int i = 0; i < 3; ++i) {
      truth_.p(i) = m * A(i) * std::sin(W(i) * t);
      truth_.v(i) = m * A(i) * W(i) * std::cos(W(i) * t);
      truth_.a(i) = -m * A(i) * W(i) * W(i) * std::sin(W(i) * t);
    }
    truth_.w = bodyRate(t);
  }

  Config c_;
  Truth truth_;
  std::deque<OdometrySample> queue_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> n_{0.0, 1.0};
};

// The truth dt_s after now, to first order, as a perfect odometry sample.
OdometrySample noiseless(const Truth& tr, double dt_s) {
  OdometrySample o;
  o.t_s = tr.t + dt_s;
  o.p_W = tr.p + tr.v * dt_s;
  o.q_WB = tr.q;
  o.position_information_W = Mat3::Identity() / (0.02 * 0.02);
  o.attitude_std_rad = 0.005;
  return o;
}

Vec15 errorOf(const FilterState& x, const Truth& tr) {
  Vec15 e;
  e.segment<3>(ex::kP) = tr.p - x.p_W;
  e.segment<3>(ex::kV) = tr.v - x.v_W;
  e.segment<3>(ex::kTheta) = rotationVectorOf(quatMultiply(quatConjugate(x.q_WB), tr.q));
  e.segment<3>(ex::kBa) = tr.ba - x.accel_bias_B;
  e.segment<3>(ex::kBg) = tr.bg - x.gyro_bias_B;
  return e;
}

// Quantile of χ²(k) by the Wilson–Hilferty cube-root normal approximation (accurate to < 1 %
// for k in the hundreds), z the standard normal quantile.
double chi2Quantile(double k, double z) {
  const double a = 2.0 / (9.0 * k);
  return k * std::pow(1.0 - a + z * std::sqrt(a), 3);
}

// Feeds the flight's IMU and delayed odometry to a filter (the first odometry initialises it).
void fly(Flight& f, ErrorStateFilter& kf, double until_s, const std::function<void(double)>& each = {}) {
  // t = 0, undelayed, to start; its velocity drawn from the filter's initial velocity spread.
  OdometrySample o0 = f.odometry();
  o0.v_W = f.truth().v + f.gauss3(kf.params().initial_velocity_std_m_s);
  ASSERT_EQ(kf.addOdometry(o0), Status::kOk);
  while (f.truth().t < until_s - 1e-9) {
    const ImuSample m = f.step();
    ASSERT_EQ(kf.addImu(m), Status::kOk);
    f.deliver(m.t_s, [&](const OdometrySample& o) { EXPECT_EQ(kf.addOdometry(o), Status::kOk); });
    if (each) each(m.t_s);
  }
}

}  // namespace

// Consistency: the normalised estimation error squared of the 15-D error state, averaged over
// 20 seeds, lies inside the two-sided 99 % χ²(15·20)/20 interval at (nearly) every checkpoint of
// a 3-D flight with IMU noise, bias walk and 10 Hz odometry delayed by 50 ms. A wrong sign or a
// missing term in F or Q leaves it far outside.
TEST(ErrorStateFilter, NeesWithinChiSquareBoundsOverSeeds) {
  const int seeds = 20;
  const double t_end = 12.0, burn_in = 2.0, every = 0.25;
  const int checkpoints = static_cast<int>((t_end - burn_in) / every) + 1;
  std::vector<double> nees(checkpoints, 0.0);
  Flight::Config cfg;
  for (int s = 0; s < seeds; ++s) {
    Flight f(cfg, 100 + s);
    ErrorStateFilter kf(kG, cfg.filter);
    fly(f, kf, t_end, [&](double t) {
      const double c = (t - burn_in) / every;
      if (c < -1e-9 || std::abs(c - std::round(c)) > 1e-6) return;
      const Vec15 e = errorOf(kf.state(), f.truth());
      nees[static_cast<int>(std::round(c))] += e.dot(kf.covariance().ldlt().solve(e)) / seeds;
    });
  }
  const double k = 15.0 * seeds;
  const double lo = chi2Quantile(k, -2.576) / seeds, hi = chi2Quantile(k, 2.576) / seeds;
  int inside = 0;
  double mean = 0.0;
  for (double n : nees) {
    inside += (n >= lo && n <= hi) ? 1 : 0;
    mean += n / checkpoints;
  }
  std::printf("ANEES mean %.2f, %d of %d checkpoints inside [%.2f, %.2f]\n", mean, inside, checkpoints, lo, hi);
  EXPECT_GE(inside, static_cast<int>(0.9 * checkpoints)) << "bounds [" << lo << ", " << hi << "], mean " << mean;
  EXPECT_NEAR(mean, 15.0, 1.5);
}

// A delayed measurement corrects the state of its own time: the filter that gets the odometry
// 50 ms late (between IMU samples too) ends in exactly the state of one that got it at once.
// Applying the same measurement to the present state instead leaves it centimetres off.
TEST(ErrorStateFilter, DelayedOdometryCorrectsThePastState) {
  Flight::Config now_cfg, late_cfg;
  now_cfg.latency_s = 0.0;
  late_cfg.latency_s = 0.05;
  now_cfg.odom_hz = late_cfg.odom_hz = 10.0;
  Flight now(now_cfg, 7), late(late_cfg, 7);
  ErrorStateFilter kf_now(kG, now_cfg.filter), kf_late(kG, late_cfg.filter), kf_present(kG, late_cfg.filter);
  OdometrySample first_now = now.odometry();
  first_now.v_W = now.truth().v;
  kf_now.addOdometry(first_now);
  OdometrySample first = late.odometry();  // one draw each, so both flights stay identical
  first.v_W = late.truth().v;
  kf_late.addOdometry(first);
  kf_present.addOdometry(first);
  for (int i = 0; i < 400; ++i) {  // 2 s
    const ImuSample a = now.step(), b = late.step();
    ASSERT_EQ(kf_now.addImu(a), Status::kOk);
    ASSERT_EQ(kf_late.addImu(b), Status::kOk);
    ASSERT_EQ(kf_present.addImu(b), Status::kOk);
    now.deliver(a.t_s, [&](const OdometrySample& o) { ASSERT_EQ(kf_now.addOdometry(o), Status::kOk); });
    late.deliver(b.t_s, [&](const OdometrySample& o) {
      ASSERT_EQ(kf_late.addOdometry(o), Status::kOk);
      OdometrySample restamped = o;  // the mistake: the measurement taken as of its arrival
      restamped.t_s = b.t_s;
      ASSERT_EQ(kf_present.addOdometry(restamped), Status::kOk);
    });
  }
  // One more measurement stamped between two IMU samples, after the latest: the undelayed
  // filter holds it until the IMU passes its time, the delayed one rolls back into the interval.
  OdometrySample mid = noiseless(now.truth(), 0.0025);
  EXPECT_EQ(kf_now.addOdometry(mid), Status::kOk);
  for (int i = 0; i < 16; ++i) {
    const ImuSample a = now.step(), b = late.step();
    kf_now.addImu(a);
    kf_late.addImu(b);
    now.deliver(a.t_s, [&](const OdometrySample& o) { ASSERT_EQ(kf_now.addOdometry(o), Status::kOk); });
    late.deliver(b.t_s, [&](const OdometrySample& o) { ASSERT_EQ(kf_late.addOdometry(o), Status::kOk); });
    if (std::abs(b.t_s - (mid.t_s + late_cfg.latency_s)) < 0.0026 && b.t_s >= mid.t_s + late_cfg.latency_s)
      EXPECT_EQ(kf_late.addOdometry(mid), Status::kOk);
  }
  const FilterState& x_now = kf_now.state();
  const FilterState& x_late = kf_late.state();
  EXPECT_LT((x_now.p_W - x_late.p_W).norm(), 1e-9);
  EXPECT_LT((x_now.v_W - x_late.v_W).norm(), 1e-9);
  EXPECT_LT((x_now.q_WB - x_late.q_WB).norm(), 1e-9);
  EXPECT_LT((kf_now.covariance() - kf_late.covariance()).norm(), 1e-12);
  EXPECT_EQ(kf_late.lastUpdateTime(), mid.t_s);
  // Against the truth: within 3σ of the filter's own position uncertainty; the present-state
  // variant is outside it.
  const double sigma = kf_late.degeneracy().position_std_max_m;
  const double err_late = (x_late.p_W - late.truth().p).norm(), err_present = (kf_present.state().p_W - late.truth().p).norm();
  std::printf("position 1σ %.4f m; error: delayed filter %.4f m, applied to the present state %.4f m\n", sigma, err_late,
              err_present);
  EXPECT_LT(err_late, 3.0 * sigma);
  EXPECT_GT(err_present, 3.0 * sigma);
  FilterState past;
  ASSERT_EQ(kf_late.stateAt(mid.t_s, &past), Status::kOk);
  EXPECT_LT((past.p_W - mid.p_W).norm(), 3.0 * sigma);
}

// A straight tunnel's axis (30° from x): the odometry reports no information along it and a
// position 0.5 m off along it (dead-reckoned drift). The estimate is not pulled along the axis,
// stays corrected across it, and its variance along the axis grows as the IMU integration of that
// axis predicts: the 1-D position–velocity–bias chain from the covariance at the start of the
// degenerate phase, driven by the accelerometer's noise and bias walk.
TEST(ErrorStateFilter, DegenerateAxisDriftsAsTheImuIntegrationPredicts) {
  Flight::Config cfg;
  cfg.motion = 0.0;  // hover: R = I, specific force (0, 0, g)
  cfg.att_std = 1e-4;  // tilt known, so its coupling into the axis is negligible
  cfg.give_velocity = true;
  Flight f(cfg, 3);
  ErrorStateFilter kf(kG, cfg.filter);
  fly(f, kf, 3.0);  // constrained in every direction
  const Vec3 axis(std::cos(M_PI / 6), std::sin(M_PI / 6), 0.0);
  // Start of the degenerate phase: the axis channel of the filter's own covariance.
  const Mat15 P0 = kf.covariance();
  Eigen::Matrix3d C;  // [x, v, b] along the axis
  const int idx[3] = {ex::kP, ex::kV, ex::kBa};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C(r, c) = axis.dot(P0.block<3, 3>(idx[r], idx[c]) * axis);
  const double x0 = axis.dot(kf.state().p_W - f.truth().p);
  const double dt = f.dt();
  const double qa = std::pow(cfg.filter.accel_noise_density, 2) * dt, qb = std::pow(cfg.filter.accel_bias_walk, 2) * dt;
  Eigen::Matrix3d Phi;
  Phi << 1, dt, -0.5 * dt * dt, 0, 1, -dt, 0, 0, 1;
  double t_next_check = 4.0;
  while (f.truth().t < 9.0 - 1e-9) {
    const ImuSample m = f.step();
    kf.addImu(m);
    C = Phi * C * Phi.transpose();
    C(1, 1) += qa;
    C(2, 2) += qb;
    if (std::lround(m.t_s * 1000.0) % 100 == 0) {  // 10 Hz, undelayed here
      OdometrySample o = f.odometry();
      o.p_W = f.truth().p + 0.5 * axis;  // 0.5 m off along the axis
      Mat3 info = Mat3::Identity() / (cfg.pos_std * cfg.pos_std);
      info -= axis * axis.transpose() * info(0, 0);  // nothing along the axis
      o.position_information_W = info;
      o.degenerate_directions = 1;
      ASSERT_EQ(kf.addOdometry(o), Status::kOk);
      EXPECT_EQ(kf.degeneracy().degenerate_directions, 1);
    }
    if (m.t_s >= t_next_check - 1e-9) {
      t_next_check += 1.0;
      const double var = axis.dot(kf.covariance().block<3, 3>(ex::kP, ex::kP) * axis);
      EXPECT_NEAR(var / C(0, 0), 1.0, 0.1) << "t = " << m.t_s;
      EXPECT_GT(C(0, 0), 1.5 * axis.dot(P0.block<3, 3>(ex::kP, ex::kP) * axis));
      const double along = axis.dot(kf.state().p_W - f.truth().p);
      EXPECT_LT(std::abs(along - x0), 3.0 * std::sqrt(C(0, 0)) + 1e-3) << "pulled along the axis at t = " << m.t_s;
      // Across it, still corrected: the variance stays that of the measurements.
      const Vec3 across(-axis.y(), axis.x(), 0.0);
      EXPECT_LT(across.dot(kf.covariance().block<3, 3>(ex::kP, ex::kP) * across), std::pow(cfg.pos_std, 2));
      EXPECT_LT(std::abs(across.dot(kf.state().p_W - f.truth().p)), 3.0 * cfg.pos_std);
      const DegeneracyIndicator d = kf.degeneracy();
      EXPECT_NEAR(d.position_std_max_m, std::sqrt(var), 1e-9);
      EXPECT_GT(std::abs(d.least_constrained_W.dot(axis)), 0.99);
    }
  }
  // The bias along the axis is not observable there: its variance has not shrunk.
  EXPECT_GT(axis.dot(kf.covariance().block<3, 3>(ex::kBa, ex::kBa) * axis), 0.9 * C(2, 2));
}

// With degenerate_velocity_std_m_s the odometry's velocity along the degenerate axis is still
// fused (a LIO's own dead reckoning there): the axis position no longer random-walks as the IMU
// integration does (its variance stays well below the no-velocity prediction of the test above),
// and it is still not pulled to the 0.5 m offset of the reported position.
TEST(ErrorStateFilter, DegenerateAxisVelocityBoundsTheDriftWhenFused) {
  Flight::Config cfg;
  cfg.motion = 0.0;
  cfg.att_std = 1e-4;
  cfg.give_velocity = true;
  cfg.filter.degenerate_velocity_std_m_s = 0.02;
  Flight f(cfg, 3);
  ErrorStateFilter kf(kG, cfg.filter);
  fly(f, kf, 3.0);
  const Vec3 axis(std::cos(M_PI / 6), std::sin(M_PI / 6), 0.0);
  ErrorStateFilterParams without = cfg.filter;
  without.degenerate_velocity_std_m_s = 0.0;
  Flight g(cfg, 3);
  ErrorStateFilter kg(kG, without);
  fly(g, kg, 3.0);
  const double x0 = axis.dot(kf.state().p_W - f.truth().p);
  while (f.truth().t < 9.0 - 1e-9) {
    const ImuSample m = f.step(), mg = g.step();
    kf.addImu(m);
    kg.addImu(mg);
    if (std::lround(m.t_s * 1000.0) % 100 == 0) {
      for (auto [flight, filter] : {std::pair<Flight*, ErrorStateFilter*>{&f, &kf}, {&g, &kg}}) {
        OdometrySample o = flight->odometry();
        o.p_W = flight->truth().p + 0.5 * axis;
        Mat3 info = Mat3::Identity() / (cfg.pos_std * cfg.pos_std);
        info -= axis * axis.transpose() * info(0, 0);
        o.position_information_W = info;
        o.degenerate_directions = 1;
        ASSERT_EQ(filter->addOdometry(o), Status::kOk);
      }
    }
  }
  const double var = axis.dot(kf.covariance().block<3, 3>(ex::kP, ex::kP) * axis);
  const double var_without = axis.dot(kg.covariance().block<3, 3>(ex::kP, ex::kP) * axis);
  EXPECT_LT(var, 0.5 * var_without);
  // The axis velocity is corrected (its variance near the measurement's), the position is not.
  EXPECT_LT(axis.dot(kf.covariance().block<3, 3>(ex::kV, ex::kV) * axis), 2.0 * 0.02 * 0.02);
  EXPECT_LT(std::abs(axis.dot(kf.state().p_W - f.truth().p) - x0), 3.0 * std::sqrt(var) + 1e-3);
  EXPECT_EQ(kf.degeneracy().degenerate_directions, 1);
}

// The same with the source's own count of degenerate directions missing: an information below
// min_position_information_per_m2 is not used either.
TEST(ErrorStateFilter, SmallInformationIsNotUsedEvenIfTheSourceDoesNotFlagIt) {
  Flight::Config cfg;
  cfg.motion = 0.0;
  Flight f(cfg, 4);
  ErrorStateFilter kf(kG, cfg.filter);
  fly(f, kf, 1.0);
  const double x_before = kf.state().p_W.x();
  for (int i = 0; i < 40; ++i) kf.addImu(f.step());
  OdometrySample o = f.odometry();
  o.p_W.x() += 1.0;
  o.position_information_W = Vec3(0.5 * cfg.filter.min_position_information_per_m2, 2500.0, 2500.0).asDiagonal();
  o.degenerate_directions = 0;
  ASSERT_EQ(kf.addOdometry(o), Status::kOk);
  EXPECT_EQ(kf.degeneracy().degenerate_directions, 1);
  EXPECT_LT(std::abs(kf.state().p_W.x() - x_before), 0.01);
}

TEST(ErrorStateFilter, RefusesBadAndOutOfOrderSamples) {
  ErrorStateFilterParams p;
  ErrorStateFilter kf(kG, p);
  ImuSample m;
  m.t_s = 0.0;
  m.specific_force_B = Vec3(0, 0, kG);
  m.gyro_B.setZero();
  EXPECT_EQ(kf.addImu(m), Status::kOk);
  EXPECT_EQ(kf.addImu(m), Status::kInvalidInput);  // same time
  ImuSample bad = m;
  bad.t_s = 0.001;
  bad.gyro_B.x() = kNaN;
  EXPECT_EQ(kf.addImu(bad), Status::kInvalidInput);
  OdometrySample o;
  o.t_s = 0.0;
  o.p_W.setZero();
  o.q_WB = Vec4(1, 0, 0, 0);
  EXPECT_EQ(kf.addOdometry(o), Status::kOk);
  EXPECT_TRUE(kf.initialized());
  EXPECT_EQ(kf.addOdometry(o), Status::kInvalidInput);  // not after the last applied
  for (int i = 1; i <= 400; ++i) {
    m.t_s = i * 0.001;
    ASSERT_EQ(kf.addImu(m), Status::kOk);
  }
  o.t_s = 0.05;  // older than the 0.3 s history
  EXPECT_EQ(kf.addOdometry(o), Status::kInvalidInput);
  o.t_s = 0.39;
  o.p_W.x() = kNaN;
  EXPECT_EQ(kf.addOdometry(o), Status::kInvalidInput);
  EXPECT_EQ(kf.refusedOdometry(), 3u);
  // Hover with exact IMU: the state stays put, and stateAt interpolates inside the history.
  FilterState s;
  ASSERT_EQ(kf.stateAt(0.2005, &s), Status::kOk);
  EXPECT_LT(s.p_W.norm(), 1e-9);
  EXPECT_EQ(kf.stateAt(-1.0, &s), Status::kNotReady);
  ErrorStateFilterParams badp;
  badp.history_s = 0.0;
  EXPECT_THROW(ErrorStateFilter(kG, badp), ConfigError);
}

TEST(ErrorStateFilter, HotPathAllocatesNothing) {
  Flight::Config cfg;
  cfg.imu_hz = 1000.0;
  Flight f(cfg, 9);
  ErrorStateFilter kf(kG, cfg.filter);
  kf.addOdometry(f.odometry());
  std::vector<ImuSample> imu;
  std::vector<OdometrySample> odo;
  imu.reserve(2000);
  odo.reserve(64);
  for (int i = 0; i < 2000; ++i) {
    imu.push_back(f.step());
    f.deliver(imu.back().t_s, [&](const OdometrySample& o) { odo.push_back(o); });
  }
  const long before = dapcf::testing::allocationCount();
  std::size_t next = 0;
  FilterState s;
  for (const ImuSample& m : imu) {
    kf.addImu(m);
    while (next < odo.size() && odo[next].t_s + cfg.latency_s <= m.t_s + 1e-9) kf.addOdometry(odo[next++]);
    kf.stateAt(m.t_s - 0.01, &s);
    (void)kf.degeneracy();
  }
  EXPECT_EQ(dapcf::testing::allocationCount() - before, 0);
  EXPECT_GT(next, 15u);
  EXPECT_EQ(kf.refusedOdometry(), 0u);
}
