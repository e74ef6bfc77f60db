// A job's files: outputs as stored or converted to another format, map previews, preview.png and
// the manifest; ETags and `immutable` caching, Range requests (one range: 206; several: the whole
// file; byte_ranges.hpp), derived files kept beside the outputs.
#include "service/api_files.hpp"

#include <httplib.h>

#include <algorithm>
#include <cctype>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "bake/map_file.hpp"
#include "bake/maps.hpp"
#include "bake/preview.hpp"
#include "bake/spec.hpp"
#include "common/durable_file.hpp"
#include "io/map_writer.hpp"
#include "service/api_errors.hpp"
#include "service/api_handlers.hpp"
#include "service/api_identity.hpp"
#include "service/api_query.hpp"
#include "service/byte_ranges.hpp"
#include "service/data_dir.hpp"
#include "service/http_front.hpp"

namespace hbake::service {

void require_succeeded(const JobRecord& job, const char* what) {
  if (job.state != JobState::succeeded)
    throw ApiError{
        409, "conflict",
        "job " + job.id + " is " + state_name(job.state) + "; " + what + " exist once it succeeded",
        ""};
}

std::pair<std::string, std::string> listed_map(const JobRecord& job, const std::string& map) {
  for (const auto& o : job.outputs)
    if (o.value("map", "") == map) return {o.value("file", ""), o.value("sha256", "")};
  return {};
}

namespace {

// A succeeded job's files never change: an ETag made from the stored file's SHA-256 and
// `Cache-Control: immutable`; true (304 sent, nothing else to do) when the caller has it.
bool not_modified(const httplib::Request& req, httplib::Response& res, const std::string& etag) {
  res.set_header("ETag", etag);
  res.set_header("Cache-Control", "private, max-age=31536000, immutable");
  if (req.get_header_value("If-None-Match") != etag) return false;
  res.status = 304;
  return true;
}

// The part of a `size`-byte file to send, from the request's Range (the front keeps it from the
// library, HttpFront::request_range; byte_ranges.hpp decides): [first, first + length) with the
// status and headers set (200, or 206 with Content-Range), or nullopt with a 416 answered
// (`Content-Range: bytes */size`). Range is for GET only; an If-Range other than the file's
// strong `etag` (none for the manifest) asks for the whole file (RFC 9110 13.1.5).
std::optional<std::pair<std::uint64_t, std::uint64_t>> byte_range(const httplib::Request& req,
                                                                  httplib::Response& res,
                                                                  std::uint64_t size,
                                                                  const std::string& etag) {
  res.set_header("Accept-Ranges", "bytes");
  std::optional<std::string> range = HttpFront::request_range();
  if (req.method != "GET" ||
      (req.has_header("If-Range") && (etag.empty() || req.get_header_value("If-Range") != etag)))
    range.reset();
  const RangeAnswer a = answer_range(range.value_or(""), size);
  switch (a.kind) {
    case RangeAnswer::Kind::partial:
      res.status = 206;
      res.set_header("Content-Range", content_range(a, size));
      return std::pair{a.first, a.length};
    case RangeAnswer::Kind::unsatisfiable:
      // Not an answer to keep: without the Range a cache would serve it for the file.
      res.headers.erase("Cache-Control");
      res.headers.erase("ETag");
      res.set_header("Content-Range", content_range(a, size));
      send_error(res, {416, "range_not_satisfiable", a.reason, ""});
      return std::nullopt;
    case RangeAnswer::Kind::whole:
      break;
  }
  res.status = 200;
  return std::pair{std::uint64_t{0}, size};
}

// Sends a file as it is on disk, in pieces (never the whole file in memory), with its length
// known up front; a Range request gets only those bytes (byte_range). The file is opened before
// the headers go out: a missing one is a 500 with a body, not a cut connection.
void stream_file(const httplib::Request& req, httplib::Response& res,
                 const std::filesystem::path& path, const char* type, const std::string& id,
                 const std::string& etag = "") {
  auto in = std::make_shared<std::ifstream>(path, std::ios::binary);
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (!*in || ec) throw ApiError{500, "internal", "output file of job " + id + " is missing", ""};
  const auto part = byte_range(req, res, size, etag);
  if (!part) return;
  // Named copies, not a structured binding: clang 14 cannot capture one in the lambda below.
  const std::uint64_t first = part->first, length = part->second;
  if (length == 0) return res.set_content("", type);  // an empty file: no provider to call
  // On a socket the front sends the bytes itself, at the reader's pace, without this thread.
  if (HttpFront::send_file(req, path, first, length)) {
    res.set_header("Content-Type", type);
    res.set_header("Content-Length", std::to_string(length));
    return;
  }
  res.set_content_provider(
      static_cast<std::size_t>(length), type,
      [in, first](std::size_t offset, std::size_t left, httplib::DataSink& sink) {
        constexpr std::size_t kPiece = 256 << 10;
        std::vector<char> buffer(std::min(left, kPiece));
        in->clear();
        in->seekg(static_cast<std::streamoff>(first + offset));
        in->read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
        const auto got = static_cast<std::size_t>(in->gcount());
        // A file cut short under us (it never is: outputs are immutable) ends the response.
        return got > 0 && sink.write(buffer.data(), got);
      });
}

// Bytes made in memory, sent as stream_file sends a file (Range included).
void send_bytes(const httplib::Request& req, httplib::Response& res, const std::string& bytes,
                const char* type, const std::string& etag) {
  if (const auto part = byte_range(req, res, bytes.size(), etag))
    res.set_content(bytes.substr(part->first, part->second), type);
}

// preview.png of a job baked with spec `preview: true` (bake/preview.hpp), as stored.
void get_preview(ApiContext& ctx, const httplib::Request& req, const std::string& id,
                 const Principal& who, httplib::Response& res) {
  const JobRecord job = must_get(ctx, id, who);
  require_succeeded(job, "outputs");
  bool listed = false;
  for (const auto& o : job.outputs) listed = listed || o.value("file", "") == "preview.png";
  if (!listed)
    throw ApiError{404, "not_found",
                   "job " + id + " has no preview (submit it with \"preview\": true)", ""};
  stream_file(req, res, output_path(ctx.options.data_dir, id, job.attempts, "preview.png"),
              "image/png", id);
}

// A file derived from a stored output (a conversion, a preview) is made once, kept beside the
// outputs (out/converted/<name>, gone with the job) and streamed from there like a stored file.
// Were it not kept (a full disk), it is sent from memory: the caller gets it either way.
template <class Make>
void send_derived(const httplib::Request& req, httplib::Response& res,
                  const std::filesystem::path& stored_path, const std::string& name,
                  const char* type, const std::string& id, const std::string& etag, Make make) {
  const auto derived = stored_path.parent_path() / "converted" / name;
  std::error_code ec;
  if (std::filesystem::is_regular_file(derived, ec))
    return stream_file(req, res, derived, type, id, etag);
  const std::vector<std::byte> bytes = make();
  try {
    std::filesystem::create_directories(derived.parent_path());
    write_file_atomically(derived.string(), bytes);
  } catch (const std::exception&) {
    // Not kept (no space, read-only): this request still gets it, the next makes it again.
  }
  send_bytes(req, res, std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size()), type,
             etag);
}

}  // namespace

