#include "vdbscan/core/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <system_error>

#include "vdbscan/core/error.h"

namespace vdbscan {

namespace fs = std::filesystem;

void makeDirectories(const std::string& path) {
  if (path.empty()) return;
  std::error_code ec;
  fs::create_directories(path, ec);
  if (ec && !fs::is_directory(path)) {
    throw IoError(path + ": cannot create folder: " + ec.message());
  }
}

void writeFileAtomically(const std::string& path,
                         const std::function<void(const std::string& tmp_path)>& write) {
  const fs::path target(path);
  if (target.has_parent_path()) makeDirectories(target.parent_path().string());
  // Unique per process and call, in the target's folder so that rename stays on one device.
  static std::atomic<unsigned> counter{0};
  const std::string tmp = (target.has_parent_path() ? target.parent_path() / "" : fs::path()).string() + "." +
                          target.filename().string() + ".tmp" + std::to_string(::getpid()) + "_" +
                          std::to_string(counter++);
  try {
    write(tmp);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
  std::error_code ec;
  fs::rename(tmp, target, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw IoError(path + ": cannot write: " + ec.message());
  }
}

void writeTextAtomically(const std::string& path, const std::string& content) {
  writeFileAtomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw IoError(path + ": cannot open for writing");
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.close();
    if (!out) throw IoError(path + ": write failed (disk full?)");
  });
}

std::string readTextFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw IoError(path + (fs::exists(path) ? ": cannot be read" : ": no such file"));
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace vdbscan
