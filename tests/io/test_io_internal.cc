// The io module's private helpers (libvdbscan/src/io/io_internal.h).
#include <gtest/gtest.h>

#include "../../libvdbscan/src/io/io_internal.h"

namespace vdbscan::io_internal {
namespace {

TEST(IoInternal, ExtensionsAndImageKinds) {
  EXPECT_EQ(lowerExtension("a/b/View01.PNG"), ".png");
  EXPECT_EQ(lowerExtension("noext"), "");
  EXPECT_TRUE(isImageExtension(".JPEG", ImageKind::Photo));
  EXPECT_FALSE(isImageExtension(".tif", ImageKind::Photo));
  EXPECT_TRUE(isImageExtension(".tif", ImageKind::Mask));
  EXPECT_EQ(imageExtensionList(ImageKind::Photo), "png, jpg, jpeg, ppm, pgm or pnm");
  EXPECT_TRUE(isImageExtension(".TIFF", ImageKind::Slice));
  EXPECT_FALSE(isImageExtension(".jpg", ImageKind::Slice));
  EXPECT_EQ(imageExtensionList(ImageKind::Slice), "png, tif or tiff");
  EXPECT_TRUE(endsWith("dinoSR_par.txt", "_par.txt"));
}

TEST(IoInternal, TokenizerCutsCommentsAndKeepsLineNumbers) {
  const auto lines = tokenizeLines("# head\n\n1 2 # three\r\n  4\t5  \n");
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0].number, 3);
  EXPECT_EQ(lines[0].tokens, (std::vector<std::string>{"1", "2"}));
  EXPECT_EQ(lines[1].number, 4);
  EXPECT_EQ(tokenizeLines("a#b", false)[0].tokens[0], "a#b");
}

TEST(IoInternal, NumbersMustBeWholeTokens) {
  double d = 0;
  long long n = 0;
  EXPECT_TRUE(parseFiniteDouble("-1.5e3", &d));
  EXPECT_EQ(d, -1500);
  for (const char* bad : {"3abc", "", "1e999", "nan", "inf", " 1"})
    EXPECT_FALSE(parseFiniteDouble(bad, &d)) << bad;
  EXPECT_TRUE(parseInteger("721", 0, 1000, &n));
  EXPECT_EQ(n, 721);
  for (const char* bad : {"3abc", "1.5", "1001", "-1", "99999999999999999999"})
    EXPECT_FALSE(parseInteger(bad, 0, 1000, &n)) << bad;
}

}  // namespace
}  // namespace vdbscan::io_internal
