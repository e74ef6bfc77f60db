// Prometheus text exposition (format 0.0.4), written by hand: a few counters, gauges and one
// histogram family do not need a client library.
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "service/device_status.hpp"
#include "service/http_front.hpp"
#include "service/notifier.hpp"
#include "service/store_names.hpp"

namespace hbake::service {

class Metrics {
 public:
  void observe_stage(const std::string& stage, double seconds);
  void add_device_busy(const std::string& device, double seconds);
  void count_request(int status);
  void count_job_finished(JobState state);

  // `counts`: jobs by state from the store; `front`: the HTTP front's connections now;
  // `devices`: this daemon's devices now; `notify`: its webhook calls so far.
  std::string render(const std::map<JobState, std::int64_t>& counts, const HttpFront::Stats& front,
                     const std::vector<DeviceStatus>& devices, const Notifier::Counts& notify);

 private:
  struct Histogram {
    std::vector<std::uint64_t> buckets;  // cumulative counts per bound in kBounds
    std::uint64_t count = 0;
    double sum = 0.0;
  };
  std::mutex mutex_;
  std::map<std::string, Histogram> stages_;
  std::map<std::string, double> busy_;
  std::map<int, std::uint64_t> requests_;
  std::map<std::string, std::uint64_t> finished_;
};

}  // namespace hbake::service
