// Encoding cost of the maps a bake writes (bake/map_file.hpp: the table's value encoding, the
// header, OpenImageIO's encoder): a 32-channel horizon map is the worst case (128 MiB of float at
// 1024^2). Prints one line per setting: median seconds of --runs encodes and the bytes written.
//   hbake_bench_encode [--size 1024] [--azimuths 32] [--runs 3]
//   hbake_bench_encode --size N --write-height FILE   (the benchmark map as a 16-bit PNG)
// --baked N: instead, bake the engine benchmark's map (bench/procedural.hpp terrain) at N^2,
// production, every map of the presets, and encode each as half with every lossless EXR
// compression, one encode at a time: the per-map compression choice (map_file.hpp) is made from
// these lines.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <vector>

#include "bake/engine.hpp"
#include "bake/map_file.hpp"
#include "bake/maps.hpp"
#include "io/map_writer.hpp"
#include "procedural.hpp"

namespace {

double median_seconds(const hbake::MapImage& m, const hbake::BakeSpec& spec, int runs,
                      std::size_t* bytes) {
  std::vector<double> t;
  for (int r = 0; r < runs; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    *bytes = hbake::encode_map_file(m, spec, "bench").bytes.size();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

int baked(int size, int runs) {
  hbake::BakeSpec spec = hbake::parse_spec(
      {{"quality", "production"},
       {"outputs", {"normal", "shadowed_normal", "ao", "bent_normal", "horizon", "rnm"}}});
  hbake::Engine engine;
  const hbake::BakeOutput out = engine.bake(hbake::bench::terrain(size), spec);
  for (const hbake::MapImage& m : out.maps)
    for (const char* c : {"zip", "zips", "piz", "none"}) {
      spec.format.compression = c;
      std::size_t bytes = 0;
      const double s = median_seconds(m, spec, runs, &bytes);
      std::printf("baked %s %dx%d x%d half %s %.3f s %zu bytes\n", m.name.c_str(), size, size,
                  m.channels(), c, s, bytes);
    }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hbake_bench_encode: time to encode a baked map, per format and compression"};
  int size = 1024, azimuths = 32, runs = 3;
  app.add_option("--size", size, "map width and height");
  app.add_option("--azimuths", azimuths, "horizon map channels");
  app.add_option("--runs", runs, "encodes per setting (median reported)");
  int baked_size = 0;
  app.add_option("--baked", baked_size,
                 "bake the benchmark map at this size and encode each of its maps instead");
  std::string height_file;
  app.add_option("--write-height", height_file,
                 "write the benchmark map at --size as a 16-bit PNG height map (the one-shot and "
                 "service benchmarks' input) and exit");
  CLI11_PARSE(app, argc, argv);
  if (baked_size > 0) return baked(baked_size, runs);
  if (!height_file.empty()) {
    const hbake::HeightField f = hbake::bench::terrain(size);
    hbake::MapImage m;
    m.name = "height";
    m.width = f.width;
    m.height = f.height;
    m.channel_names = {"Y"};
    m.pixels = f.values;
    hbake::io::WriteOptions png;
    png.format = hbake::io::FileFormat::png16;
    const std::vector<std::byte> bytes = hbake::io::encode_map(m, png);
    std::ofstream out(height_file, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
    return out ? 0 : 1;
  }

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
    std::size_t bytes = 0;
    const double seconds = median_seconds(m, spec, runs, &bytes);
    std::printf("horizon %dx%d x%d %-5s %-4s  %7.3f s  %10zu bytes\n", size, size, azimuths, s.type,
                s.compression, seconds, bytes);
  }
  return 0;
}
