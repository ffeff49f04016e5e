// Shared helpers for the test executables.
#pragma once

#include <gtest/gtest.h>

#include <exception>
#include <string>

#include "vdbscan/core/error.h"

namespace vdbscan::test {

/// The shared data folder from $VDBSCAN_DATA, or "" when unset or missing.
std::string dataDir();

/// Path of `relative` inside the data folder, or "" when the data folder or that entry is
/// absent. Use with VDBSCAN_REQUIRE_DATA.
std::string dataPath(const std::string& relative);

/// A fresh empty folder under the system temp folder, removed at the end of the test program.
std::string tempDir(const std::string& tag);

/// The message of the InputError `f` throws, or "" (with a test failure) when it throws none
/// or another exception.
template <typename F>
std::string inputErrorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got: " << e.what();
    return "";
  }
  ADD_FAILURE() << "expected InputError, nothing thrown";
  return "";
}

}  // namespace vdbscan::test

/// Declares `var` as the path of `relative` in $VDBSCAN_DATA, or skips the test with a message.
#define VDBSCAN_REQUIRE_DATA(var, relative)                                              \
  const std::string var = ::vdbscan::test::dataPath(relative);                           \
  if (var.empty()) {                                                                      \
    GTEST_SKIP() << "real data '" << (relative)                                          \
                 << "' not found: set VDBSCAN_DATA to the shared data folder to run this"; \
  }
