#include "store/job_store.hpp"

#include "common/error.hpp"

namespace hbake::store {

std::string worker_of(const std::string& owner) {
  const auto slash = owner.rfind('/');
  return slash == std::string::npos ? owner : owner.substr(0, slash);
}

std::string qualified_device(const std::string& owner, const std::string& device_id) {
  return owner.substr(0, owner.find('/')) + "/" + device_id;
}

nlohmann::json worker_lost_error(const nlohmann::json& lost_attempts, int max_attempts) {
  std::string who;
  for (const auto& a : lost_attempts)
    who += (who.empty() ? "" : ", ") + std::string("attempt ") +
           std::to_string(a.value("attempt", 0)) + " on " + a.value("worker", std::string("?"));
  return {{"code", "worker_lost"},
          {"message", "the job lost its worker " + std::to_string(lost_attempts.size()) +
                          " times (--max-attempts " + std::to_string(max_attempts) +
                          "): each stopped heartbeating before the job finished: " + who},
          {"attempts", lost_attempts}};
}

nlohmann::json with_lost_attempt(nlohmann::json lost, int attempt, const std::string& worker) {
  if (!lost.is_array()) lost = nlohmann::json::array();
  lost.push_back({{"attempt", attempt}, {"worker", worker}, {"at", utc_now()}});
  return lost;
}

}  // namespace hbake::store
