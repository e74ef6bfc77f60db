#include "api_client.hpp"

#include <httplib.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <fstream>
#include <utility>

namespace hbake::client {

ClientError::ClientError(ErrorKind kind, std::string message, int status, std::string code,
                         std::string field, std::optional<int> retry_after_s)
    : std::runtime_error(message),
      kind_(kind),
      status_(status),
      code_(std::move(code)),
      field_(std::move(field)),
      message_(std::move(message)),
      retry_after_s_(retry_after_s) {}

std::string string_field(const json& j, const char* key) {
  return j.is_object() && j.contains(key) && j[key].is_string() ? j[key].get<std::string>() : "";
}

namespace {

// Percent-encodes everything outside RFC 3986's unreserved set.
std::string encode(const std::string& s) {
  std::string out;
  for (const unsigned char c : s) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~') {
      out += static_cast<char>(c);
    } else {
      char buf[4];
      std::snprintf(buf, sizeof buf, "%%%02X", c);
      out += buf;
    }
  }
  return out;
}

std::string job_path(const std::string& id) {
  return "/v1/jobs/" + encode(id);
}

const char* describe(httplib::Error error) {
  switch (error) {
    case httplib::Error::Connection:
      return "could not connect; is `hbaked serve` running there?";
    case httplib::Error::ConnectionTimeout:
      return "connection timed out";
    case httplib::Error::BindIPAddress:
      return "could not bind the local address";
    case httplib::Error::SSLConnection:
      return "TLS handshake failed";
    case httplib::Error::SSLLoadingCerts:
      return "could not load TLS certificates";
    case httplib::Error::SSLServerVerification:
      return "the server's TLS certificate did not verify";
    case httplib::Error::Read:
      return "reading the answer failed or timed out";
    case httplib::Error::Write:
      return "sending the request failed";
    case httplib::Error::Canceled:
      return "the transfer was canceled";
    default:
      return "unexpected transport error";
  }
}

[[noreturn]] void throw_transport(httplib::Error error, const std::string& server) {
  switch (error) {
    case httplib::Error::Connection:
    case httplib::Error::ConnectionTimeout:
    case httplib::Error::BindIPAddress:
    case httplib::Error::SSLConnection:
    case httplib::Error::SSLLoadingCerts:
    case httplib::Error::SSLServerVerification:
      throw ClientError(ErrorKind::unreachable, "cannot reach " + server + ": " + describe(error));
    default:
      throw ClientError(ErrorKind::transport,
                        "connection to " + server + " broke: " + describe(error));
  }
}

std::optional<int> retry_after(const httplib::Headers& headers) {
  const auto it = headers.find("Retry-After");
  if (it == headers.end()) return std::nullopt;
  try {
    return std::stoi(it->second);
  } catch (const std::exception&) {
    return std::nullopt;  // an HTTP date: not worth parsing for a hint
  }
}

// The API's error body is {"error": {"code", "message", "field"}}; anything else (a proxy's HTML
// page) still becomes a ClientError with the status and the body's first line.
[[noreturn]] void throw_http(int status, const std::string& body, const httplib::Headers& headers) {
  std::string code, message, field;
  const json j = json::parse(body, nullptr, false);
  if (j.is_object() && j.contains("error") && j["error"].is_object()) {
    const json& e = j["error"];
    if (e.contains("code") && e["code"].is_string()) code = e["code"];
    if (e.contains("message") && e["message"].is_string()) message = e["message"];
    if (e.contains("field") && e["field"].is_string()) field = e["field"];
  }
  if (message.empty()) {
    message = "HTTP " + std::to_string(status);
    const std::string first_line = body.substr(0, std::min(body.find('\n'), std::size_t{200}));
    if (!first_line.empty()) message += ": " + first_line;
  }
  throw ClientError(ErrorKind::http, message, status, code, field, retry_after(headers));
}

json parse_body(const httplib::Result& r, const std::string& server) {
  if (!r) throw_transport(r.error(), server);
  if (r->status < 200 || r->status >= 300) throw_http(r->status, r->body, r->headers);
  json j = json::parse(r->body, nullptr, false);
  if (j.is_discarded())
    throw ClientError(ErrorKind::protocol, "the server at " + server + " answered HTTP " +
                                               std::to_string(r->status) + " without JSON");
  return j;
}

}  // namespace

