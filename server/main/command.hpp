// One subcommand of hbaked: its CLI11 node, with its flags, and what it runs once parsed (an exit
// code). Each lives in its own file; main (hbaked.cpp) adds them and runs the one given.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>

namespace hbake::daemon {

struct Command {
  CLI::App* app;
  std::function<int()> run;
};

Command add_bake_command(CLI::App& app);     // bake HEIGHT --out DIR: one bake, no service
Command add_plan_command(CLI::App& app);     // plan HEIGHT: what a bake would run, as JSON
Command add_serve_command(CLI::App& app);    // serve: the daemon
Command add_token_command(CLI::App& app);    // token create|list|revoke
Command add_store_command(CLI::App& app);    // store recover
Command add_render_command(CLI::App& app);   // render MAPS: a lit render as EXR
Command add_devices_command(CLI::App& app);  // devices: the OpenCL devices

}  // namespace hbake::daemon
