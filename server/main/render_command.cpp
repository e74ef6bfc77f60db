// hbaked render MAPS --light E,A --out FILE: the lit render of a bake's maps under one light
// (METHOD 5, bake/render.hpp), as a one-channel float EXR.
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "bake/map_file.hpp"
#include "bake/render.hpp"
#include "common/error.hpp"
#include "io/map_writer.hpp"
#include "main/command.hpp"

namespace hbake::daemon {
namespace {

struct RenderFlags {
  std::string dir, out, method = "shadowed_normal";
  std::vector<double> light;
};

int run_render(const RenderFlags& f) {
  const render::Method method = render::method_from_name(f.method).value();
  const MapImage lit = render_map_files(f.dir, method, f.light.at(0), f.light.at(1));
  const auto bytes = io::encode_map(lit, {io::FileFormat::exr, io::PixelType::float32, "zip"});
  std::ofstream out(f.out, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) throw Error(ErrorCode::io, "cannot write '" + f.out + "'");
  return 0;
}

}  // namespace

Command add_render_command(CLI::App& app) {
  auto f = std::make_shared<RenderFlags>();
  CLI::App* render = app.add_subcommand(
      "render",
      "the baked maps lit by one distant light, as a float EXR (what a shader would show)");
  render->add_option("maps", f->dir, "folder of a bake's maps (DIR/<map>.exr, .png, .tif)")
      ->required()
      ->check(CLI::ExistingDirectory);
  render->add_option("--light", f->light, "elevation,azimuth in degrees (tangent frame)")
      ->required()
      ->delimiter(',')
      ->expected(2);
  render
      ->add_option("--method", f->method,
                   "which maps light it: shadowed_normal (max(0, L.c)), normal, bent_normal "
                   "(with ao) or rnm")
      ->check(CLI::IsMember({"shadowed_normal", "normal", "bent_normal", "rnm"}))
      ->capture_default_str();
  render->add_option("--out,-o", f->out, "the EXR to write (one channel Y, float)")->required();
  return {render, [f] { return run_render(*f); }};
}

}  // namespace hbake::daemon
