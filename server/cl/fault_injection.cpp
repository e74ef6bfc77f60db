#include "cl/fault_injection.hpp"

#include <atomic>
#include <cstdlib>
#include <limits>

namespace hbake::cl {
namespace {

constexpr std::size_t kMinWorkItems = 16384;

struct Plan {
  std::string device;  // empty: no injection
  long long failures = std::numeric_limits<long long>::max();
};

Plan read_plan() {
  Plan p;
  const char* env = std::getenv("HBAKE_INJECT_DEVICE_ERROR");
  if (!env || !*env) return p;
  std::string v = env;
  // The device id holds a colon itself ("pocl:0"): a count is a last ":N" of digits only.
  if (const auto at = v.rfind(':');
      at != std::string::npos && at + 1 < v.size() &&
      v.find_first_not_of("0123456789", at + 1) == std::string::npos && v.find(':') != at) {
    p.failures = std::atoll(v.c_str() + at + 1);
    v.resize(at);
  }
  p.device = v;
  return p;
}

}  // namespace

bool injected_launch_failure(const std::string& device_id, std::size_t work_items) {
  static const Plan plan = read_plan();
  static std::atomic<long long> failed{0};
  if (plan.device.empty() || device_id != plan.device || work_items < kMinWorkItems) return false;
  return failed.fetch_add(1) < plan.failures;
}

}  // namespace hbake::cl
