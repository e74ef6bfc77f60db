// hbake: the bake service's command-line client. Thin: parse flags (CLI11), run the one command
// given (each in its own file: command.hpp), return its exit code (client/README.md lists them).
#include <unistd.h>

#include <iostream>
#include <vector>

#include "command.hpp"
#include "commands.hpp"

int main(int argc, char** argv) {
  using namespace hbake::client;
  CLI::App app{"hbake: client of the hbake bake service (hbaked serve)"};
  app.require_subcommand(1);
  GlobalOptions g;
  add_global_options(app, g);  // first: the commands inherit its footer and fallthrough
  const std::vector<Command> commands = {add_submit_command(app), add_status_command(app),
                                         add_watch_command(app),  add_fetch_command(app),
                                         add_cancel_command(app), add_list_command(app),
                                         add_devices_command(app)};
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;
  }
  const Console console{std::cout, std::cerr, ::isatty(STDERR_FILENO) == 1};
  return run_guarded(std::cerr, [&] {
    for (const Command& c : commands)
      if (c.app->parsed()) return c.run(g, console);
    return static_cast<int>(kExitUsage);
  });
}
