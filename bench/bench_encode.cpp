// Encoding cost of the maps a bake writes (bake/map_file.hpp: the table's value encoding, the
// header, OpenImageIO's encoder): a 32-channel horizon map is the worst case (128 MiB of float at
// 1024^2). Prints one line per setting: median seconds of --runs encodes and the bytes written.
//   hbake_bench_encode [--size 1024] [--azimuths 32] [--runs 3]
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "bake/map_file.hpp"
#include "bake/maps.hpp"

int main(int argc, char** argv) {
  CLI::App app{"hbake_bench_encode: time to encode a baked map, per format and compression"};
  int size = 1024, azimuths = 32, runs = 3;
  app.add_option("--size", size, "map width and height");
  app.add_option("--azimuths", azimuths, "horizon map channels");
  app.add_option("--runs", runs, "encodes per setting (median reported)");
  CLI11_PARSE(app, argc, argv);

  hbake::BakeSpec spec;
  spec.outputs = {hbake::MapKind::horizon};
  spec.horizon.map_azimuths = azimuths;
  hbake::MapImage m = hbake::make_map(hbake::MapKind::horizon, spec, size, size);
  // Sines of smooth horizon elevations with a texel-scale ripple: as incompressible as real ones.
  for (std::size_t i = 0; i < m.pixels.size(); ++i)
    m.pixels[i] = static_cast<float>(std::sin(0.001 * static_cast<double>(i % 7919)) * 0.5 +
                                     0.01 * std::sin(1.7 * static_cast<double>(i)));
  struct Setting {
    const char* type;
    const char* compression;
  };
  for (const Setting s :
       {Setting{"float", "zip"}, Setting{"float", "piz"}, Setting{"float", "none"},
        Setting{"half", "zip"}, Setting{"half", "piz"}}) {
    spec.format.type =
        std::string(s.type) == "half" ? hbake::io::PixelType::half : hbake::io::PixelType::float32;
    spec.format.compression = s.compression;
    std::vector<double> t;
    std::size_t bytes = 0;
    for (int r = 0; r < runs; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      bytes = hbake::encode_map_file(m, spec, "bench").bytes.size();
      t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    std::sort(t.begin(), t.end());
    std::printf("horizon %dx%d x%d %-5s %-4s  %7.3f s  %10zu bytes\n", size, size, azimuths, s.type,
                s.compression, t[t.size() / 2], bytes);
  }
  return 0;
}
