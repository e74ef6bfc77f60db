#include "fetch.hpp"

#include <openssl/evp.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <memory>
#include <system_error>

namespace hbake::client {

namespace fs = std::filesystem;

namespace {

// Same folder as the target (so rename is atomic), hidden, unique per process.
fs::path temp_path_for(const fs::path& target) {
  return target.parent_path() /
         ("." + target.filename().string() + ".part-" + std::to_string(::getpid()));
}

void commit(const fs::path& temp, const fs::path& target) {
  std::error_code ec;
  fs::rename(temp, target, ec);
  if (ec) {
    fs::remove(temp, ec);
    throw ClientError(ErrorKind::local, "cannot write '" + target.string() + "'");
  }
}

std::string extension_for(const std::string& format) {
  if (format == "png16") return ".png";
  if (format == "tiff16") return ".tif";
  return ".exr";
}

// A job's file name becomes a path inside out_dir: never let it climb out.
void check_file_name(const std::string& name) {
  if (name.empty() || name == "." || name == ".." || name.find('/') != std::string::npos ||
      name.find('\\') != std::string::npos)
    throw ClientError(ErrorKind::protocol, "the server named an output file '" + name + "'");
}

}  // namespace

namespace {

// SHA-256 through OpenSSL's EVP interface, as lowercase hex.
class Sha256 {
 public:
  Sha256() : ctx_(EVP_MD_CTX_new(), &EVP_MD_CTX_free) {
    EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr);
  }
  void update(const char* data, std::size_t size) { EVP_DigestUpdate(ctx_.get(), data, size); }
  std::string hex() {
    std::array<unsigned char, EVP_MAX_MD_SIZE> digest{};
    unsigned int size = 0;
    EVP_DigestFinal_ex(ctx_.get(), digest.data(), &size);
    std::string out;
    for (unsigned int i = 0; i < size; ++i) {
      char b[3];
      std::snprintf(b, sizeof b, "%02x", digest[i]);
      out += b;
    }
    return out;
  }

 private:
  std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> ctx_;
};

}  // namespace

std::string sha256_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ClientError(ErrorKind::local, "cannot read '" + path.string() + "'");
  Sha256 h;
  std::array<char, 1 << 16> buf{};
  while (in) {
    in.read(buf.data(), buf.size());
    h.update(buf.data(), static_cast<std::size_t>(in.gcount()));
  }
  return h.hex();
}

std::string sha256_bytes(const std::string& bytes) {
  Sha256 h;
  h.update(bytes.data(), bytes.size());
  return h.hex();
}

void write_file_atomically(const fs::path& path, const std::string& bytes) {
  const fs::path temp = temp_path_for(path);
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) {
      std::error_code ec;
      fs::remove(temp, ec);
      throw ClientError(ErrorKind::local, "cannot write '" + path.string() + "'");
    }
  }
  commit(temp, path);
}

std::vector<fs::path> fetch_outputs(ApiClient& api, const json& job, const FetchOptions& options) {
  const std::string id = string_field(job, "id");
  if (!job.contains("outputs") || !job["outputs"].is_array())
    throw ClientError(ErrorKind::protocol, "job " + id + " lists no outputs");
  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec)
    throw ClientError(ErrorKind::local,
                      "cannot create folder '" + options.out_dir.string() + "': " + ec.message());
  std::vector<fs::path> written;
  for (const json& o : job["outputs"]) {
    const std::string map = string_field(o, "map");
    std::string file = string_field(o, "file");
    std::string path = string_field(o, "url");
    if (path.empty()) path = "/v1/jobs/" + id + "/outputs/" + map + ".exr";
    // An absolute URL is taken as a path on the same server.
    if (const std::size_t scheme = path.find("://"); scheme != std::string::npos)
      path = path.substr(std::min(path.find('/', scheme + 3), path.size()));
    const bool as_baked = options.format.empty();
    if (!as_baked) {
      check_file_name(map);
      file = map + extension_for(options.format);
      path = "/v1/jobs/" + id + "/outputs/" + map + ".exr";
      if (options.format != "exr") path += "?format=" + options.format;
    }
    check_file_name(file);
    const fs::path target = options.out_dir / file;
    const fs::path temp = temp_path_for(target);
    try {
      api.download(path, temp);
      if (as_baked && o.contains("bytes") && o["bytes"].is_number_unsigned() &&
          fs::file_size(temp) != o["bytes"].get<std::uintmax_t>())
        throw ClientError(ErrorKind::protocol, file + ": got " +
                                                   std::to_string(fs::file_size(temp)) +
                                                   " bytes, the job lists " + o["bytes"].dump());
      const std::string sha = string_field(o, "sha256");
      if (as_baked && sha.size() == 64 && sha256_file(temp) != sha)
        throw ClientError(ErrorKind::protocol, file + ": SHA-256 does not match the job's");
    } catch (...) {
      fs::remove(temp, ec);
      throw;
    }
    commit(temp, target);
    written.push_back(target);
  }
  const fs::path manifest = options.out_dir / "job.json";
  write_file_atomically(manifest, job.dump(2) + "\n");
  written.push_back(manifest);
  return written;
}

}  // namespace hbake::client
