#include "service/metrics.hpp"

#include <sstream>

namespace hbake::service {
namespace {
constexpr double kBounds[] = {0.001, 0.005, 0.01, 0.05, 0.1, 0.5, 1, 2, 5, 10, 30, 60, 300};
constexpr std::size_t kBucketCount = sizeof(kBounds) / sizeof(kBounds[0]);
}  // namespace

void Metrics::observe_stage(const std::string& stage, double seconds) {
  std::lock_guard lock(mutex_);
  Histogram& h = stages_[stage];
  if (h.buckets.empty()) h.buckets.assign(kBucketCount, 0);
  for (std::size_t i = 0; i < kBucketCount; ++i)
    if (seconds <= kBounds[i]) ++h.buckets[i];
  ++h.count;
  h.sum += seconds;
}

void Metrics::add_device_busy(const std::string& device, double seconds) {
  std::lock_guard lock(mutex_);
  busy_[device] += seconds;
}

void Metrics::count_request(int status) {
  std::lock_guard lock(mutex_);
  ++requests_[status];
}

void Metrics::count_job_finished(JobState state) {
  std::lock_guard lock(mutex_);
  ++finished_[state_name(state)];
}

std::string Metrics::render(const std::map<JobState, std::int64_t>& counts,
                            const HttpFront::Stats& front, const std::vector<DeviceStatus>& devices,
                            const Notifier::Counts& notify) {
  std::lock_guard lock(mutex_);
  std::ostringstream o;
  o << "# HELP hbake_queue_depth Jobs waiting for a device.\n# TYPE hbake_queue_depth gauge\n";
  const auto q = counts.find(JobState::queued);
  o << "hbake_queue_depth " << (q == counts.end() ? 0 : q->second) << "\n";
  o << "# HELP hbake_jobs Jobs in the store by state.\n# TYPE hbake_jobs gauge\n";
  for (const auto& [state, n] : counts)
    o << "hbake_jobs{state=\"" << state_name(state) << "\"} " << n << "\n";
  o << "# HELP hbake_jobs_finished_total Jobs this process finished, by final state.\n"
       "# TYPE hbake_jobs_finished_total counter\n";
  for (const auto& [state, n] : finished_)
    o << "hbake_jobs_finished_total{state=\"" << state << "\"} " << n << "\n";
  o << "# HELP hbake_stage_duration_seconds Time per bake stage.\n"
       "# TYPE hbake_stage_duration_seconds histogram\n";
  for (const auto& [stage, h] : stages_) {
    for (std::size_t i = 0; i < kBucketCount; ++i)
      o << "hbake_stage_duration_seconds_bucket{stage=\"" << stage << "\",le=\"" << kBounds[i]
        << "\"} " << h.buckets[i] << "\n";
    o << "hbake_stage_duration_seconds_bucket{stage=\"" << stage << "\",le=\"+Inf\"} " << h.count
      << "\n";
    o << "hbake_stage_duration_seconds_sum{stage=\"" << stage << "\"} " << h.sum << "\n";
    o << "hbake_stage_duration_seconds_count{stage=\"" << stage << "\"} " << h.count << "\n";
  }
  o << "# HELP hbake_device_busy_seconds_total Time each device spent baking.\n"
       "# TYPE hbake_device_busy_seconds_total counter\n";
  for (const auto& [device, s] : busy_)
    o << "hbake_device_busy_seconds_total{device=\"" << device << "\"} " << s << "\n";
  o << "# HELP hbake_device_quarantined 1 for a device that failed attempts in a row and takes no "
       "more jobs.\n# TYPE hbake_device_quarantined gauge\n";
  for (const DeviceStatus& d : devices)
    o << "hbake_device_quarantined{device=\"" << d.id << "\"} " << (d.quarantined ? 1 : 0) << "\n";
  o << "# HELP hbake_device_failed_attempts_total Attempts that ended with a device error.\n"
       "# TYPE hbake_device_failed_attempts_total counter\n";
  for (const DeviceStatus& d : devices)
    o << "hbake_device_failed_attempts_total{device=\"" << d.id << "\"} " << d.failed << "\n";
  o << "# HELP hbake_http_requests_total HTTP responses by status.\n"
       "# TYPE hbake_http_requests_total counter\n";
  for (const auto& [status, n] : requests_)
    o << "hbake_http_requests_total{status=\"" << status << "\"} " << n << "\n";
  o << "# HELP hbake_http_connections Open connections by what the front does with them.\n"
       "# TYPE hbake_http_connections gauge\n"
       "hbake_http_connections{state=\"open\"} "
    << front.open << "\nhbake_http_connections{state=\"reading_headers\"} " << front.reading_headers
    << "\nhbake_http_connections{state=\"in_handler\"} " << front.in_handler
    << "\nhbake_http_connections{state=\"sending\"} " << front.sending << "\n";
  o << "# HELP hbake_http_connections_cut_total Connections the front closed or refused, by why.\n"
       "# TYPE hbake_http_connections_cut_total counter\n"
       "hbake_http_connections_cut_total{reason=\"deadline\"} "
    << front.timed_out << "\nhbake_http_connections_cut_total{reason=\"max_connections\"} "
    << front.refused << "\nhbake_http_connections_cut_total{reason=\"per_ip\"} " << front.over_ip
    << "\nhbake_http_connections_cut_total{reason=\"per_token\"} " << front.over_credential << "\n";
  o << "# HELP hbake_notifications_total Webhook calls of jobs this process ended, by outcome.\n"
       "# TYPE hbake_notifications_total counter\n"
       "hbake_notifications_total{result=\"delivered\"} "
    << notify.delivered << "\nhbake_notifications_total{result=\"retried\"} " << notify.retried
    << "\nhbake_notifications_total{result=\"abandoned\"} " << notify.abandoned << "\n";
  return o.str();
}

}  // namespace hbake::service