// GET /v1/jobs/{id}/outputs/{map}.{exr,png,tif}: the stored file when it is in that format,
// otherwise the stored map converted through the map table (bake/map_file.hpp), so every URL a
// job lists and every format of every map answers. `?format=exr|png16|tiff16` (older clients)
// picks the format too.
void get_output(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1], name = req.matches[2];
  const Principal who = caller(ctx, req);
  const std::optional<std::string> format = query_param(req, "format");
  if (format && (name == "preview.png" || name == "manifest.json"))
    throw ApiError{422, "invalid_argument",
                   name + " has one format: format (exr, png16, tiff16) is for map files",
                   "format"};
  if (name == "preview.png") return get_preview(ctx, req, id, who, res);
  const JobRecord job = must_get(ctx, id, who);
  if (name == "manifest.json") {  // the bake's manifest, as the one-shot bake writes it
    require_succeeded(job, "outputs");
    res.set_header("Cache-Control", "private, max-age=31536000, immutable");
    return stream_file(req, res,
                       output_path(ctx.options.data_dir, id, job.attempts, "manifest.json"),
                       "application/json", id);
  }
  const auto dot = name.rfind('.');
  const MapDescriptor* map = dot == std::string::npos ? nullptr : find_map(name.substr(0, dot));
  std::optional<io::FileFormat> target = format_of_file(name);
  if (!map || !target || name.substr(dot) != io::file_extension(*target))
    throw ApiError{404, "not_found",
                   "no output '" + name +
                       "': outputs are {map}.exr, {map}.png, {map}.tif, preview.png and "
                       "manifest.json",
                   ""};
  if (format) {
    if (*format == "png16")
      target = io::FileFormat::png16;
    else if (*format == "tiff16")
      target = io::FileFormat::tiff16;
    else if (*format == "exr")
      target = io::FileFormat::exr;
    else
      throw ApiError{422, "invalid_argument", "format must be exr, png16 or tiff16", "format"};
  }
  require_succeeded(job, "outputs");
  const auto listed = listed_map(job, map->name);
  const std::string &file = listed.first, &sha256 = listed.second;
  if (file.empty())
    throw ApiError{404, "not_found", "job " + id + " has no map '" + map->name + "'", ""};
  // A succeeded job's maps never change: the ETag is the stored file's SHA-256 (with the target
  // format for a conversion, itself a pure function of the stored bytes), and a caller that has
  // it gets 304 without the file being read.
  const bool stored = format_of_file(file) == target;
  const std::string etag =
      "\"" + sha256 + (stored ? "" : std::string("-") + (io::file_extension(*target) + 1)) + "\"";
  if (!sha256.empty() && not_modified(req, res, etag)) return;
  const auto stored_path = output_path(ctx.options.data_dir, id, job.attempts, file);
  if (stored) return stream_file(req, res, stored_path, content_type(*target), id, etag);
  send_derived(req, res, stored_path, name, content_type(*target), id, etag, [&] {
    std::ifstream in(stored_path, std::ios::binary);
    if (!in) throw ApiError{500, "internal", "output file of job " + id + " is missing", ""};
    const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    return convert_map_file(std::as_bytes(std::span(bytes.data(), bytes.size())), file, map->kind,
                            readable_spec(job), *target)
        .bytes;
  });
}

