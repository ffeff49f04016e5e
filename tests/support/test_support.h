// Shared helpers for the test executables.
#pragma once

#include <gtest/gtest.h>

#include <string>

namespace vdbscan::test {

/// The shared data folder from $VDBSCAN_DATA, or "" when unset or missing.
std::string dataDir();

/// Path of `relative` inside the data folder, or "" when the data folder or that entry is
/// absent. Use with VDBSCAN_REQUIRE_DATA.
std::string dataPath(const std::string& relative);

/// A fresh empty folder under the system temp folder, removed at the end of the test program.
std::string tempDir(const std::string& tag);

}  // namespace vdbscan::test

/// Declares `var` as the path of `relative` in $VDBSCAN_DATA, or skips the test with a message.
#define VDBSCAN_REQUIRE_DATA(var, relative)                                              \
  const std::string var = ::vdbscan::test::dataPath(relative);                           \
  if (var.empty()) {                                                                      \
    GTEST_SKIP() << "real data '" << (relative)                                          \
                 << "' not found: set VDBSCAN_DATA to the shared data folder to run this"; \
  }
