// One subcommand of hbake: its CLI11 node, with its flags and help, and what it runs once parsed
// (an exit code). Each lives in its own file, <name>_command.cpp, beside the Commands member it
// calls; main (main.cpp) adds the global options and every command, and runs the one given
// through run_guarded.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>

#include "commands.hpp"

namespace hbake::client {

struct Command {
  CLI::App* app;
  // The parsed command, with the global options: makes its Commands, returns the exit code.
  std::function<int(const GlobalOptions&, const Console&)> run;
};

// --server, --token, --ca-cert, --json (before or after the command) and the footer, which the
// commands added after it inherit.
void add_global_options(CLI::App& app, GlobalOptions& options);

Command add_submit_command(CLI::App& app);   // submit HEIGHT...: one job, or a batch
Command add_status_command(CLI::App& app);   // status ID: a job
Command add_watch_command(CLI::App& app);    // watch ID [--out DIR]: follow a job to its end
Command add_fetch_command(CLI::App& app);    // fetch ID: a finished job's outputs
Command add_cancel_command(CLI::App& app);   // cancel ID
Command add_list_command(CLI::App& app);     // list: jobs, newest first
Command add_devices_command(CLI::App& app);  // devices: the server's devices

}  // namespace hbake::client
