// Service benchmark against a running hbaked (bench/service.sh starts it): tiny jobs per second
// through the full HTTP path, status latency with 1,000 queued jobs, and end-to-end time of a
// 2048^2 production bake (upload -> every EXR fetched). Prints one JSON object.
#include <arpa/inet.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <CLI/CLI.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

#include "common/height_field.hpp"
#include "io/map_writer.hpp"

namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string png16(int n, unsigned seed) {
  hbake::MapImage m;
  m.name = "height";
  m.width = m.height = n;
  m.channel_names = {"Y"};
  m.pixels.resize(static_cast<std::size_t>(n) * n);
  unsigned s = seed;
  for (float& v : m.pixels) {
    s = s * 1664525u + 1013904223u;
    v = static_cast<float>((s >> 8) & 0xffff) / 65535.0f;
  }
  hbake::io::WriteOptions w;
  w.format = hbake::io::FileFormat::png16;
  const auto b = hbake::io::encode_map(m, w);
  return {reinterpret_cast<const char*>(b.data()), b.size()};
}

std::string submit(httplib::Client& c, const json& spec, const std::string& image) {
  httplib::MultipartFormDataItems items = {{"spec", spec.dump(), "", "application/json"},
                                           {"height", image, "height.png", "image/png"}};
  auto r = c.Post("/v1/jobs", items);
  if (!r || (r->status != 202 && r->status != 200))
    throw std::runtime_error("submit failed: " + (r ? r->body : std::string("no response")));
  return json::parse(r->body)["id"];
}

