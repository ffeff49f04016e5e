#include "photo_internal.h"

#include <opencv2/imgproc.hpp>
#include <random>

namespace vdbscan::photo_internal {

cv::Mat photograph(cv::Mat& image, double blur_sigma_px, double noise_sigma, std::uint32_t seed) {
  if (blur_sigma_px > 0) cv::GaussianBlur(image, image, cv::Size(0, 0), blur_sigma_px);
  if (noise_sigma > 0) {
    std::mt19937 rng(seed);
    std::normal_distribution<float> noise(0.0f, static_cast<float>(noise_sigma));
    for (int y = 0; y < image.rows; ++y) {
      float* row = image.ptr<float>(y);
      for (int x = 0; x < image.cols; ++x) row[x] += noise(rng);
    }
  }
  cv::Mat grey;
  image.convertTo(grey, CV_8UC1);  // rounds and saturates to 0..255
  return grey;
}

}  // namespace vdbscan::photo_internal
