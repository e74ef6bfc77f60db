#include "service/web_ui.hpp"

#include <httplib.h>

#include <cstring>
#include <map>
#include <utility>
#include <vector>

#include "common/sha256.hpp"

namespace hbake::service {

// Generated from web/ (server/CMakeLists.txt).
const std::vector<std::pair<const char*, const char*>>& web_files();

namespace {

struct Asset {
  std::string body;
  std::string type;
  std::string etag;
};

const char* type_of(const std::string& name) {
  auto ends = [&](const char* ext) {
    const std::size_t n = std::strlen(ext);
    return name.size() >= n && name.compare(name.size() - n, n, ext) == 0;
  };
  if (ends(".html")) return "text/html; charset=utf-8";
  if (ends(".js")) return "text/javascript; charset=utf-8";
  if (ends(".css")) return "text/css; charset=utf-8";
  return "application/octet-stream";
}

const std::map<std::string, Asset>& assets() {
  static const std::map<std::string, Asset> all = [] {
    std::map<std::string, Asset> out;
    for (const auto& [name, text] : web_files()) {
      Asset a{text, type_of(name), ""};
      a.etag = "\"" + sha256_hex(a.body) + "\"";
      out.emplace(name, std::move(a));
    }
    return out;
  }();
  return all;
}

void send_asset(const Asset& a, const httplib::Request& req, httplib::Response& res) {
  res.set_header("ETag", a.etag);
  res.set_header("Cache-Control", "no-cache");
  res.set_header("X-Content-Type-Options", "nosniff");
  res.set_header("Referrer-Policy", "no-referrer");
  res.set_header("X-Frame-Options", "DENY");
  res.set_header("Content-Security-Policy",
                 "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' blob: "
                 "data:; connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; "
                 "form-action 'none'");
  if (req.get_header_value("If-None-Match") == a.etag) {
    res.status = 304;
    return;
  }
  res.set_content(a.body, a.type.c_str());
}

}  // namespace

const char* web_file(const std::string& name) {
  const auto it = assets().find(name);
  return it == assets().end() ? nullptr : it->second.body.c_str();
}

void mount_web(httplib::Server& server) {
  server.Get("/", [](const httplib::Request& req, httplib::Response& res) {
    send_asset(assets().at("index.html"), req, res);
  });
  server.Get(R"(/web/([0-9A-Za-z_.-]+))", [](const httplib::Request& req, httplib::Response& res) {
    const auto it = assets().find(req.matches[1]);
    if (it == assets().end()) {
      res.status = 404;  // answered by the API's error handler (a JSON error)
      return;
    }
    send_asset(it->second, req, res);
  });
}

}  // namespace hbake::service
