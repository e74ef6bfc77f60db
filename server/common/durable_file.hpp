// Files and folders that survive a power cut: every write goes to a temp file beside the target,
// is flushed, renamed into place, and the folder holding the new name is flushed too. The bake
// pipeline writes its maps so, the service its job folders, the program cache its binaries.
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

namespace hbake {

// Temp file in the same folder + fsync + rename + fsync of the folder: a reader never sees a
// partial file, and once this returns the new name survives a power cut.
// Errors: Error(insufficient_storage) on ENOSPC or EDQUOT, Error(io) otherwise; a failed call
// leaves no temp file behind.
void write_file_atomically(const std::string& path, const std::vector<std::byte>& bytes);

// fsync of a folder, so the entries created, renamed or removed in it survive a power cut.
void sync_directory(const std::filesystem::path& dir);
// create_directories, syncing the parent of each folder it creates (errors as above).
void create_directories_durably(const std::filesystem::path& dir);
// remove_all of `path`, then a sync of its parent folder.
void remove_all_durably(const std::filesystem::path& path);

}  // namespace hbake
