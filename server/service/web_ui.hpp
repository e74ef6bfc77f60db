// The web page at `/`: the dashboard and the WebGL2 viewer (web/), embedded in the binary at
// build time (cmake/embed_files.cmake), served as static files. The page holds no data of its
// own: it calls the /v1 API with the user's token, so it needs no authentication itself.
#pragma once

#include <string>

namespace httplib {
class Server;
}

namespace hbake::service {

// GET / (web/index.html) and GET /web/<file>: each with its content type, a strong ETag (the
// SHA-256 of the bytes; If-None-Match -> 304), Cache-Control: no-cache, and a strict
// Content-Security-Policy (scripts, styles and connections from this origin only).
void mount_web(httplib::Server& server);

// The embedded file named `name` ("index.html"), or nullptr.
const char* web_file(const std::string& name);

}  // namespace hbake::service
