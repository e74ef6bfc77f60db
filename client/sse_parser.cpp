#include "sse_parser.hpp"

namespace hbake::client {

std::vector<SseEvent> SseParser::feed(const char* data, std::size_t size) {
  std::vector<SseEvent> out;
  for (std::size_t i = 0; i < size; ++i) {
    const char c = data[i];
    if (skip_lf_) {
      skip_lf_ = false;
      if (c == '\n') continue;
    }
    if (c == '\r' || c == '\n') {
      skip_lf_ = c == '\r';
      line(pending_, out);
      pending_.clear();
    } else {
      pending_ += c;
    }
  }
  return out;
}

void SseParser::line(const std::string& text, std::vector<SseEvent>& out) {
  if (text.empty()) {  // a blank line dispatches the event collected so far
    if (current_.name.empty()) current_.name = "message";
    if (has_data_) out.push_back(current_);
    current_ = SseEvent{};
    has_data_ = false;
    return;
  }
  if (text.front() == ':') {
    ++comments_;
    return;
  }
  const std::size_t colon = text.find(':');
  const std::string field = text.substr(0, colon);
  std::string value = colon == std::string::npos ? "" : text.substr(colon + 1);
  if (!value.empty() && value.front() == ' ') value.erase(0, 1);
  if (field == "event") {
    current_.name = value;
  } else if (field == "data") {
    if (has_data_) current_.data += '\n';
    current_.data += value;
    has_data_ = true;
  } else if (field == "id") {
    current_.id = value;
  }  // `retry` and unknown fields: ignored
}

}  // namespace hbake::client
