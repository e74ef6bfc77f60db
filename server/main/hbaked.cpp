// hbaked: the bake daemon's executable. Parses the command line, runs the one subcommand given
// (each in its own file: command.hpp) and maps an error to the exit code: 2 for a usage or spec
// error, 1 for anything else.
#include <iostream>
#include <vector>

#include "common/error.hpp"
#include "main/command.hpp"

int main(int argc, char** argv) {
  using namespace hbake::daemon;
  CLI::App app{"hbaked: OpenCL height-map bake daemon"};
  app.require_subcommand(1);
  const std::vector<Command> commands = {add_bake_command(app),   add_plan_command(app),
                                         add_serve_command(app),  add_token_command(app),
                                         add_store_command(app),  add_render_command(app),
                                         add_devices_command(app)};
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    for (const Command& c : commands)
      if (c.app->parsed()) return c.run();
    return 2;
  } catch (const hbake::Error& e) {
    std::cerr << "hbaked: error: " << hbake::printable(e.what()) << "\n";
    const bool usage = e.code() == hbake::ErrorCode::invalid_spec ||
                       e.code() == hbake::ErrorCode::invalid_option;  // a bad spec or option
    return usage ? 2 : 1;
  } catch (const std::exception& e) {
    std::cerr << "hbaked: error: " << hbake::printable(e.what()) << "\n";
    return 1;
  }
}
