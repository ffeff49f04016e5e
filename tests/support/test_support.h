// Shared helpers for the test executables.
#pragma once

#include <gtest/gtest.h>

#include <exception>
#include <string>

#include "support/data_dir.h"
#include "vdbscan/core/error.h"

namespace vdbscan::test {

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

/// Declares `var` as the path of `relative` in $VDBSCAN_DATA. When the variable is unset the
/// test is skipped with a message; when it is set and the entry is missing the test fails.
#define VDBSCAN_REQUIRE_DATA(var, relative)                                                          \
  const std::string var = ::vdbscan::test::dataPath(relative);                                       \
  if ((var).empty()) {                                                                               \
    if (::vdbscan::test::dataRequired()) {                                                           \
      FAIL() << "VDBSCAN_DATA is set to '" << ::vdbscan::test::dataRoot() << "' but '" << (relative) \
             << "' is not in it";                                                                    \
    }                                                                                                \
    GTEST_SKIP() << "real data '" << (relative)                                                      \
                 << "' not found: set VDBSCAN_DATA to the shared data folder to run this";           \
  }
