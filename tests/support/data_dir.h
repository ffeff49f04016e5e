// Where the measured data of ../shared/data is found, for tests and benchmarks alike (header
// only: the benchmarks do not link GoogleTest). Only through $VDBSCAN_DATA: when it is unset,
// data tests skip with a message; when it is set (CI sets it), a missing file is a failure, so
// a green run proves the real-data tests ran.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <string>

namespace vdbscan::test {

/// $VDBSCAN_DATA, or "" when unset or empty.
inline std::string dataRoot() {
  const char* env = std::getenv("VDBSCAN_DATA");
  return env && *env ? std::string(env) : std::string();
}

/// True when $VDBSCAN_DATA is set: then every data set the tests name must be there.
inline bool dataRequired() { return !dataRoot().empty(); }

/// Path of `relative` inside $VDBSCAN_DATA, or "" when the variable is unset or the entry is
/// absent (the caller tells the two apart with dataRequired()).
inline std::string dataPath(const std::string& relative) {
  const std::string root = dataRoot();
  if (root.empty()) return "";
  const std::filesystem::path p = std::filesystem::path(root) / relative;
  return std::filesystem::exists(p) ? p.string() : "";
}

}  // namespace vdbscan::test
