// Segmentation: a synthetic image with a known disc must come out with the disc's area within
// a stated tolerance for every method; the dino recipe masks are the exactness test's masks.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "support/dino_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/turntable/segmentation.h"

namespace vdbscan {
namespace {

constexpr int kW = 320, kH = 240, kR = 60;
const double kDiscArea = M_PI * kR * kR;  // 11,310 px

/// A disc of colour `fg` on a backdrop `bg`, with mild deterministic noise (+-6 grey levels)
/// so the methods see something like a photograph.
cv::Mat discImage(const cv::Scalar& fg, const cv::Scalar& bg) {
  cv::Mat img(kH, kW, CV_8UC3, bg);
  cv::circle(img, cv::Point(kW / 2, kH / 2), kR, fg, -1, cv::LINE_8);
  cv::Mat noise(kH, kW, CV_8UC3);
  cv::RNG rng(7);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 13);
  cv::Mat out;
  cv::add(img, noise, out);
  cv::subtract(out, cv::Scalar(6, 6, 6), out);
  return out;
}

double area(const cv::Mat& m) { return cv::countNonZero(m); }

SegmentOptions noMorphology(SegmentMethod m) {
  SegmentOptions o;
  o.method = m;
  o.dilate_px = 0;
  o.erode_px = 0;
  return o;
}

// Tolerance: 1.5 % of the disc's area (a one-pixel rim is 3.3 %), except where stated.
constexpr double kTol = 0.015;

TEST(Segmentation, ThresholdRecipeOnDarkBackdrop) {
  const cv::Mat img = discImage(cv::Scalar(150, 160, 170), cv::Scalar(15, 15, 15));
  EXPECT_NEAR(area(segmentImage(img, noMorphology(SegmentMethod::Threshold))), kDiscArea, kTol * kDiscArea);
  // The recipe's dilate 10 / erode 7 grows a disc's radius by 3 px: area pi (r + 3)^2.
  const double grown = M_PI * (kR + 3) * (kR + 3);
  EXPECT_NEAR(area(segmentImage(img)), grown, kTol * grown);
}

TEST(Segmentation, ThresholdIsStrictlyAboveRecipeLevel) {
  // 0.19 on a 0..1 scale: 48 stays background, 49 is object.
  cv::Mat img(10, 10, CV_8UC3, cv::Scalar(0, 48, 0));
  img(cv::Rect(0, 0, 5, 10)).setTo(cv::Scalar(49, 0, 0));
  EXPECT_EQ(area(segmentImage(img, noMorphology(SegmentMethod::Threshold))), 50);
}

TEST(Segmentation, OtsuFindsTheDisc) {
  const cv::Mat img = discImage(cv::Scalar(200, 200, 200), cv::Scalar(60, 60, 60));
  double t = 0;
  EXPECT_NEAR(area(segmentImage(img, noMorphology(SegmentMethod::Otsu), &t)), kDiscArea, kTol * kDiscArea);
  EXPECT_GE(t, 66 / 255.0);  // any level between the two classes separates them
  EXPECT_LT(t, 194 / 255.0);
}

TEST(Segmentation, EdgesFloodFillTheDisc) {
  const cv::Mat img = discImage(cv::Scalar(190, 180, 170), cv::Scalar(70, 80, 90));
  SegmentOptions o = noMorphology(SegmentMethod::Edges);
  // The edge band's outer pixel is eroded back; the noise leaves a ragged rim: 2 % tolerance.
  EXPECT_NEAR(area(segmentImage(img, o)), kDiscArea, 0.02 * kDiscArea);
}

TEST(Segmentation, BackgroundPlateDifference) {
  const cv::Mat plate = discImage(cv::Scalar(100, 120, 140), cv::Scalar(100, 120, 140));
  const cv::Mat img = discImage(cv::Scalar(30, 200, 90), cv::Scalar(100, 120, 140));
  SegmentOptions o = noMorphology(SegmentMethod::Background);
  o.background = plate;
  EXPECT_NEAR(area(segmentImage(img, o)), kDiscArea, kTol * kDiscArea);
  o.background = cv::Mat(10, 10, CV_8UC3);
  EXPECT_THROW(segmentImage(img, o), InputError);
}

TEST(Segmentation, ColorKeyBlueAndBlackBackdrops) {
  SegmentOptions o = noMorphology(SegmentMethod::ColorKey);
  o.estimate_key = false;  // the keys as given
  o.key_bgr = {255, 0, 0};
  const cv::Mat blue = discImage(cv::Scalar(40, 160, 220), cv::Scalar(250, 10, 10));
  EXPECT_NEAR(area(segmentImage(blue, o)), kDiscArea, kTol * kDiscArea);
  o.key_bgr = {0, 0, 0};
  o.key_distance = 0.2;
  const cv::Mat black = discImage(cv::Scalar(120, 120, 120), cv::Scalar(8, 8, 8));
  EXPECT_NEAR(area(segmentImage(black, o)), kDiscArea, kTol * kDiscArea);
}

// Without a key, the backdrop colour is the dominant colour of the border, also when the
// object covers a third of the border; the estimated key segments the disc as the true one does.
TEST(Segmentation, BackdropColourFromTheBorder) {
  cv::Mat img = discImage(cv::Scalar(40, 160, 220), cv::Scalar(230, 60, 20));
  const std::array<int, 3> key = borderColor(img);
  // The backdrop is 230, 60, 20 with noise in [-6, 6].
  EXPECT_NEAR(key[0], 230, 6);
  EXPECT_NEAR(key[1], 60, 6);
  EXPECT_NEAR(key[2], 20, 6);
  cv::Mat partly = img.clone();
  partly(cv::Rect(0, 0, kW / 3, kH)).setTo(cv::Scalar(40, 160, 220));  // the object on the left third
  const std::array<int, 3> key2 = borderColor(partly);
  EXPECT_NEAR(key2[0], 230, 6);
  EXPECT_NEAR(key2[1], 60, 6);
  EXPECT_NEAR(key2[2], 20, 6);
  SegmentOptions o = noMorphology(SegmentMethod::ColorKey);
  ASSERT_TRUE(o.estimate_key);  // the default
  EXPECT_NEAR(area(segmentImage(img, o)), kDiscArea, kTol * kDiscArea);
  SegmentSummary s;
  segmentImages({img}, o, &s);
  EXPECT_TRUE(s.key_estimated);
  ASSERT_EQ(s.border_bgr.size(), 1u);
  EXPECT_EQ(s.border_bgr[0], key);
  EXPECT_EQ(s.toJson()["border_rgb"][0][0], key[2]);
  EXPECT_TRUE(s.implausible.empty());
  EXPECT_TRUE(checkSegmentation(s, o).empty());
  EXPECT_EQ(borderColor(cv::Mat(8, 8, CV_8UC1, cv::Scalar(77))), (std::array<int, 3>{77, 77, 77}));
  EXPECT_THROW(borderColor(cv::Mat()), InputError);
}

// Implausible foreground (the recipe on a bright backdrop takes everything; a key far from
// everything too): the views are named; a majority of them is an error, a minority a warning.
TEST(Segmentation, ImplausibleForegroundIsNamed) {
  const cv::Mat bright = discImage(cv::Scalar(40, 160, 220), cv::Scalar(230, 60, 20));
  const cv::Mat dark = discImage(cv::Scalar(150, 160, 170), cv::Scalar(15, 15, 15));
  SegmentOptions o = noMorphology(SegmentMethod::Threshold);
  SegmentSummary s;
  segmentImages({bright, bright, dark}, o, &s);
  EXPECT_EQ(s.implausible, (std::vector<int>{0, 1}));
  const std::string msg = test::inputErrorOf([&] { checkSegmentation(s, o, {"a", "b", "c"}); });
  EXPECT_NE(msg.find("implausible foreground in 2 of 3 images"), std::string::npos) << msg;
  EXPECT_NE(msg.find("a (100 %), b (100 %)"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not dark"), std::string::npos) << msg;
  segmentImages({bright, dark, dark}, o, &s);
  const auto warnings = checkSegmentation(s, o, {"a", "b", "c"});
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("1 of 3 images"), std::string::npos) << warnings[0];
  SegmentOptions bad;
  bad.max_foreground = 0.001;
  EXPECT_NE(test::inputErrorOf([&] { bad.validate(); }).find("plausible foreground"), std::string::npos);
}

TEST(Segmentation, BadInputsAndSummary) {
  EXPECT_THROW(segmentImage(cv::Mat()), InputError);
  EXPECT_THROW(segmentImage(cv::Mat(4, 4, CV_16UC1, cv::Scalar(0))), InputError);
  SegmentOptions bad;
  bad.threshold = 1.5;
  EXPECT_THROW(segmentImage(cv::Mat(4, 4, CV_8UC1, cv::Scalar(0)), bad), InputError);
  EXPECT_NE(test::inputErrorOf([&] { bad.validate(); }).find("threshold"), std::string::npos);
  EXPECT_NO_THROW(SegmentOptions{}.validate());
  EXPECT_THROW(parseEnum<SegmentMethod>("magic"), InputError);
  EXPECT_EQ(parseEnum<SegmentMethod>("otsu"), SegmentMethod::Otsu);
  EXPECT_EQ(toString(SegmentMethod::ColorKey), "colorkey");
  const cv::Mat img = discImage(cv::Scalar(150, 160, 170), cv::Scalar(15, 15, 15));
  SegmentSummary s;
  SegmentOptions serial = noMorphology(SegmentMethod::Threshold);
  serial.parallelism = Parallelism{1};
  segmentImages({img, img}, serial, &s);
  ASSERT_EQ(s.foreground_fraction.size(), 2u);
  EXPECT_NEAR(s.foreground_fraction[0], kDiscArea / (kW * kH), kTol * kDiscArea / (kW * kH));
  EXPECT_EQ(s.toJson()["foreground_fraction"].size(), 2u);
  EXPECT_EQ(s.briefReport().rfind("2 images, foreground ", 0), 0u) << s.briefReport();
}

TEST(Segmentation, DinoRecipeMatchesTheExactnessMasks) {
  VDBSCAN_REQUIRE_DATA(folder, "middlebury/dinoSparseRing");
  const test::Dino& dino = test::loadDino(folder);
  // The exactness masks by the recipe's own steps, written out independently.
  for (std::size_t v = 0; v < dino.images.size(); ++v) {
    std::vector<cv::Mat> ch;
    cv::split(dino.images[v], ch);
    cv::Mat mx = cv::max(cv::max(ch[0], ch[1]), ch[2]);
    cv::Mat m = mx >= 49, d, e;
    cv::dilate(m, d, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(21, 21)));
    cv::erode(d, e, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(15, 15)));
    EXPECT_EQ(cv::countNonZero(e != dino.masks[v]), 0) << dino.names[v];
    EXPECT_GT(foregroundFraction(dino.masks[v]), 0.2);
    EXPECT_LT(foregroundFraction(dino.masks[v]), 0.6);
  }
}

}  // namespace
}  // namespace vdbscan
