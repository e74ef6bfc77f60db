// The seed's comparison table, measured (bench/comparison.sh renders docs/comparison.md).
// Height maps in three classes (low-frequency, high-frequency, shadow-heavy) are baked once on
// the device (normal, shadowed_normal, ao, bent_normal with uniform weighting, self-shadowed
// rnm) and each method's maps are shaded under distant lights (server/bake/render, the same code
// as the job preview) against the ground truth V(L) max(0, L.N) from exact reference horizons
// at L's azimuth. Measured: RMS error per class x elevation x method over texels and 16
// azimuths; the spread of the per-azimuth RMS at fixed elevation; bake-then-rotate vs
// rotate-then-bake for 90 degree rotations; the uniform-sky response vs ao. Writes
// results.json and raw float32 renders for the contact sheets into --out.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <thread>
#include <vector>

#include "bake/engine.hpp"
#include "bake/reference.hpp"
#include "bake/render.hpp"
#include "bake/spec.hpp"
#include "procedural.hpp"

namespace {

using hbake::HeightField;
using hbake::MapImage;
using hbake::render::Method;
using hbake::render::Vec3;
constexpr double kPi = std::numbers::pi;

using hbake::bench::hash01;

// Tileable value noise: octaves from `first` cells across, each half the amplitude.
double value_noise(double u, double v, int first, int octaves) {
  return hbake::bench::value_noise(u, v, first, octaves, static_cast<std::uint32_t>(17 * first));
}

struct MapDef {
  std::string name;
  double depth;
};

struct ClassDef {
  std::string name;
  std::string title;
  std::vector<MapDef> maps;
};

const std::vector<ClassDef> kClasses = {
    {"low", "low-frequency (smooth bumps)", {{"bumps", 0.05}, {"hills", 0.04}}},
    {"high", "high-frequency (fine noise)", {{"fine_noise", 0.01}, {"pebbles", 0.008}}},
    {"shadow",
     "shadow-heavy (cliffs, grooves, deep noise)",
     {{"cliffs", 0.08}, {"grooves", 0.1}, {"deep_noise", 0.12}}},
};

double map_value(const std::string& kind, double u, double v) {
  if (kind == "bumps")
    return 0.5 + 0.25 * std::sin(2 * kPi * 2 * u) * std::cos(2 * kPi * 3 * v) +
           0.15 * std::cos(2 * kPi * (u + 2 * v));
  if (kind == "hills") return value_noise(u, v, 3, 2);
  if (kind == "fine_noise") return value_noise(u, v, 32, 2);
  if (kind == "pebbles") {
    // Small round bumps on a 24 x 24 lattice, jittered heights.
    const double x = u * 24, y = v * 24;
    const double fx = x - std::floor(x) - 0.5, fy = y - std::floor(y) - 0.5;
    const double r2 = (fx * fx + fy * fy) * 4;
    const double k = hash01(static_cast<std::uint32_t>(x), static_cast<std::uint32_t>(y), 3);
    return r2 < 1 ? (0.5 + 0.5 * k) * std::sqrt(1 - r2) : 0.0;
  }
  if (kind == "cliffs") return std::floor(5.0 * value_noise(u, v, 4, 2)) / 5.0;  // terraces
  if (kind == "grooves") {
    double depth = 0;
    for (int k = 0; k < 3; ++k) {
      const double d = std::abs(std::remainder(u * (k + 1) + v * (2 - k) + 0.1 * k, 1.0 / 2));
      depth = std::max(depth, std::max(0.0, 1.0 - d * 40.0));
    }
    return 0.6 - 0.5 * depth + 0.05 * std::sin(2 * kPi * u);
  }
  if (kind == "deep_noise") return value_noise(u, v, 4, 6);
  return 0.0;
}

HeightField make_map(const std::string& kind, int n) {
  return hbake::bench::sample_map(n, [&](double u, double v) { return map_value(kind, u, v); });
}

// 90 degrees counter-clockwise in the tangent frame (x right, y up): (x, y) -> (-y, x), i.e.
// R(col', row') = F(col, row) with col' = row, row' = (n - col) mod n (square, wrap).
HeightField rotate_field(const HeightField& f) {
  const int n = f.width;
  HeightField r = f;
  for (int row = 0; row < n; ++row)
    for (int col = 0; col < n; ++col)
      r.values[static_cast<std::size_t>((n - col) % n) * n + row] =
          f.values[static_cast<std::size_t>(row) * n + col];
  return r;
}

// Bake-then-rotate: pixels moved like rotate_field; vectors rotated (x, y) -> (-y, x) when
// `vector`; rnm weights (a 3-lobe basis has no 90 degree symmetry) moved unchanged.
MapImage rotate_map(const MapImage& m, bool vector) {
  const int n = m.width, ch = m.channels();
  MapImage r = m;
  for (int row = 0; row < n; ++row)
    for (int col = 0; col < n; ++col) {
      const std::size_t src = static_cast<std::size_t>(row) * n + col;
      const std::size_t dst = static_cast<std::size_t>((n - col) % n) * n + row;
      for (int a = 0; a < ch; ++a) r.pixels[dst * ch + a] = m.pixels[src * ch + a];
      if (vector) {
        r.pixels[dst * 3] = -m.pixels[src * 3 + 1];
        r.pixels[dst * 3 + 1] = m.pixels[src * 3];
      }
    }
  return r;
}

const MapImage& find(const std::vector<MapImage>& maps, const std::string& name) {
  for (const auto& m : maps)
    if (m.name == name) return m;
  throw std::runtime_error("missing map " + name);
}

hbake::render::MethodMaps method_maps(const std::vector<MapImage>& maps) {
  return {&find(maps, "normal"), &find(maps, "shadowed_normal"), &find(maps, "ao"),
          &find(maps, "bent_normal"), &find(maps, "rnm")};
}

const std::vector<Method> kMethods = {Method::classic_normal, Method::bent_normal, Method::rnm,
                                      Method::shadowed_normal};
const std::vector<double> kElevations = {5, 10, 20, 30, 45, 60, 80};
constexpr int kAzimuths = 16;

struct Sums {
  double sq = 0;
  std::size_t n = 0;
  void add(double e) {
    sq += e * e;
    ++n;
  }
  double rms() const { return n ? std::sqrt(sq / n) : 0.0; }
};

void write_f32(const std::filesystem::path& p, const std::vector<float>& v) {
  std::ofstream o(p, std::ios::binary);
  o.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * 4));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hbake comparison: the seed's table, measured"};
  int size = 96, directions = 64;
  std::string out_dir = "comparison-out";
  double sheet_azimuth_deg = 30;
  app.add_option("--size", size, "map size (square)");
  app.add_option("--directions", directions, "bake directions (sweep)");
  app.add_option("--out", out_dir, "output folder (results.json, renders)");
  app.add_option("--sheet-azimuth", sheet_azimuth_deg, "light azimuth of the contact sheets");
  CLI11_PARSE(app, argc, argv);
  std::filesystem::create_directories(out_dir);

  hbake::Engine engine;
  auto bake = [&](const HeightField& f, double depth) {
    nlohmann::json j = {{"quality", "custom"},
                        {"depth", depth},
                        {"borders", "wrap"},
                        {"outputs", {"normal", "shadowed_normal", "ao", "bent_normal", "rnm"}},
                        {"bent_normal", {{"weighting", "uniform"}}},
                        {"horizon", {{"algorithm", "sweep"}, {"directions", directions}}}};
    return engine.bake(f, hbake::parse_spec(j)).maps;
  };

  nlohmann::json results = {{"size", size},
                            {"directions", directions},
                            {"device", engine.device_info().name},
                            {"elevations", kElevations},
                            {"azimuths", kAzimuths},
                            {"sheet_azimuth", sheet_azimuth_deg},
                            {"classes", nlohmann::json::array()}};
  for (const ClassDef& cls : kClasses) {
    // [method][elevation][azimuth]
    std::vector<std::vector<std::vector<Sums>>> err(
        kMethods.size(),
        std::vector<std::vector<Sums>>(kElevations.size(), std::vector<Sums>(kAzimuths)));
    std::vector<Sums> rot(kMethods.size()), sky(kMethods.size());
    nlohmann::json maps_json = nlohmann::json::array();
    for (std::size_t mi = 0; mi < cls.maps.size(); ++mi) {
      const MapDef& def = cls.maps[mi];
      const HeightField f = make_map(def.name, size);
      const auto maps = bake(f, def.depth);
      const auto mm = method_maps(maps);
      hbake::reference::Options opt;
      opt.borders = hbake::Borders::wrap;
      opt.depth = def.depth;
      const hbake::reference::PreparedMap prepared(f, opt);
      maps_json.push_back({{"name", def.name}, {"depth", def.depth}});
      const std::size_t texels = static_cast<std::size_t>(size) * size;
      // Lights x texels; ground truth horizons in parallel over lights.
      std::vector<std::vector<float>> truth(kElevations.size() * kAzimuths);
      {
        std::atomic<std::size_t> next{0};
        auto work = [&] {
          for (std::size_t k; (k = next++) < truth.size();) {
            const double e = kElevations[k / kAzimuths] * kPi / 180;
            const double a = 2 * kPi * static_cast<double>(k % kAzimuths) / kAzimuths;
            truth[k] = hbake::render::ground_truth(prepared, hbake::render::light_direction(e, a));
          }
        };
        std::vector<std::jthread> pool;
        for (unsigned t = 0; t < std::max(1u, std::thread::hardware_concurrency()); ++t)
          pool.emplace_back(work);
      }
      for (std::size_t ei = 0; ei < kElevations.size(); ++ei)
        for (int ai = 0; ai < kAzimuths; ++ai) {
          const Vec3 l =
              hbake::render::light_direction(kElevations[ei] * kPi / 180, 2 * kPi * ai / kAzimuths);
          const auto& t = truth[ei * kAzimuths + static_cast<std::size_t>(ai)];
          for (std::size_t m = 0; m < kMethods.size(); ++m) {
            const auto s = hbake::render::shade(kMethods[m], mm, l);
            for (std::size_t i = 0; i < texels; ++i) err[m][ei][ai].add(s[i] - t[i]);
          }
        }
      // Uniform sky vs ao.
      const auto& ao = find(maps, "ao").pixels;
      for (std::size_t m = 0; m < kMethods.size(); ++m) {
        const auto s = hbake::render::uniform_sky(kMethods[m], mm);
        for (std::size_t i = 0; i < texels; ++i) sky[m].add(s[i] - ao[i]);
      }
      // Rotations: rotate-then-bake vs bake-then-rotate, 90, 180, 270 degrees.
      {
        HeightField fr = f;
        std::vector<MapImage> btr = maps;
        for (int turn = 1; turn <= 3; ++turn) {
          fr = rotate_field(fr);
          for (auto& m : btr) m = rotate_map(m, m.name != "ao" && m.name != "rnm");
          const auto rtb = bake(fr, def.depth);
          const auto a = method_maps(rtb), b = method_maps(btr);
          for (double e : {10.0, 30.0, 60.0})
            for (int ai = 0; ai < kAzimuths; ++ai) {
              const Vec3 l =
                  hbake::render::light_direction(e * kPi / 180, 2 * kPi * ai / kAzimuths);
              for (std::size_t m = 0; m < kMethods.size(); ++m) {
                const auto sa = hbake::render::shade(kMethods[m], a, l);
                const auto sb = hbake::render::shade(kMethods[m], b, l);
                for (std::size_t i = 0; i < texels; ++i) rot[m].add(sa[i] - sb[i]);
              }
            }
        }
      }
      // Contact sheet renders: the first map of the class, one azimuth, every elevation.
      if (mi == 0) {
        write_f32(std::filesystem::path(out_dir) / (cls.name + "_height.f32"), f.values);
        for (std::size_t ei = 0; ei < kElevations.size(); ++ei) {
          const Vec3 l = hbake::render::light_direction(kElevations[ei] * kPi / 180,
                                                        sheet_azimuth_deg * kPi / 180);
          const std::string tag =
              cls.name + "_e" + std::to_string(static_cast<int>(kElevations[ei]));
          write_f32(std::filesystem::path(out_dir) / (tag + "_ground_truth.f32"),
                    hbake::render::ground_truth(prepared, l));
          for (Method m : kMethods)
            write_f32(std::filesystem::path(out_dir) /
                          (tag + "_" + hbake::render::method_name(m) + ".f32"),
                      hbake::render::shade(m, mm, l));
        }
      }
      std::cerr << cls.name << "/" << def.name << " done\n";
    }
    nlohmann::json cj = {{"name", cls.name}, {"title", cls.title}, {"maps", maps_json}};
    for (std::size_t m = 0; m < kMethods.size(); ++m) {
      nlohmann::json mj = {{"method", hbake::render::method_name(kMethods[m])}};
      nlohmann::json per_e = nlohmann::json::array();
      Sums all;
      for (std::size_t ei = 0; ei < kElevations.size(); ++ei) {
        Sums e_all;
        std::vector<double> per_a;
        for (const Sums& s : err[m][ei]) {
          e_all.sq += s.sq;
          e_all.n += s.n;
          per_a.push_back(s.rms());
        }
        all.sq += e_all.sq;
        all.n += e_all.n;
        const auto [lo, hi] = std::minmax_element(per_a.begin(), per_a.end());
        per_e.push_back({{"elevation", kElevations[ei]},
                         {"rms", e_all.rms()},
                         {"azimuth_min", *lo},
                         {"azimuth_max", *hi},
                         {"azimuth_rms", per_a}});
      }
      mj["per_elevation"] = per_e;
      mj["rms"] = all.rms();
      mj["rotation_rms"] = rot[m].rms();
      mj["sky_rms"] = sky[m].rms();
      cj["methods"].push_back(mj);
    }
    results["classes"].push_back(cj);
  }
  std::ofstream(std::filesystem::path(out_dir) / "results.json") << results.dump(1) << "\n";
  std::cerr << "wrote " << out_dir << "/results.json\n";
  return 0;
}
