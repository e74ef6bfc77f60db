// hbake's global options, which work before or after the command, and the footer every help
// page shows.
#include "command.hpp"

namespace hbake::client {

void add_global_options(CLI::App& app, GlobalOptions& g) {
  app.fallthrough();  // global flags work before or after the command
  app.footer(
      "Global options go before or after the command: --server URL (env HBAKE_SERVER),\n"
      "--token TOKEN (env HBAKE_TOKEN), --ca-cert FILE (env HBAKE_CA_CERT), --json.\n"
      "Exit codes: 0 done, 1 job failed or server error, 2 usage or request refused (4xx),\n"
      "3 server unreachable, 4 job canceled.");
  app.add_option("--server", g.client.server, "service URL")
      ->type_name("URL")
      ->envname("HBAKE_SERVER")
      ->capture_default_str();
  app.add_option("--token", g.client.token, "bearer token, sent as Authorization: Bearer")
      ->type_name("TOKEN")
      ->envname("HBAKE_TOKEN");
  app.add_option("--ca-cert", g.client.ca_cert,
                 "PEM file of the CA an https:// server's certificate is checked against")
      ->type_name("FILE")
      ->envname("HBAKE_CA_CERT")
      ->check(CLI::ExistingFile);
  app.add_flag("--json", g.json, "print the server's JSON on stdout (for scripts)");
}

}  // namespace hbake::client
