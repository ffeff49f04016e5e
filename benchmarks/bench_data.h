// The shared data folder for the benchmarks, found as tests/support/test_support.h finds it for
// the tests (that header pulls in GoogleTest, which the benchmarks do not link): through
// $VDBSCAN_DATA only.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <string>

namespace vdbscan::bench {

/// Path of `relative` inside $VDBSCAN_DATA, or "" when the variable is unset or the entry absent.
inline std::string dataPath(const std::string& relative) {
  const char* env = std::getenv("VDBSCAN_DATA");
  if (!env || !*env) return "";
  const std::filesystem::path p = std::filesystem::path(env) / relative;
  return std::filesystem::exists(p) ? p.string() : "";
}

}  // namespace vdbscan::bench
