// hbake list [--state S] [--limit N] [--page-token T]: one page of jobs, newest first, as a
// table; the token of the next page goes to stderr.
#include <cstdio>
#include <memory>

#include "command.hpp"
#include "commands.hpp"

namespace hbake::client {

using detail::progress_text;
using detail::str;

int Commands::list(const ListQuery& query) {
  const json page = api_.list(query);
  if (options_.json) {
    console_.out << page.dump(2) << "\n";
    return kExitOk;
  }
  char line[256];
  std::snprintf(line, sizeof line, "%-18s %-10s %4s  %-24s %s\n", "ID", "STATE", "PRI", "CREATED",
                "PROGRESS");
  console_.out << line;
  if (page.contains("jobs") && page["jobs"].is_array())
    for (const json& j : page["jobs"]) {
      std::snprintf(line, sizeof line, "%-18s %-10s %4s  %-24s %s\n", str(j, "id").c_str(),
                    str(j, "state").c_str(), j.value("priority", json()).dump().c_str(),
                    str(j, "created_at").c_str(), progress_text(j).c_str());
      console_.out << line;
    }
  if (const std::string token = str(page, "next_page_token"); !token.empty())
    console_.err << "more: hbake list --page-token " << token << "\n";
  return kExitOk;
}

Command add_list_command(CLI::App& app) {
  auto q = std::make_shared<ListQuery>();
  CLI::App* list = app.add_subcommand("list", "list jobs, newest first");
  list->add_option("--state", q->state, "queued | running | succeeded | failed | canceled")
      ->type_name("S");
  list->add_option("--limit", q->limit, "1-500 (server default 50)")->type_name("N");
  list->add_option("--page-token", q->page_token, "continue a previous listing")
      ->type_name("TOKEN");
  return {list, [q](const GlobalOptions& g, const Console& console) {
            return Commands(g, console).list(*q);
          }};
}

}  // namespace hbake::client
