// ApiClient: typed calls on the hbake HTTP API (docs/api.md). Every call returns the parsed JSON
// body or throws ClientError; nothing here prints or exits.
#pragma once

#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

namespace httplib {
class Client;
}

namespace hbake::client {

using nlohmann::json;

// What went wrong, so callers can tell "no server" from "the server said no".
enum class ErrorKind {
  unreachable,  // could not connect (refused, timeout, DNS, TLS handshake)
  transport,    // connected, then the exchange broke (read/write error, cancelled)
  http,         // the server answered with a non-success status
  protocol,     // the server answered 2xx with something that is not the API's JSON
  usage,        // a bad argument: server URL, unreadable spec or height file
  local,        // a local file could not be written
};

class ClientError : public std::runtime_error {
 public:
  ClientError(ErrorKind kind, std::string message, int status = 0, std::string code = {},
              std::string field = {}, std::optional<int> retry_after_s = std::nullopt);

  ErrorKind kind() const { return kind_; }
  int status() const { return status_; }             // HTTP status, 0 when none
  const std::string& code() const { return code_; }  // API error code, e.g. "invalid_spec"
  const std::string& field() const { return field_; }
  const std::string& message() const { return message_; }  // the server's message, unprefixed
  std::optional<int> retry_after_s() const { return retry_after_s_; }

 private:
  ErrorKind kind_;
  int status_;
  std::string code_, field_, message_;
  std::optional<int> retry_after_s_;
};

struct ClientOptions {
  std::string server = "http://127.0.0.1:8080";  // may carry a path prefix
  std::string token;                             // sent as "Authorization: Bearer <token>"
  std::string ca_cert;  // PEM file of the CA (or self-signed certificate) an https server uses
  std::chrono::seconds connect_timeout{5};
  std::chrono::seconds request_timeout{120};  // read/write timeout of one call
  // Silence on an event stream longer than this counts as a broken stream (the server sends a
  // keepalive every second).
  std::chrono::seconds stream_idle_timeout{15};
};

struct SubmitRequest {
  json spec = json::object();
  std::string height_filename;  // sent as the `height` part's filename
  std::string height_bytes;
  // The `albedo` part (scene.interreflection.albedo "map"); empty filename: not sent.
  std::string albedo_filename;
  std::string albedo_bytes;
  std::string idempotency_key;  // empty: no Idempotency-Key header
  std::string notify;           // the `notify` part: a URL told when the job ends; empty: none
};

struct ListQuery {
  std::string state;  // empty: any
  int limit = 0;      // 0: the server's default
  std::string page_token;
};

// j[key] where j is an object holding a string there, else "" (absent, null, another type).
std::string string_field(const json& j, const char* key);

// Called with each chunk of an event stream as it arrives; return false to stop reading.
using StreamChunk = std::function<bool(const char* data, std::size_t size)>;

class ApiClient {
 public:
  // Throws ClientError(usage) when the URL is not http(s)://host[:port][/prefix].
  explicit ApiClient(ClientOptions options);
  ~ApiClient();
  ApiClient(const ApiClient&) = delete;
  ApiClient& operator=(const ApiClient&) = delete;

  // POST /v1/jobs. `found_existing`, when given, is set to whether the server answered with the
  // job it already had for the Idempotency-Key (200) rather than a new one (202).
  json submit(const SubmitRequest& request, bool* found_existing = nullptr);
  json job(const std::string& id);     // GET /v1/jobs/{id}
  json list(const ListQuery& query);   // GET /v1/jobs
  json cancel(const std::string& id);  // DELETE /v1/jobs/{id}
  void purge(const std::string& id);   // DELETE /v1/jobs/{id}?purge=true (204)
  json devices();                      // GET /v1/devices

  // GET /v1/jobs/{id}/events, handing raw bytes to `on_chunk`. Returns normally when the server
  // ends the stream (or on_chunk stops it); throws ClientError(http) for a non-200 answer and
  // ClientError(unreachable|transport) when the stream cannot start or breaks.
  void stream_events(const std::string& id, const StreamChunk& on_chunk);

  // GETs `path` (an API path like a job output's "url", relative to the server) into `dest`.
  // The file is written only on a 200; on any error `dest` may hold partial bytes.
  void download(const std::string& path, const std::filesystem::path& dest);

  const ClientOptions& options() const { return options_; }

 private:
  std::string url(const std::string& api_path) const;

  ClientOptions options_;
  std::string base_path_;  // the server URL's path prefix, without a trailing '/'
  std::unique_ptr<httplib::Client> http_;
};

}  // namespace hbake::client
