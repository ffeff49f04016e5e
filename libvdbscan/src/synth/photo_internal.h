// Private helper of the synth renderers of calibration targets (chessboard.cc, mark_rig.cc):
// the one sensor model of their simulated photographs.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>

namespace vdbscan::photo_internal {

/// The photograph of an ideal (supersampled) grey-level image, CV_32FC1 in 0..255, modified in
/// place: Gaussian blur of `blur_sigma_px` (optics; 0 = none), then additive Gaussian noise of
/// `noise_sigma` grey levels drawn row by row from std::mt19937(seed) (0 = none), then rounded
/// and saturated to 8 bits (CV_8UC1).
cv::Mat photograph(cv::Mat& image, double blur_sigma_px, double noise_sigma, std::uint32_t seed);

}  // namespace vdbscan::photo_internal
