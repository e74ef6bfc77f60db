// Webhooks (docs/api.md, "Notifications"): a job may name a `notify` URL when it is submitted;
// when it ends (succeeded, failed or canceled) the daemon that ended it POSTs the job resource
// there, signed with an HMAC of the body under the daemon's secret, and tries again with a
// doubling delay while the receiver refuses, fails or does not answer in time. Only hosts the
// admin allowed (--notify-allow) are ever called: a URL naming another is refused at submission.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <nlohmann/json.hpp>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

#include "service/event_log.hpp"
#include "service/store_names.hpp"

namespace hbake::service {

struct NotifyConfig {
  // "host" (any port) or "host:port", lower case; empty: no job may name a notify URL.
  std::vector<std::string> allow;
  std::string secret;  // the HMAC-SHA256 key (--notify-secret-file); required with `allow`
  int attempts = 5;    // tries per notification, the first included
  std::chrono::milliseconds timeout{10'000};     // to connect, and then for the answer
  std::chrono::milliseconds first_retry{1'000};  // the delay before the second try, then x2
};

// A notify URL taken apart: http or https, a host, a port (the scheme's by default), a path.
struct NotifyUrl {
  std::string scheme, host, target;  // target: path and query, "/" at least
  int port = 0;
};

// The URL if `config` allows a job to name it; otherwise Error(invalid_spec, field "notify")
// saying why (not http(s), user info, a fragment, a host not in --notify-allow, webhooks off).
NotifyUrl checked_notify_url(const NotifyConfig& config, const std::string& url);

// The signature header's value for a body: "sha256=" and HMAC-SHA256(secret, timestamp + "." +
// body) in hex, where timestamp is X-Hbake-Timestamp (Unix seconds): a receiver recomputes it and
// refuses an old timestamp, so a recorded delivery cannot be replayed later.
std::string notify_signature(const std::string& secret, std::int64_t timestamp,
                             const std::string& body);

class Notifier {
 public:
  struct Counts {
    std::uint64_t delivered = 0, retried = 0, abandoned = 0;
  };

  Notifier(NotifyConfig config, EventLog& log);
  // Waits for nothing: deliveries not yet made are dropped (and logged as abandoned).
  ~Notifier();
  Notifier(const Notifier&) = delete;
  Notifier& operator=(const Notifier&) = delete;

  const NotifyConfig& config() const { return config_; }
  // Job `job` (its API resource) ended and names `url`: POST it there, from another thread.
  void job_ended(const std::string& url, const nlohmann::json& job);
  Counts counts() const;

 private:
  struct Delivery {
    std::string job, url, body;
    int attempt = 0;  // tries made
    std::chrono::steady_clock::time_point due;
  };
  void run(std::stop_token stop);
  // One try at `u` (d.url, checked against the allow list now): "" when the receiver answered
  // 2xx, else what went wrong.
  std::string post(const Delivery& d, const NotifyUrl& u) const;
  void after_try(Delivery d, const std::string& problem);

  NotifyConfig config_;
  EventLog& log_;
  mutable std::mutex mutex_;
  std::condition_variable_any wake_;
  std::deque<Delivery> waiting_;  // ordered by due
  Counts counts_;
  std::vector<std::jthread> threads_;
};

// A job this process ended: its notify URL, if it names one, is told (the job's resource as the
// API shows it). The variant with an id reads the record from the store first; a store that
// cannot be read is logged, never thrown (the job's end is recorded already).
void tell_job_ended(Notifier& notifier, const JobRecord& job);
void tell_job_ended(Notifier& notifier, JobStore& store, const std::string& id);

}  // namespace hbake::service
