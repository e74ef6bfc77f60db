// SseParser: incremental text/event-stream decoding (the WHATWG rules the API's events use).
#pragma once

#include <string>
#include <vector>

namespace hbake::client {

struct SseEvent {
  std::string name = "message";  // the `event:` field
  std::string data;              // `data:` lines joined by '\n'
  std::string id;
};

class SseParser {
 public:
  // Feeds the next bytes of the stream (any split: mid-line, mid-CRLF) and returns the events
  // they complete. Comment lines (": keepalive") produce nothing.
  std::vector<SseEvent> feed(const char* data, std::size_t size);
  std::vector<SseEvent> feed(const std::string& s) { return feed(s.data(), s.size()); }

  // Comment lines seen so far, to tell a live stream from a silent one.
  std::size_t comments() const { return comments_; }

 private:
  void line(const std::string& text, std::vector<SseEvent>& out);

  std::string pending_;   // an unfinished line
  bool skip_lf_ = false;  // the last chunk ended in '\r': a following '\n' belongs to it
  bool has_data_ = false;
  SseEvent current_;
  std::size_t comments_ = 0;
};

}  // namespace hbake::client
