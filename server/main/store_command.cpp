// hbaked store recover: rebuild a data dir's job database from its job folders, with no daemon
// on it (service/data_dir.hpp, recover_store).
#include <iostream>
#include <memory>
#include <string>

#include "main/command.hpp"
#include "service/data_dir.hpp"

namespace hbake::daemon {
namespace {

int run_recover(const std::string& data_dir) {
  const auto report = service::recover_store(data_dir);
  if (!report.moved_aside.empty())
    std::cout << "moved the old database aside to " << report.moved_aside << "\n";
  for (const auto& s : report.skipped) std::cout << "skipped " << s << "\n";
  std::cout << "recovered " << report.succeeded + report.queued << " job(s) into " << data_dir
            << "/jobs.sqlite: " << report.succeeded << " succeeded, " << report.queued
            << " queued, " << report.skipped.size() << " skipped\n";
  return 0;
}

}  // namespace

Command add_store_command(CLI::App& app) {
  auto data_dir = std::make_shared<std::string>("./var");
  CLI::App* store =
      app.add_subcommand("store", "maintain a data dir's job store (no daemon on it)");
  store->require_subcommand(1);
  CLI::App* recover = store->add_subcommand(
      "recover",
      "rebuild DIR/jobs.sqlite from the job folders: jobs with a valid manifest come back "
      "succeeded, the rest queued; a damaged or empty database is moved aside");
  recover->add_option("--data-dir", *data_dir, "the daemon's data dir")->capture_default_str();
  return {store, [data_dir] { return run_recover(*data_dir); }};
}

}  // namespace hbake::daemon
