// Image files: reading colour images and silhouette masks, writing images atomically.
//
// Errors (core/error.h): IoError when the file is missing or unreadable, InputError when it
// exists but is not a decodable image (or cannot be encoded in the requested format); both
// messages name the file.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "vdbscan/geometry/mesh_render.h"

namespace vdbscan {

/// Reads an image with OpenCV's decoders (PNG, JPEG, PPM/PGM, BMP, TIFF...). `flags` are
/// cv::imread flags; the default gives 8-bit BGR (CV_8UC3). Never returns an empty Mat.
cv::Mat readImage(const std::string& path, int flags = cv::IMREAD_COLOR);

/// Reads a silhouette mask as CV_8UC1 with exactly two values: 255 (object) where the pixel is
/// non-zero in any colour channel, 0 (background) elsewhere. Accepts 8- or 16-bit (and float)
/// grey, grey+alpha, colour or colour+alpha images; an alpha channel is ignored, so a
/// transparent-black pixel is background and an opaque-black one too.
cv::Mat readMask(const std::string& path);

/// Width and height in pixels, read from the file header for PNG, JPEG and PPM/PGM/PBM
/// (no decoding) and by decoding for any other format. Same errors as readImage().
cv::Size readImageSize(const std::string& path);

/// The photographs directly in `folder` (.png .jpg .jpeg .ppm .pgm .pnm, any case), sorted by
/// file name. IoError when `folder` is not a folder; InputError when it holds no photograph.
std::vector<std::string> listImageFiles(const std::string& folder);

/// Writes `image` atomically (temporary file, then rename); the format follows the extension
/// (case-insensitive): .png (8/16-bit, 1/3/4 channels), .jpg/.jpeg (8-bit, 1/3 channels,
/// quality 95), .ppm (8/16-bit, 3 channels), .pgm (8/16-bit, 1 channel). InputError for an
/// empty image, another extension, or a depth/channel count the format cannot hold;
/// IoError when the file cannot be written.
void writeImage(const std::string& path, const cv::Mat& image);

/// `image` as 8-bit grey (CV_8UC1) for the detectors: a grey image as it is (not copied), BGR
/// and BGRA converted. InputError "<who>: empty image" or "<who>: expected an 8-bit image".
cv::Mat greyImage8(const cv::Mat& image, const std::string& who);

/// `image` as OpenCV holds colour: CV_8UC3 in BGR order (a copy).
cv::Mat toBgrMat(const RgbImage& image);

}  // namespace vdbscan
