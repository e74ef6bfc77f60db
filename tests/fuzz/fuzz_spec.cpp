// libFuzzer target: the spec parser. Any bytes either parse into a spec whose normalised JSON
// parses again to the same spec, or fail with nlohmann's parse error or Error(invalid_spec)
// naming a field. Nothing else may escape, crash or trip a sanitizer.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "bake/spec.hpp"
#include "common/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded()) return 0;
  try {
    const hbake::BakeSpec spec = hbake::parse_spec(j);
    const nlohmann::json normal = spec.to_json();
    if (hbake::parse_spec(normal).to_json() != normal) std::abort();  // round trip
  } catch (const hbake::Error& e) {
    if (e.code() != hbake::ErrorCode::invalid_spec || e.field().empty()) std::abort();
  }
  return 0;
}