// GET /v1/jobs/{id}/previews/{map}.png: the map's tile of the job preview, alone (at most
// kPreviewTile texels on the longer side, coloured as the preview colours it), for pages that
// show every map without fetching whole files. Kept like a conversion.
void get_map_preview(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1], map_name_part = req.matches[2];
  const JobRecord job = must_get(ctx, id, caller(ctx, req));
  const MapDescriptor* map = find_map(map_name_part);
  if (!map)
    throw ApiError{404, "not_found", "no map '" + map_name_part + "' (the map table's names)", ""};
  require_succeeded(job, "previews");
  const auto listed = listed_map(job, map->name);
  const std::string &file = listed.first, &sha256 = listed.second;
  if (file.empty())
    throw ApiError{404, "not_found", "job " + id + " has no map '" + map->name + "'", ""};
  const std::string etag = "\"" + sha256 + "-preview\"";
  if (!sha256.empty() && not_modified(req, res, etag)) return;
  const auto stored_path = output_path(ctx.options.data_dir, id, job.attempts, file);
  send_derived(req, res, stored_path, std::string("preview-") + map->name + ".png", "image/png", id,
               etag, [&] {
                 MapImage baked = read_map_file(stored_path, map->kind);
                 baked.name = map->name;
                 return io::encode_map(map_preview(baked),
                                       {io::FileFormat::png16, io::PixelType::half, "zip"});
               });
}

namespace {

// Content-Disposition for a file name from an upload (any UTF-8): a plain ASCII fallback in
// `filename` (quotes, backslashes, controls and non-ASCII as '_') and the name itself in
// `filename*` (RFC 6266, RFC 8187 percent-encoding).
std::string attachment(const std::string& name) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string plain, encoded;
  for (const unsigned char c : name) {
    plain.push_back(c < 0x20 || c >= 0x7f || c == '"' || c == '\\' ? '_' : static_cast<char>(c));
    if (std::isalnum(c) || c == '.' || c == '-' || c == '_') {
      encoded.push_back(static_cast<char>(c));
    } else {
      encoded += {'%', kHex[c >> 4], kHex[c & 15]};
    }
  }
  return "attachment; filename=\"" + plain + "\"; filename*=UTF-8''" + encoded;
}

}  // namespace

// GET /v1/jobs/{id}/input: the height map as it was uploaded, in any state of the job, under its
// file name: what a resubmission (the web page's Resubmit) or a pipeline that kept only the job
// id sends again.
void get_input(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1];
  const JobRecord job = must_get(ctx, id, caller(ctx, req));
  const std::string sha256 = job.input.value("sha256", std::string());
  const std::string etag = sha256.empty() ? "" : "\"" + sha256 + "\"";
  if (!etag.empty() && not_modified(req, res, etag)) return;
  res.set_header("Content-Disposition",
                 attachment(job.input.value("filename", std::string("height"))));
  stream_file(req, res, job_dir(ctx.options.data_dir, id) / "input", "application/octet-stream", id,
              etag);
}

}  // namespace hbake::service
