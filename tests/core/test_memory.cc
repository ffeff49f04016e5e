#include <gtest/gtest.h>

#include "support/test_support.h"
#include "vdbscan/core/memory.h"

namespace vdbscan {
namespace {

TEST(MemoryBudget, DefaultIsMostOfThePhysicalMemoryAndScopedBudgetsRestore) {
  const std::uint64_t d = defaultMemoryBudget();
  EXPECT_GE(d, std::uint64_t(256) << 20);
  EXPECT_EQ(memoryBudget(), d);
  {
    ScopedMemoryBudget b(1000);
    EXPECT_EQ(memoryBudget(), 1000u);
    EXPECT_NO_THROW(checkAllocation(1000, "x"));
    const std::string why =
        test::inputErrorOf([] { checkAllocation(1001, "a.nrrd: 2 slices", "read a region"); });
    EXPECT_EQ(
        why,
        "a.nrrd: 2 slices would need 1001 bytes, more than the memory budget of 1000 bytes (--max-memory); "
        "read a region");
  }
  EXPECT_EQ(memoryBudget(), d);
}

TEST(MemoryBudget, ProductsThatWrapAreRefused) {
  EXPECT_EQ(checkedProduct({2, 3, 7}, "v"), 42u);
  EXPECT_EQ(checkedProduct({0, ~std::uint64_t(0)}, "v"), 0u);
  const std::string why = test::inputErrorOf([] {
    checkedProduct({1073741824ull, 1073741824ull, 8, 4}, "raw volume");
  });
  EXPECT_EQ(why, "raw volume: the size does not fit in 64 bits");
}

TEST(MemoryBudget, SizesParseAndPrintInBinaryUnits) {
  EXPECT_EQ(parseByteSize("512M"), 512ull << 20);
  EXPECT_EQ(parseByteSize("1G"), 1ull << 30);
  EXPECT_EQ(parseByteSize("1.5GB"), 3ull << 29);
  EXPECT_EQ(parseByteSize("64k"), 64ull << 10);
  EXPECT_EQ(parseByteSize("2048"), 2048u);
  for (const char* bad : {"", "G", "-1G", "1X", "nanG", " 1G", "0"}) {
    EXPECT_FALSE(test::inputErrorOf([&] { parseByteSize(bad); }).empty()) << bad;
  }
  EXPECT_EQ(formatBytes(300), "300 bytes");
  EXPECT_EQ(formatBytes(1536ull << 20), "1.5 GB");
  EXPECT_EQ(formatBytes(80ull << 30), "80.0 GB");
}

}  // namespace
}  // namespace vdbscan
