#include "spec/spec_params.hpp"

#include <stdexcept>

#include "spec/spec_fields.hpp"

namespace hbake::spec {

SpecParams::SpecParams() {
  for (const SpecField& f : spec_fields())
    if (f.parameter) values_[f.key] = f.fallback;
}

const nlohmann::json& SpecParams::value(const std::string& key) const {
  if (!values_.contains(key)) throw std::logic_error("no map parameter '" + key + "'");
  return values_.at(key);
}

int SpecParams::integer(const std::string& key) const {
  return value(key).get<int>();
}

double SpecParams::number(const std::string& key) const {
  return value(key).get<double>();
}

void SpecParams::set(const std::string& key, nlohmann::json v) {
  if (!values_.contains(key)) throw std::logic_error("no map parameter '" + key + "'");
  values_[key] = std::move(v);
}

}  // namespace hbake::spec
