#pragma once

#include <initializer_list>
#include <string>
#include <string_view>
#include <vector>

namespace hbake::cl {

// One program's source: the named kernel files concatenated in order (kernel files do not
// #include each other, so a program lists its dependencies explicitly).
// Throws Error(internal) naming a file that was not embedded.
std::string compose_source(std::initializer_list<std::string_view> files);
std::string compose_source(const std::vector<std::string_view>& files);

}  // namespace hbake::cl
