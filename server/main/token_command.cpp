// hbaked token create|list|revoke: the bearer tokens of --auth token, in the store the daemons
// use (DATA/tokens.sqlite, or the farm's database).
#include <iostream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "common/error.hpp"
#include "main/command.hpp"
#include "service/auth.hpp"

namespace hbake::daemon {
namespace {

struct TokenFlags {
  std::string data_dir = "./var";
  std::string store = "sqlite";
  std::string name, tenant, scope = "submit", which;
  bool json = false;
};

int run_token(const CLI::App& create, const CLI::App& list, const TokenFlags& t) {
  service::TokenStore store(t.data_dir, t.store);
  if (create.parsed()) {
    const auto scope = service::parse_scope(t.scope);
    if (!scope)
      throw Error(ErrorCode::invalid_spec,
                  "--scope is read, submit or admin, not '" + t.scope + "'", "scope");
    const std::string tenant = t.tenant.empty() ? t.name : t.tenant;
    const std::string token = store.create(t.name, tenant, *scope);
    std::cerr << "hbaked: token '" << t.name << "' (tenant " << tenant << ", scope " << t.scope
              << "); shown once, only its hash is stored:\n";
    std::cout << token << "\n";
    return 0;
  }
  if (list.parsed()) {
    const auto tokens = store.list();
    if (t.json) {
      nlohmann::json out = nlohmann::json::array();
      for (const auto& k : tokens)
        out.push_back({{"id", k.id},
                       {"name", k.name},
                       {"tenant", k.tenant},
                       {"scope", service::scope_name(k.scope)},
                       {"created_at", k.created_at},
                       {"revoked_at", k.revoked_at.empty() ? nlohmann::json(nullptr)
                                                           : nlohmann::json(k.revoked_at)}});
      std::cout << out.dump(2) << "\n";
      return 0;
    }
    for (const auto& k : tokens)
      std::cout << k.id << "\t" << k.name << "\t" << k.tenant << "\t"
                << service::scope_name(k.scope) << "\t" << k.created_at << "\t"
                << (k.revoked_at.empty() ? "valid" : "revoked " + k.revoked_at) << "\n";
    return 0;
  }
  if (!store.revoke(t.which)) {
    std::cerr << "hbaked: no valid token named or with id '" << t.which << "'\n";
    return 1;
  }
  std::cerr << "hbaked: revoked '" << t.which << "'\n";
  return 0;
}

}  // namespace

Command add_token_command(CLI::App& app) {
  auto t = std::make_shared<TokenFlags>();
  CLI::App* token = app.add_subcommand("token", "bearer tokens for --auth token");
  token->require_subcommand(1);
  token->add_option("--data-dir", t->data_dir, "the daemon's data dir")->capture_default_str();
  CLI::App* create = token->add_subcommand("create", "make a token; prints it once");
  create->add_option("--name", t->name, "a unique name, e.g. the tool or user")->required();
  create->add_option("--scope", t->scope, "read, submit or admin")
      ->check(CLI::IsMember({"read", "submit", "admin"}))
      ->capture_default_str();
  create->add_option("--tenant", t->tenant, "whose jobs it sees and submits (default: its name)");
  CLI::App* list = token->add_subcommand("list", "every token: id, name, tenant, scope");
  list->add_flag("--json", t->json, "machine-readable output");
  CLI::App* revoke = token->add_subcommand("revoke", "revoke a token by name or id");
  revoke->add_option("TOKEN", t->which, "its name or id (token list)")->required();
  for (CLI::App* sub : {create, list, revoke}) {
    sub->add_option("--data-dir", t->data_dir, "the daemon's data dir")->capture_default_str();
    sub->add_option("--store", t->store,
                    "the daemons' --store: sqlite (DATA/tokens.sqlite) or postgresql://... (the "
                    "farm's database)")
        ->capture_default_str();
  }
  return {token, [t, create, list] { return run_token(*create, *list, *t); }};
}

}  // namespace hbake::daemon
