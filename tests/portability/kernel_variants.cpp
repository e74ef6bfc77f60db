// Writes every program the engine can build (bake/program_variants.hpp) as the exact source text
// the engine hands the OpenCL compiler (cl::compose_source), one file per distinct text, and
// prints one line per distinct (source, options) pair: "FILE<TAB>ENTRIES<TAB>OPTIONS".
// scripts/strict-kernels.sh compiles each line with clang. Fails (exit 1) when an embedded .cl
// file is in no program, so a new kernel file cannot escape the strict compiles.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "bake/program_variants.hpp"
#include "cl/embedded_kernels.hpp"
#include "cl/kernel_source.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR\n", argv[0]);
    return 2;
  }
  const std::filesystem::path dir = argv[1];
  std::filesystem::create_directories(dir);
  std::map<std::string, std::string> file_of_text;  // composed source -> file written
  // (file, options) -> entry points, in first-seen order of the pairs.
  std::vector<std::pair<std::string, std::string>> order;
  std::map<std::pair<std::string, std::string>, std::string> entries;
  std::set<std::string> used;
  for (const hbake::ProgramVariant& v : hbake::program_variants()) {
    std::vector<std::string_view> names(v.source->files.begin(), v.source->files.end());
    for (const std::string& f : v.source->files) used.insert(f);
    const std::string text = hbake::cl::compose_source(names);
    auto it = file_of_text.find(text);
    if (it == file_of_text.end()) {
      char name[64];
      std::snprintf(name, sizeof name, "program%02zu.cl", file_of_text.size());
      const std::filesystem::path path = dir / name;
      std::ofstream(path, std::ios::binary) << text;
      it = file_of_text.emplace(text, path.string()).first;
    }
    const auto key = std::make_pair(it->second, v.options);
    auto e = entries.find(key);
    if (e == entries.end()) {
      order.push_back(key);
      entries[key] = v.source->entry;
    } else {
      e->second += "," + v.source->entry;
    }
  }
  int missing = 0;
  for (const hbake::cl::EmbeddedKernel& k : hbake::cl::embedded_kernels()) {
    const std::string_view name = k.name;
    if (name.size() > 3 && name.substr(name.size() - 3) == ".cl" &&
        !used.count(std::string(name))) {
      std::fprintf(stderr, "kernel_variants: %s is in no program the engine builds\n", k.name);
      ++missing;
    }
  }
  for (const auto& key : order)
    std::printf("%s\t%s\t%s\n", key.first.c_str(), entries[key].c_str(), key.second.c_str());
  return missing ? 1 : 0;
}