ApiClient::ApiClient(ClientOptions options) : options_(std::move(options)) {
  const std::string& s = options_.server;
  const std::size_t scheme_end = s.find("://");
  if (scheme_end == std::string::npos ||
      (s.compare(0, scheme_end, "http") != 0 && s.compare(0, scheme_end, "https") != 0))
    throw ClientError(ErrorKind::usage,
                      "server URL '" + s + "' must look like http://host:port or https://host");
  const std::size_t path_start = s.find('/', scheme_end + 3);
  const std::string origin = s.substr(0, path_start);
  if (path_start != std::string::npos) base_path_ = s.substr(path_start);
  while (!base_path_.empty() && base_path_.back() == '/') base_path_.pop_back();
  http_ = std::make_unique<httplib::Client>(origin);
  if (!http_->is_valid() || origin.size() == scheme_end + 3)
    throw ClientError(ErrorKind::usage, "server URL '" + s + "' is not a valid URL");
  http_->set_connection_timeout(options_.connect_timeout);
  http_->set_read_timeout(options_.request_timeout);
  http_->set_write_timeout(options_.request_timeout);
  if (!options_.token.empty()) http_->set_bearer_token_auth(options_.token);
  if (!options_.ca_cert.empty()) {
    if (s.compare(0, scheme_end, "https") != 0)
      throw ClientError(ErrorKind::usage, "--ca-cert is for https:// servers, not '" + s + "'");
    http_->set_ca_cert_path(options_.ca_cert.c_str());
  }
  http_->set_default_headers({{"Accept", "application/json"}, {"User-Agent", "hbake-client"}});
}

ApiClient::~ApiClient() = default;

std::string ApiClient::url(const std::string& api_path) const {
  return base_path_ + api_path;
}

json ApiClient::submit(const SubmitRequest& request, bool* found_existing) {
  httplib::MultipartFormDataItems items = {
      {"spec", request.spec.dump(), "", "application/json"},
      {"height", request.height_bytes, request.height_filename, "application/octet-stream"}};
  if (!request.albedo_filename.empty())
    items.push_back(
        {"albedo", request.albedo_bytes, request.albedo_filename, "application/octet-stream"});
  if (!request.notify.empty()) items.push_back({"notify", request.notify, "", "text/plain"});
  httplib::Headers headers;
  if (!request.idempotency_key.empty()) headers.emplace("Idempotency-Key", request.idempotency_key);
  const httplib::Result r = http_->Post(url("/v1/jobs"), headers, items);
  json job = parse_body(r, options_.server);
  if (found_existing) *found_existing = r->status == 200;
  return job;
}

json ApiClient::job(const std::string& id) {
  return parse_body(http_->Get(url(job_path(id))), options_.server);
}

json ApiClient::list(const ListQuery& query) {
  std::string q;
  auto add = [&](const char* key, const std::string& value) {
    q += (q.empty() ? "?" : "&") + std::string(key) + "=" + encode(value);
  };
  if (!query.state.empty()) add("state", query.state);
  if (query.limit > 0) add("limit", std::to_string(query.limit));
  if (!query.page_token.empty()) add("page_token", query.page_token);
  return parse_body(http_->Get(url("/v1/jobs" + q)), options_.server);
}

json ApiClient::cancel(const std::string& id) {
  return parse_body(http_->Delete(url(job_path(id))), options_.server);
}

void ApiClient::purge(const std::string& id) {
  const auto r = http_->Delete(url(job_path(id) + "?purge=true"));
  if (!r) throw_transport(r.error(), options_.server);
  if (r->status != 204 && r->status != 404) throw_http(r->status, r->body, r->headers);
}

json ApiClient::devices() {
  return parse_body(http_->Get(url("/v1/devices")), options_.server);
}

void ApiClient::stream_events(const std::string& id, const StreamChunk& on_chunk) {
  int status = 0;
  httplib::Headers response_headers;
  std::string error_body;
  bool stopped = false;
  // A stream is quiet only between keepalives, so its read timeout is the idle limit.
  http_->set_read_timeout(options_.stream_idle_timeout);
  const httplib::Result r = http_->Get(
      url(job_path(id) + "/events"), {{"Accept", "text/event-stream"}},
      [&](const httplib::Response& res) {
        status = res.status;
        response_headers = res.headers;
        return true;
      },
      [&](const char* data, std::size_t size) {
        if (status != 200) {
          error_body.append(data, size);
          return true;
        }
        if (!on_chunk(data, size)) stopped = true;
        return !stopped;
      });
  http_->set_read_timeout(options_.request_timeout);
  if (stopped) return;
  if (!r) throw_transport(r.error(), options_.server);
  if (r->status != 200) throw_http(r->status, error_body + r->body, r->headers);
}

void ApiClient::download(const std::string& path, const std::filesystem::path& dest) {
  int status = 0;
  std::string error_body;
  std::ofstream out;
  bool write_failed = false;
  const httplib::Result r = http_->Get(
      url(path), {{"Accept", "*/*"}},
      [&](const httplib::Response& res) {
        status = res.status;
        if (status == 200) out.open(dest, std::ios::binary | std::ios::trunc);
        write_failed = status == 200 && !out;
        return !write_failed;
      },
      [&](const char* data, std::size_t size) {
        if (status != 200) {
          error_body.append(data, size);
          return true;
        }
        out.write(data, static_cast<std::streamsize>(size));
        write_failed = !out;
        return !write_failed;
      });
  if (out.is_open()) out.close();
  if (write_failed || (status == 200 && out.fail()))
    throw ClientError(ErrorKind::local, "cannot write '" + dest.string() + "'");
  if (!r) throw_transport(r.error(), options_.server);
  if (r->status != 200) throw_http(r->status, error_body + r->body, r->headers);
}

}  // namespace hbake::client
