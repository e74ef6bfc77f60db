// The values of the spec table's map parameters (rows marked `parameter`: a map's own option,
// with no member of the typed spec), by key: BakeSpec::params, which the map's code reads.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace hbake::spec {

class SpecParams {
 public:
  SpecParams();  // every parameter at its default
  int integer(const std::string& key) const;
  double number(const std::string& key) const;
  const nlohmann::json& value(const std::string& key) const;
  // Sets a parameter (as parse_spec does once checked); std::logic_error for a key that is not
  // one (a bug, not a user's error).
  void set(const std::string& key, nlohmann::json value);
  const nlohmann::json& all() const { return values_; }

 private:
  nlohmann::json values_ = nlohmann::json::object();  // key -> value
};

}  // namespace hbake::spec
