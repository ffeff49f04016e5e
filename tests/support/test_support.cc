#include "support/test_support.h"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <vector>

namespace vdbscan::test {

namespace fs = std::filesystem;

namespace {
struct TempRoot {
  fs::path path;
  TempRoot() {
    path = fs::temp_directory_path() / ("vdbscan_test_" + std::to_string(::getpid()));
    fs::create_directories(path);
  }
  ~TempRoot() {
    if (!std::getenv("VDBSCAN_KEEP_TEST_FILES")) {
      std::error_code ec;
      fs::remove_all(path, ec);
    }
  }
};
}  // namespace

std::string tempDir(const std::string& tag) {
  static TempRoot root;
  static int counter = 0;
  const fs::path p = root.path / (tag + "_" + std::to_string(counter++));
  fs::create_directories(p);
  return p.string();
}

}  // namespace vdbscan::test
