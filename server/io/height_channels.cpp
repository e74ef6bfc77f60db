#include "io/height_channels.hpp"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "common/error.hpp"

namespace hbake::io {
namespace detail {
namespace {

[[noreturn]] void fail(ErrorCode code, const std::string& name, const std::string& what) {
  throw Error(code, printable(name + ": " + what));
}

constexpr const char* kChannelChoices =
    "auto, 0-3, R, G, B, A or Y (Y: a channel named Y, else the Rec. 709 luminance of R, G, B)";

}  // namespace

ChannelChoice choose_channel(const OIIO::ImageSpec& s, const std::string& want,
                             const std::string& name) {
  const int n = s.nchannels;
  if (want == "auto" || want.empty()) {
    if (n == 1) return {Pick::single, 0};
    if (n <= 4) return {Pick::agreeing, 0};
    fail(ErrorCode::unsupported_image, name,
         std::to_string(n) + " channels: name the height channel (\"channel\" option)");
  }
  if (want == "luminance") {
    if (n <= 2) return {Pick::single, 0};
    if (n <= 4) return {Pick::luminance, 0};
    fail(ErrorCode::unsupported_image, name,
         std::to_string(n) + " channels: at most 4 (RGBA) are read as one value");
  }
  if (std::all_of(want.begin(), want.end(), [](unsigned char c) { return std::isdigit(c); })) {
    const int index = want.size() <= 3 ? std::stoi(want) : n;
    if (index >= n)
      fail(ErrorCode::unsupported_image, name,
           "channel " + want + " does not exist (image has " + std::to_string(n) + ")");
    return {Pick::single, index};
  }
  for (int c = 0; c < n; ++c) {
    if (s.channelnames[static_cast<std::size_t>(c)] == want) return {Pick::single, c};
  }
  if (want == "Y" && n >= 3 && n <= 4) return {Pick::luminance, 0};
  std::string names;
  for (const std::string& c : s.channelnames) names += (names.empty() ? "" : ",") + c;
  fail(ErrorCode::unsupported_image, name,
       "channel '" + want + "' does not exist (channels: " + names + ")");
}

std::string channel_label(const OIIO::ImageSpec& s, int c) {
  const std::string& n = s.channelnames[static_cast<std::size_t>(c)];
  for (const char* known : {"R", "G", "B", "A", "Y"})
    if (n == known) return n;
  return std::to_string(c);
}

AgreementCheck::AgreementCheck(const OIIO::ImageSpec& s, std::string name)
    : spec_(s),
      n_(s.nchannels),
      colour_(n_ >= 3 ? 3 : 1),
      alpha_(n_ == 2 || n_ == 4 ? n_ - 1 : -1),
      name_(std::move(name)) {}

void AgreementCheck::check(const float* v, std::size_t count, std::size_t first) {
  for (std::size_t t = 0; t < count; ++t) {
    const float* px = v + t * static_cast<std::size_t>(n_);
    for (int c = 1; c < colour_; ++c)
      if (!(px[c] == px[0])) refuse_colour(px, first + t);
    if (alpha_ >= 0) {
      if (!have_alpha_) {
        alpha0_ = px[alpha_];
        have_alpha_ = true;
      } else if (!(px[alpha_] == alpha0_)) {
        refuse_alpha(px[alpha_], first + t);
      }
    }
  }
}

std::string AgreementCheck::texel(std::size_t i) const {
  const auto w = static_cast<std::size_t>(spec_.width);
  return "(" + std::to_string(i % w) + ", " + std::to_string(i / w) + ")";
}

std::string AgreementCheck::names(int from, int to) const {
  std::string out;
  for (int c = from; c < to; ++c)
    out += (c == from     ? ""
            : c + 1 == to ? " and "
                          : ", ") +
           spec_.channelnames[static_cast<std::size_t>(c)];
  return out;
}

void AgreementCheck::refuse_colour(const float* px, std::size_t i) const {
  std::string values;
  for (int c = 0; c < colour_; ++c) values += (c ? ", " : "") + std::to_string(px[c]);
  throw Error(ErrorCode::invalid_spec,
              printable(name_ + ": channel: auto cannot tell which channel holds the heights: " +
                        names(0, colour_) + " differ (texel " + texel(i) + ": " + values +
                        "); choose one: channel " + kChannelChoices),
              "channel");
}

void AgreementCheck::refuse_alpha(float a, std::size_t i) const {
  const std::string alpha = spec_.channelnames[static_cast<std::size_t>(alpha_)];
  throw Error(
      ErrorCode::invalid_spec,
      printable(name_ + ": channel: auto cannot tell which channel holds the heights: " +
                "the alpha channel " + alpha + " is not constant (" + std::to_string(alpha0_) +
                " at texel (0, 0), " + std::to_string(a) + " at " + texel(i) +
                "), it may hold them; choose one: channel " + kChannelChoices),
      "channel");
}

}  // namespace detail
}  // namespace hbake::io
