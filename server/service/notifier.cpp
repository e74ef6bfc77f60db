#include "service/notifier.hpp"

#include <httplib.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdio>

#include "common/error.hpp"
#include "common/sha256.hpp"
#include "service/job_view.hpp"

namespace hbake::service {
namespace {

using Clock = std::chrono::steady_clock;
constexpr int kThreads = 2;  // one receiver that hangs does not hold up every other

[[noreturn]] void refuse(const std::string& why) {
  throw Error(ErrorCode::invalid_spec, "notify: " + why, "notify");
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// "host" or "[v6]" and an optional ":port" of an authority.
void split_authority(const std::string& authority, NotifyUrl& u) {
  std::string port;
  if (authority.starts_with('[')) {
    const auto close = authority.find(']');
    if (close == std::string::npos) refuse("an IPv6 host without its ']'");
    u.host = authority.substr(0, close + 1);
    if (close + 1 < authority.size()) {
      if (authority[close + 1] != ':') refuse("a port must follow the host as ':PORT'");
      port = authority.substr(close + 2);
    }
  } else {
    const auto colon = authority.find(':');
    u.host = authority.substr(0, colon);
    if (colon != std::string::npos) port = authority.substr(colon + 1);
  }
  if (u.host.empty() || u.host == "[]") refuse("the URL has no host");
  for (const char c : u.host)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '-' && c != '[' &&
        c != ']' && c != ':')
      refuse("the host may hold letters, digits, '.', '-' (or an IPv6 address in [])");
  u.host = lower(u.host);
  u.port = u.scheme == "https" ? 443 : 80;
  if (port.empty()) return;
  int p = 0;
  const auto [end, ec] = std::from_chars(port.data(), port.data() + port.size(), p);
  if (ec != std::errc() || end != port.data() + port.size() || p < 1 || p > 65535)
    refuse("the port is not a number from 1 to 65535");
  u.port = p;
}

bool allowed(const NotifyConfig& config, const NotifyUrl& u) {
  const std::string with_port = u.host + ":" + std::to_string(u.port);
  return std::any_of(config.allow.begin(), config.allow.end(),
                     [&](const std::string& a) { return a == u.host || a == with_port; });
}

}  // namespace

NotifyUrl checked_notify_url(const NotifyConfig& config, const std::string& url) {
  if (config.allow.empty())
    refuse("this daemon calls no notify URLs (its admin allows hosts with --notify-allow)");
  if (url.size() > 2048) refuse("the URL is over 2048 bytes");
  for (const char c : url)
    if (static_cast<unsigned char>(c) <= 0x20 || static_cast<unsigned char>(c) >= 0x7f)
      refuse("the URL holds a space, a control or a non-ASCII byte (percent-encode them)");
  NotifyUrl u;
  const auto sep = url.find("://");
  if (sep == std::string::npos) refuse("not an absolute http:// or https:// URL");
  u.scheme = lower(url.substr(0, sep));
  if (u.scheme != "http" && u.scheme != "https") refuse("the scheme must be http or https");
  const auto rest = url.substr(sep + 3);
  if (rest.find('#') != std::string::npos) refuse("a URL with a fragment ('#')");
  const auto path_at = rest.find_first_of("/?");
  const std::string authority = rest.substr(0, path_at);
  if (authority.find('@') != std::string::npos)
    refuse("user info ('user@') in the URL; the receiver checks the signature instead");
  split_authority(authority, u);
  u.target = path_at == std::string::npos ? "/" : rest.substr(path_at);
  if (u.target.starts_with('?')) u.target = "/" + u.target;
  if (!allowed(config, u))
    refuse("host " + u.host + ":" + std::to_string(u.port) +
           " is not one this daemon may call (--notify-allow)");
  return u;
}

std::string notify_signature(const std::string& secret, std::int64_t timestamp,
                             const std::string& body) {
  return "sha256=" + hmac_sha256_hex(secret, std::to_string(timestamp) + "." + body);
}

Notifier::Notifier(NotifyConfig config, EventLog& log) : config_(std::move(config)), log_(log) {
  if (config_.allow.empty()) return;  // webhooks off: no job can name a URL
  for (int i = 0; i < kThreads; ++i)
    threads_.emplace_back([this](std::stop_token stop) { run(stop); });
}

Notifier::~Notifier() {
  for (auto& t : threads_) t.request_stop();
  wake_.notify_all();
  threads_.clear();  // joins
  for (const Delivery& d : waiting_)
    log_.write(LogLevel::warn, "notify", d.job, {{"url", d.url}, {"result", "abandoned"}},
               "job " + d.job + " notification to " + d.url + " abandoned: the daemon stopped");
}

void Notifier::job_ended(const std::string& url, const nlohmann::json& job) {
  if (url.empty() || threads_.empty()) return;
  Delivery d{job.value("id", ""), url, job.dump(), 0, Clock::now()};
  {
    std::lock_guard lock(mutex_);
    waiting_.push_front(std::move(d));
  }
  wake_.notify_one();
}

Notifier::Counts Notifier::counts() const {
  std::lock_guard lock(mutex_);
  return counts_;
}

void Notifier::run(std::stop_token stop) {
  std::unique_lock lock(mutex_);
  while (!stop.stop_requested()) {
    const auto due =
        std::min_element(waiting_.begin(), waiting_.end(),
                         [](const Delivery& a, const Delivery& b) { return a.due < b.due; });
    if (due == waiting_.end()) {
      wake_.wait(lock, stop, [this] { return !waiting_.empty(); });
      continue;
    }
    if (const Clock::time_point when = due->due; when > Clock::now()) {
      // Until then, or until a delivery due sooner arrives (a job that just ended).
      wake_.wait_until(lock, stop, when, [this, when] {
        return std::any_of(waiting_.begin(), waiting_.end(),
                           [when](const Delivery& d) { return d.due < when; });
      });
      continue;
    }
    Delivery d = std::move(*due);
    waiting_.erase(due);
    lock.unlock();
    ++d.attempt;
    std::string problem;
    try {
      problem = post(d, checked_notify_url(config_, d.url));
    } catch (const Error& e) {  // no longer allowed (the daemon restarted with another list)
      problem = e.what();
      d.attempt = config_.attempts;  // no later try would be allowed either
    }
    after_try(std::move(d), problem);
    lock.lock();
  }
}

std::string Notifier::post(const Delivery& d, const NotifyUrl& u) const {
  try {
    const std::string base = u.scheme + "://" + u.host + ":" + std::to_string(u.port);
    httplib::Client client(base);
    const auto secs = std::chrono::duration_cast<std::chrono::seconds>(config_.timeout).count();
    const auto usecs =
        std::chrono::duration_cast<std::chrono::microseconds>(config_.timeout).count() % 1'000'000;
    client.set_connection_timeout(secs, usecs);
    client.set_read_timeout(secs, usecs);
    client.set_write_timeout(secs, usecs);
    client.set_follow_location(false);  // a redirect could lead anywhere: not followed
    const std::int64_t now = std::chrono::duration_cast<std::chrono::seconds>(
                                 std::chrono::system_clock::now().time_since_epoch())
                                 .count();
    const httplib::Headers headers = {
        {"User-Agent", "hbaked/" HBAKE_VERSION},
        {"X-Hbake-Event", "job.ended"},
        {"X-Hbake-Delivery", d.job + "-" + std::to_string(d.attempt)},
        {"X-Hbake-Timestamp", std::to_string(now)},
        {"X-Hbake-Signature", notify_signature(config_.secret, now, d.body)},
    };
    const auto r = client.Post(u.target, headers, d.body, "application/json");
    if (!r) return "no answer: " + httplib::to_string(r.error());
    if (r->status < 200 || r->status > 299) return "answered " + std::to_string(r->status);
    return "";
  } catch (const std::exception& e) {
    return std::string("the request failed: ") + e.what();
  }
}

void Notifier::after_try(Delivery d, const std::string& problem) {
  const nlohmann::json fields = {{"url", d.url}, {"attempt", d.attempt}};
  if (problem.empty()) {
    {
      std::lock_guard lock(mutex_);
      ++counts_.delivered;
    }
    nlohmann::json f = fields;
    f["result"] = "delivered";
    log_.write(
        LogLevel::info, "notify", d.job, f,
        "job " + d.job + " notified " + d.url + " (attempt " + std::to_string(d.attempt) + ")");
    return;
  }
  nlohmann::json f = fields;
  f["error"] = problem;
  if (d.attempt >= config_.attempts) {
    {
      std::lock_guard lock(mutex_);
      ++counts_.abandoned;
    }
    f["result"] = "abandoned";
    log_.write(LogLevel::error, "notify", d.job, f,
               "job " + d.job + " notification to " + d.url + " abandoned after " +
                   std::to_string(d.attempt) + " attempts: " + problem);
    return;
  }
  const auto delay = config_.first_retry * (1 << std::min(d.attempt - 1, 16));
  f["result"] = "retry";
  f["retry_seconds"] = std::chrono::duration<double>(delay).count();
  log_.write(
      LogLevel::warn, "notify", d.job, f,
      "job " + d.job + " notification to " + d.url + " failed (attempt " +
          std::to_string(d.attempt) + "): " + problem + "; again in " +
          std::to_string(std::chrono::duration_cast<std::chrono::milliseconds>(delay).count()) +
          " ms");
  d.due = Clock::now() + delay;
  {
    std::lock_guard lock(mutex_);
    ++counts_.retried;
    waiting_.push_back(std::move(d));
  }
  wake_.notify_one();
}

void tell_job_ended(Notifier& notifier, const JobRecord& job) {
  if (job.notify.empty() || !is_final(job.state)) return;
  notifier.job_ended(job.notify, to_api_json(job));
}

void tell_job_ended(Notifier& notifier, JobStore& store, const std::string& id) {
  try {
    if (const auto job = store.get(id)) tell_job_ended(notifier, *job);
  } catch (const Error& e) {
    std::fprintf(stderr, "hbaked: job %s: its notify URL is not told: %s\n", id.c_str(), e.what());
  }
}

}  // namespace hbake::service
