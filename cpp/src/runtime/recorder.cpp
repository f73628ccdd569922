#include "dapcf/runtime/recorder.hpp"

namespace dapcf {

PlanRecord PlanRecord::of(double t_s, const std::string& event, int pieces, double v_limit_m_s,
                          const PolynomialTrajectory& trajectory, std::vector<Vec3> via_points_W) {
  PlanRecord rec;
  rec.t_s = t_s;
  rec.event = event;
  rec.pieces = pieces;
  rec.duration_s = trajectory.duration();
  rec.v_limit_m_s = v_limit_m_s;
  for (double tau = trajectory.startTime(); tau <= trajectory.endTime(); tau += 0.05)
    rec.path_W.push_back(trajectory.sample(tau).p);
  rec.via_points_W = std::move(via_points_W);
  return rec;
}

Recorder::Recorder(std::size_t telemetry_capacity) {
  telemetry_.reserve(telemetry_capacity);
  events_.reserve(1024);
}

void Recorder::reserve(std::size_t telemetry_capacity) {
  std::lock_guard<std::mutex> lock(m_);
  telemetry_.reserve(telemetry_capacity);
}

std::size_t Recorder::droppedTelemetry() const {
  std::lock_guard<std::mutex> lock(m_);
  return dropped_;
}

void Recorder::telemetry(const TelemetryRecord& r) {
  std::lock_guard<std::mutex> lock(m_);
  if (telemetry_.size() < telemetry_.capacity())
    telemetry_.push_back(r);
  else
    ++dropped_;
}

void Recorder::event(double t_s, const std::string& source, const std::string& text) {
  std::lock_guard<std::mutex> lock(m_);
  events_.push_back(EventRecord{t_s, source, text});
}

void Recorder::plan(PlanRecord r) {
  std::lock_guard<std::mutex> lock(m_);
  plans_.push_back(std::move(r));
}

void Recorder::map(MapRecord r) {
  std::lock_guard<std::mutex> lock(m_);
  maps_.push_back(std::move(r));
}

namespace {
template <typename T>
std::vector<T> since(const std::vector<T>& v, std::size_t* read) {
  std::vector<T> out(v.begin() + static_cast<std::ptrdiff_t>(*read), v.end());
  *read = v.size();
  return out;
}
}  // namespace

std::vector<TelemetryRecord> Recorder::drainTelemetry() {
  std::lock_guard<std::mutex> lock(m_);
  return since(telemetry_, &telemetry_read_);
}
std::vector<EventRecord> Recorder::drainEvents() {
  std::lock_guard<std::mutex> lock(m_);
  return since(events_, &events_read_);
}
std::vector<PlanRecord> Recorder::drainPlans() {
  std::lock_guard<std::mutex> lock(m_);
  return since(plans_, &plans_read_);
}
std::vector<MapRecord> Recorder::drainMaps() {
  std::lock_guard<std::mutex> lock(m_);
  return since(maps_, &maps_read_);
}
std::vector<TelemetryRecord> Recorder::telemetryHistory() const {
  std::lock_guard<std::mutex> lock(m_);
  return telemetry_;
}
std::vector<EventRecord> Recorder::eventHistory() const {
  std::lock_guard<std::mutex> lock(m_);
  return events_;
}
std::size_t Recorder::telemetryCount() const {
  std::lock_guard<std::mutex> lock(m_);
  return telemetry_.size();
}

}  // namespace dapcf
