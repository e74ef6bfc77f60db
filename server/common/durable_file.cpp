#include "common/durable_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <system_error>

#include "common/error.hpp"

namespace hbake {

void write_file_atomically(const std::string& path, const std::vector<std::byte>& bytes) {
  static std::atomic<unsigned> counter{0};
  const std::string temp =
      path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter.fetch_add(1));
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw_file_error("cannot create", temp);
  std::size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int saved = errno;
      ::close(fd);
      ::unlink(temp.c_str());
      errno = saved;
      throw_file_error("cannot write", temp);
    }
    written += static_cast<std::size_t>(n);
  }
  const bool synced = ::fsync(fd) == 0;
  const int sync_errno = errno;
  if (const bool closed = ::close(fd) == 0; !synced || !closed) {
    if (!synced) errno = sync_errno;  // a full disk may show only here
    const int saved = errno;
    ::unlink(temp.c_str());
    errno = saved;
    throw_file_error("cannot flush", temp);
  }
  if (::rename(temp.c_str(), path.c_str()) != 0) {
    ::unlink(temp.c_str());
    throw_file_error("cannot rename into", path);
  }
  // The rename lives in the folder's entries: without this a power cut can lose the new name.
  sync_directory(std::filesystem::path(path).parent_path());
}

void sync_directory(const std::filesystem::path& dir) {
  const std::string folder = dir.empty() ? std::string(".") : dir.string();
  const int fd = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw_file_error("cannot open folder", folder);
  if (::fsync(fd) != 0) {
    const int saved = errno;
    ::close(fd);
    errno = saved;
    throw_file_error("cannot flush folder", folder);
  }
  ::close(fd);
}

void create_directories_durably(const std::filesystem::path& dir) {
  namespace fs = std::filesystem;
  if (dir.empty() || fs::is_directory(dir)) return;
  create_directories_durably(dir.parent_path());
  if (::mkdir(dir.c_str(), 0755) != 0 && errno != EEXIST)
    throw_file_error("cannot create", dir.string());
  sync_directory(dir.parent_path());
}

void remove_all_durably(const std::filesystem::path& path) {
  std::error_code ec;
  std::filesystem::remove_all(path, ec);
  if (ec) throw Error(ErrorCode::io, "cannot remove '" + path.string() + "': " + ec.message());
  sync_directory(path.parent_path());
}

}  // namespace hbake