json wait_final(httplib::Client& c, const std::string& id) {
  for (;;) {
    auto r = c.Get(("/v1/jobs/" + id).c_str());
    if (r && r->status == 200) {
      json j = json::parse(r->body);
      const std::string s = j["state"];
      if (s == "succeeded" || s == "failed" || s == "canceled") return j;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

// Waits the way the client does (client/job_watch.cpp): on the job's event stream, which ends
// after the final state, then one GET of the record (polling only if the stream broke). A 2 ms
// poll loop would itself cost the daemon 500 requests a second on the cores the bake uses.
json wait_by_events(httplib::Client& c, const std::string& id) {
  c.Get(("/v1/jobs/" + id + "/events").c_str(), [](const char*, std::size_t) { return true; });
  return wait_final(c, id);
}

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hbake service benchmark"};
  int port = 8080, tiny = 200, queued = 1000, big = 2048;
  std::string big_input_path;
  bool e2e_only = false;
  app.add_option("--port", port, "hbaked port on 127.0.0.1")->required();
  app.add_option("--tiny-jobs", tiny, "64^2 normal-only jobs for the throughput run");
  app.add_option("--queued", queued, "jobs in the queue for the status-latency run");
  app.add_option("--big", big, "size of the end-to-end bake");
  app.add_option("--write-big-input", big_input_path,
                 "also write the end-to-end bake's height map here (for the one-shot comparison)");
  app.add_flag("--e2e-only", e2e_only,
               "only the end-to-end bake (bench/service.sh repeats it between one-shot runs)");
  CLI11_PARSE(app, argc, argv);
  try {
    auto client = [&] {
      httplib::Client c("127.0.0.1", port);
      c.set_read_timeout(600);
      return c;
    };
    json result;

    // 1. Tiny jobs through the full path: 4 submitting threads, then wait for all of them.
    if (!e2e_only) {
      const std::string image = png16(64, 1);
      const json spec = {{"outputs", {"normal"}}};
      std::vector<std::string> ids(static_cast<std::size_t>(tiny));
      std::atomic<int> next{0};
      const auto t0 = Clock::now();
      std::vector<std::thread> threads;
      for (int t = 0; t < 4; ++t)
        threads.emplace_back([&] {
          auto c = client();
          for (int i; (i = next.fetch_add(1)) < tiny;) ids[i] = submit(c, spec, image);
        });
      for (auto& t : threads) t.join();
      auto c = client();
      for (const auto& id : ids) wait_final(c, id);
      const double s = since(t0);
      result["tiny_jobs"] = tiny;
      result["tiny_seconds"] = s;
      result["tiny_jobs_per_second"] = tiny / s;
    }

    // 2. Status latency with `queued` jobs waiting behind a long one.
    if (!e2e_only) {
      auto c = client();
      const std::string blocker =
          submit(c,
                 {{"outputs", {"shadowed_normal"}},
                  {"priority", 100},
                  {"quality", "custom"},
                  {"horizon", {{"algorithm", "march"}, {"directions", 4096}, {"steps", 256}}}},
                 png16(1024, 2));
      const std::string image = png16(64, 3);
      std::vector<std::string> ids;
      for (int i = 0; i < queued; ++i) ids.push_back(submit(c, {{"outputs", {"normal"}}}, image));
      std::vector<double> ms;
      for (int i = 0; i < 1000; ++i) {
        const auto t0 = Clock::now();
        auto r = c.Get(("/v1/jobs/" + ids[static_cast<std::size_t>(i) % ids.size()]).c_str());
        ms.push_back(1e3 * since(t0));
        if (!r || r->status != 200) throw std::runtime_error("status request failed");
      }
      auto q = c.Get("/v1/jobs?state=queued&limit=1");
      result["queued_while_measuring"] = queued;
      result["status_p50_ms"] = percentile(ms, 0.5);
      result["status_p99_ms"] = percentile(ms, 0.99);
      // 16 clients polling status at once, on kept-alive connections and on a new connection
      // per request (Connection: close).
      for (const bool keep : {true, false}) {
        std::vector<std::vector<double>> per(16);
        const auto t0 = Clock::now();
        std::vector<std::thread> threads;
        for (int t = 0; t < 16; ++t)
          threads.emplace_back([&, t] {
            auto k = client();
            k.set_keep_alive(keep);
            for (int i = 0; i < 300; ++i) {
              const auto s0 = Clock::now();
              auto r = k.Get(
                  ("/v1/jobs/" + ids[static_cast<std::size_t>(t * 300 + i) % ids.size()]).c_str());
              per[static_cast<std::size_t>(t)].push_back(1e3 * since(s0));
              if (!r || r->status != 200) throw std::runtime_error("status request failed");
            }
          });
        for (auto& t : threads) t.join();
        const double s = since(t0);
        std::vector<double> all;
        for (const auto& v : per) all.insert(all.end(), v.begin(), v.end());
        const std::string key = keep ? "keepalive16" : "close16";
        result[key + "_requests_per_second"] = static_cast<double>(all.size()) / s;
        result[key + "_p50_ms"] = percentile(all, 0.5);
        result[key + "_p99_ms"] = percentile(all, 0.99);
      }
      c.Delete(("/v1/jobs/" + blocker).c_str());
      for (const auto& id : ids) c.Delete(("/v1/jobs/" + id).c_str());
      wait_final(c, blocker);
    }

    // 3. A fresh client's request while 200 connections trickle header bytes (slowloris).
    if (!e2e_only) {
      std::vector<int> slow;
      for (int i = 0; i < 200; ++i) {
        const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
        sockaddr_in a{};
        a.sin_family = AF_INET;
        a.sin_port = htons(static_cast<std::uint16_t>(port));
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
          const std::string begin = "GET /v1/jobs HTTP/1.1\r\nHost: x\r\n";
          ::send(fd, begin.data(), begin.size(), MSG_NOSIGNAL);
          slow.push_back(fd);
        } else {
          ::close(fd);
        }
      }
      std::vector<double> ms;
      for (int probe = 0; probe < 20; ++probe) {
        for (int fd : slow) ::send(fd, "X-A: b\r\n", 8, MSG_NOSIGNAL);
        auto k = client();
        const auto t0 = Clock::now();
        auto r = k.Get("/livez");
        ms.push_back(1e3 * since(t0));
        if (!r || r->status != 200) ms.back() = 1e9;  // unanswered
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      for (int fd : slow) ::close(fd);
      result["trickling_connections"] = slow.size();
      result["trickle_probe_p50_ms"] = percentile(ms, 0.5);
      result["trickle_probe_max_ms"] = percentile(ms, 1.0);
    }

    // 4. End to end: upload, bake, fetch every EXR.
    {
      auto c = client();
      const std::string image = png16(big, 4);
      if (!big_input_path.empty()) std::ofstream(big_input_path, std::ios::binary) << image;
      const auto t0 = Clock::now();
      const std::string id =
          submit(c, {{"outputs", {"normal", "shadowed_normal", "ao", "bent_normal"}}}, image);
      const json job = wait_by_events(c, id);
      std::size_t bytes = 0;
      for (const auto& o : job["outputs"]) {
        auto r = c.Get(o["url"].get<std::string>().c_str());
        if (!r || r->status != 200) throw std::runtime_error("fetch failed");
        bytes += r->body.size();
      }
      result["e2e_size"] = big;
      result["e2e_seconds"] = since(t0);
      result["e2e_upload_bytes"] = image.size();
      result["e2e_fetched_bytes"] = bytes;
      double bake = 0;
      for (const auto& s : job["stages"]) bake += s["seconds"].get<double>();
      result["e2e_bake_stage_seconds"] = bake;
    }
    std::cout << result.dump() << std::endl;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "hbake_service_bench: error: " << e.what() << "\n";
    return 1;
  }
}
