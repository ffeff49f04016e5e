// Writes that never leave a half-written file behind: write to a temporary file in the same
// folder, then rename over the target (POSIX rename is atomic within a file system).
#pragma once

#include <functional>
#include <string>

namespace vdbscan {

/// Creates the parent folders of `path`, calls `write(tmp_path)` to produce the content in a
/// temporary file beside `path`, then renames it to `path`. If `write` throws, the temporary
/// file is removed, `path` is untouched and the exception propagates. Throws IoError when the
/// folder cannot be created or the rename fails.
void writeFileAtomically(const std::string& path,
                         const std::function<void(const std::string& tmp_path)>& write);

/// Convenience: writes `content` bytes atomically.
void writeTextAtomically(const std::string& path, const std::string& content);

/// Reads a whole file; throws IoError naming the file when it cannot be read.
std::string readTextFile(const std::string& path);

/// Creates a folder and its parents; throws IoError naming it on failure.
void makeDirectories(const std::string& path);

}  // namespace vdbscan
