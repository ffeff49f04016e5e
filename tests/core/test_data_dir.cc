// The data lookup of tests/support: a data set that VDBSCAN_DATA should hold and does not is a
// failure, not a skip.
#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "support/test_support.h"

namespace vdbscan {
namespace {

void requireMissingData() { VDBSCAN_REQUIRE_DATA(path, "no/such/data-set"); }

TEST(DataLookup, AMissingDataSetFailsWhenVdbscanDataIsSet) {
  const char* old = std::getenv("VDBSCAN_DATA");
  const std::string saved = old ? old : "";
  const std::string root = test::tempDir("data_root");
  ::setenv("VDBSCAN_DATA", root.c_str(), 1);
  EXPECT_TRUE(test::dataRequired());
  EXPECT_EQ(test::dataPath("no/such/data-set"), "");
  EXPECT_EQ(test::dataPath("."), root + "/.");
  EXPECT_FATAL_FAILURE(requireMissingData(), "is not in it");
  if (old) {
    ::setenv("VDBSCAN_DATA", saved.c_str(), 1);
  } else {
    ::unsetenv("VDBSCAN_DATA");
  }
}

}  // namespace
}  // namespace vdbscan
