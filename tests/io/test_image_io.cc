#include <gtest/gtest.h>

#include <fstream>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/memory.h"
#include "vdbscan/io/image_io.h"

namespace vdbscan {
namespace {

cv::Mat gradient(int w, int h, int type) {
  cv::Mat m(h, w, type);
  const int channels = m.channels();
  const double top = CV_MAT_DEPTH(type) == CV_16U ? 65535.0 : 255.0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < channels; ++c) {
        const double v = top * ((x * 7 + y * 13 + c * 50) % 97) / 96.0;
        if (CV_MAT_DEPTH(type) == CV_16U)
          m.ptr<uint16_t>(y)[x * channels + c] = static_cast<uint16_t>(v);
        else
          m.ptr<uint8_t>(y)[x * channels + c] = static_cast<uint8_t>(v);
      }
  return m;
}

double maxDifference(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

TEST(ImageIo, LosslessRoundTrips) {
  const std::string dir = test::tempDir("imageio");
  const cv::Mat colour = gradient(37, 23, CV_8UC3);
  for (const char* name : {"/a.png", "/a.ppm", "/a.PNG"}) {
    writeImage(dir + name, colour);
    const cv::Mat back = readImage(dir + name);
    ASSERT_EQ(back.type(), CV_8UC3);
    EXPECT_EQ(maxDifference(back, colour), 0.0) << name;
    EXPECT_EQ(readImageSize(dir + name), cv::Size(37, 23)) << name;
  }
  const cv::Mat deep = gradient(17, 9, CV_16UC1);
  writeImage(dir + "/d.png", deep);
  const cv::Mat back = readImage(dir + "/d.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(back.type(), CV_16UC1);
  EXPECT_EQ(maxDifference(back, deep), 0.0);
  writeImage(dir + "/g.pgm", gradient(5, 4, CV_8UC1));
  EXPECT_EQ(readImageSize(dir + "/g.pgm"), cv::Size(5, 4));
}

TEST(ImageIo, JpegIsCloseAndSizedFromHeader) {
  const std::string dir = test::tempDir("imageio_jpg");
  cv::Mat flat(31, 45, CV_8UC3, cv::Scalar(40, 120, 200));
  writeImage(dir + "/f.jpg", flat);
  // Quality 95 on a flat image: within a few grey levels.
  EXPECT_LE(maxDifference(readImage(dir + "/f.jpg"), flat), 3.0);
  EXPECT_EQ(readImageSize(dir + "/f.jpg"), cv::Size(45, 31));
  writeImage(dir + "/f.jpeg", gradient(640, 480, CV_8UC1));
  EXPECT_EQ(readImageSize(dir + "/f.jpeg"), cv::Size(640, 480));
}

TEST(ImageIo, SizeFromHeaderMatchesDecoding) {
  VDBSCAN_REQUIRE_DATA(jpg, "opencv-chessboard/left01.jpg");
  EXPECT_EQ(readImageSize(jpg), readImage(jpg, cv::IMREAD_UNCHANGED).size());
  VDBSCAN_REQUIRE_DATA(png, "middlebury/dinoSparseRing/dinoSR0001.png");
  EXPECT_EQ(readImageSize(png), cv::Size(640, 480));
}

TEST(ImageIo, PpmHeaderWithComments) {
  const std::string path = test::tempDir("imageio_ppm") + "/c.ppm";
  std::ofstream(path, std::ios::binary) << "P6\n# a comment\n3 # width\n2\n255\n"
                                        << std::string(3 * 2 * 3, '\x7f');
  EXPECT_EQ(readImageSize(path), cv::Size(3, 2));
  EXPECT_EQ(readImage(path).size(), cv::Size(3, 2));
}

TEST(ImageIo, MaskRule) {
  const std::string dir = test::tempDir("imageio_mask");
  // 16-bit grey: 1 (of 65535) is already object.
  cv::Mat grey16 = cv::Mat::zeros(4, 5, CV_16UC1);
  grey16.at<uint16_t>(1, 2) = 1;
  grey16.at<uint16_t>(3, 4) = 65535;
  writeImage(dir + "/g16.png", grey16);
  cv::Mat m = readMask(dir + "/g16.png");
  ASSERT_EQ(m.type(), CV_8UC1);
  EXPECT_EQ(cv::countNonZero(m), 2);
  EXPECT_EQ(m.at<uint8_t>(1, 2), 255);
  EXPECT_EQ(m.at<uint8_t>(3, 4), 255);
  // Colour: any non-zero channel; alpha is ignored (an opaque black pixel is background).
  cv::Mat bgra(3, 3, CV_8UC4, cv::Scalar(0, 0, 0, 255));
  bgra.at<cv::Vec4b>(0, 0) = cv::Vec4b(0, 0, 9, 0);  // red, fully transparent: object
  bgra.at<cv::Vec4b>(2, 1) = cv::Vec4b(0, 1, 0, 255);
  writeImage(dir + "/c.png", bgra);
  m = readMask(dir + "/c.png");
  EXPECT_EQ(cv::countNonZero(m), 2);
  EXPECT_EQ(m.at<uint8_t>(0, 0), 255);
  EXPECT_EQ(m.at<uint8_t>(2, 1), 255);
  double lo, hi;
  cv::minMaxLoc(m, &lo, &hi);
  EXPECT_EQ(lo, 0);
  EXPECT_EQ(hi, 255);
}

TEST(ImageIo, Errors) {
  const std::string dir = test::tempDir("imageio_err");
  try {
    readImage(dir + "/none.png");
    FAIL() << "no exception";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("none.png"), std::string::npos);
  }
  std::ofstream(dir + "/junk.png") << "this is not a PNG";
  try {
    readImage(dir + "/junk.png");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("junk.png: not a decodable image"), std::string::npos);
  }
  EXPECT_THROW(readImageSize(dir + "/junk.png"), InputError);
  EXPECT_THROW(readMask(dir + "/none.png"), IoError);
  EXPECT_THROW(readImage(dir), IoError) << "a folder";
  EXPECT_THROW(writeImage(dir + "/x.gif", gradient(4, 4, CV_8UC3)), InputError);
  EXPECT_THROW(writeImage(dir + "/x.png", cv::Mat()), InputError);
  EXPECT_THROW(writeImage(dir + "/x.jpg", gradient(4, 4, CV_16UC1)), InputError);
  EXPECT_THROW(writeImage(dir + "/x.ppm", gradient(4, 4, CV_8UC1)), InputError);
  EXPECT_THROW(writeImage(dir + "/x.png", cv::Mat(3, 3, CV_32FC1, cv::Scalar(1))), InputError);
}

/// A PNG signature and IHDR chunk declaring `w` x `h` 8-bit RGBA, and nothing else.
std::string pngHeader(unsigned w, unsigned h) {
  std::string s = std::string("\x89PNG\r\n\x1a\n", 8) + std::string("\0\0\0\x0dIHDR", 8);
  for (unsigned v : {w, h})
    for (int b = 3; b >= 0; --b) s += char((v >> (8 * b)) & 0xff);
  s += std::string("\x08\x06\0\0\0", 5);  // bit depth 8, colour type 6 (RGBA)
  return s + std::string(4, '\0');        // CRC (not checked by the size reader)
}

TEST(ImageIo, HeaderSizeIsCheckedAgainstTheMemoryBudget) {
  const std::string dir = test::tempDir("imageio_cap");
  // 100000 x 100000 RGBA is 37.3 GB decoded: the header alone was taken at its word.
  std::ofstream(dir + "/huge.png", std::ios::binary) << pngHeader(100000, 100000);
  {
    ScopedMemoryBudget budget(std::uint64_t(16) << 30);
    const std::string e = test::inputErrorOf([&] { readImageSize(dir + "/huge.png"); });
    EXPECT_NE(e.find("huge.png: a 100000x100000 image would need 37.3 GB"), std::string::npos) << e;
    EXPECT_NE(test::inputErrorOf([&] { readImage(dir + "/huge.png"); }).find("would need 37.3 GB"),
              std::string::npos);
  }
  // Sides beyond the PNG limit of 2^31 - 1 are not PNG (left to OpenCV, which refuses it).
  std::ofstream(dir + "/neg.png", std::ios::binary) << pngHeader(0x80000000u, 4);
  EXPECT_THROW(readImageSize(dir + "/neg.png"), InputError);
  // A real image within the budget reads; the same image over a budget below its decoded size
  // (37 x 23 x 3 bytes as PNG colour type 2 = 2553 bytes) is refused before decoding.
  writeImage(dir + "/ok.png", gradient(37, 23, CV_8UC3));
  {
    ScopedMemoryBudget budget(2553);
    EXPECT_EQ(readImage(dir + "/ok.png").size(), cv::Size(37, 23));
  }
  {
    ScopedMemoryBudget budget(2552);
    EXPECT_NE(test::inputErrorOf([&] { readImage(dir + "/ok.png"); }).find("would need 2.5 KB"),
              std::string::npos);
  }
}

}  // namespace
}  // namespace vdbscan
