#include "vdbscan/io/image_io.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "io_internal.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/memory.h"

namespace vdbscan {

namespace fs = std::filesystem;
using io_internal::lowerExtension;

namespace {

// IoError unless `path` is a readable regular file; cv::imread alone cannot tell a missing
// file from a corrupt one.
void requireReadableFile(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw IoError(path + ": no such file");
  if (fs::is_directory(path, ec)) throw IoError(path + ": is a folder, not an image file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path + ": cannot open for reading");
}

[[noreturn]] void throwNotDecodable(const std::string& path) {
  throw InputError(path + ": not a decodable image (expected PNG, JPEG, PPM, ...)");
}

unsigned be16(const unsigned char* p) { return (unsigned(p[0]) << 8) | p[1]; }
unsigned be32(const unsigned char* p) {
  return (unsigned(p[0]) << 24) | (unsigned(p[1]) << 16) | (unsigned(p[2]) << 8) | p[3];
}

// PNG: signature, then the IHDR chunk: width, height, bit depth, colour type. `pixel_bytes`
// (optional): what one decoded pixel takes (channels x bytes per sample).
bool pngSize(std::istream& in, cv::Size* size, unsigned* pixel_bytes = nullptr) {
  unsigned char h[26];
  in.read(reinterpret_cast<char*>(h), 26);
  if (in.gcount() < 24) return false;
  static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (!std::equal(sig, sig + 8, h) || std::string(reinterpret_cast<char*>(h + 12), 4) != "IHDR") return false;
  // The PNG specification bounds both sides by 2^31 - 1: larger values are not PNG.
  const unsigned w = be32(h + 16), hgt = be32(h + 20);
  if (w == 0 || hgt == 0 || w > 0x7fffffffu || hgt > 0x7fffffffu) return false;
  *size = cv::Size(static_cast<int>(w), static_cast<int>(hgt));
  if (pixel_bytes) {
    const unsigned depth = in.gcount() == 26 && h[24] == 16 ? 2 : 1;
    const unsigned type = in.gcount() == 26 ? h[25] : 6;
    const unsigned channels = type == 0 ? 1 : type == 4 ? 2 : type == 6 ? 4 : 3;  // grey, grey+alpha, RGBA
    *pixel_bytes = depth * channels;
  }
  return true;
}

// JPEG: walk the marker segments to the first start-of-frame (SOF0..SOF15 except DHT 0xC4,
// JPG 0xC8 and DAC 0xCC), which holds height then width.
bool jpegSize(std::istream& in, cv::Size* size) {
  unsigned char b[2];
  in.read(reinterpret_cast<char*>(b), 2);
  if (in.gcount() != 2 || b[0] != 0xFF || b[1] != 0xD8) return false;
  for (;;) {
    int c = in.get();
    if (c == EOF) return false;
    if (c != 0xFF) return false;
    int marker;
    do {
      marker = in.get();
    } while (marker == 0xFF);
    if (marker == EOF) return false;
    if (marker == 0xD8 || marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;
    if (marker == 0xD9 || marker == 0xDA) return false;  // no frame header before the scan
    unsigned char len[2];
    in.read(reinterpret_cast<char*>(len), 2);
    if (in.gcount() != 2) return false;
    const unsigned length = be16(len);
    if (length < 2) return false;
    if (marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
      unsigned char f[5];
      in.read(reinterpret_cast<char*>(f), 5);
      if (in.gcount() != 5) return false;
      *size = cv::Size(static_cast<int>(be16(f + 3)), static_cast<int>(be16(f + 1)));
      return size->width > 0 && size->height > 0;
    }
    in.seekg(length - 2, std::ios::cur);
    if (!in) return false;
  }
}

// Netpbm: "P1".."P6", then width and height as decimal tokens, '#' comments to end of line.
bool pnmSize(std::istream& in, cv::Size* size) {
  char p[2];
  in.read(p, 2);
  if (in.gcount() != 2 || p[0] != 'P' || p[1] < '1' || p[1] > '6') return false;
  long values[2];
  for (long& v : values) {
    int c = in.get();
    for (;;) {
      if (c == '#') {
        while (c != EOF && c != '\n') c = in.get();
      } else if (c == ' ' || c == '\t' || c == '\r' || c == '\n') {
        c = in.get();
      } else {
        break;
      }
    }
    if (c == EOF || !std::isdigit(c)) return false;
    v = 0;
    while (c != EOF && std::isdigit(c)) {
      v = v * 10 + (c - '0');
      if (v > (1L << 30)) return false;
      c = in.get();
    }
  }
  *size = cv::Size(static_cast<int>(values[0]), static_cast<int>(values[1]));
  return size->width > 0 && size->height > 0;
}

}  // namespace

namespace io_internal {

void checkImageBudget(const std::string& path) {
  const std::string ext = lowerExtension(path);
  std::ifstream in(path, std::ios::binary);
  cv::Size size;
  unsigned pixel_bytes = 4;  // up to 4 channels of 8 bits; 16-bit grey or RGB as 2 or 6 below
  bool known = false;
  if (ext == ".png") {
    known = pngSize(in, &size, &pixel_bytes);
  } else if (ext == ".jpg" || ext == ".jpeg") {
    known = jpegSize(in, &size);
    pixel_bytes = 3;
  } else if (ext == ".ppm" || ext == ".pgm" || ext == ".pbm" || ext == ".pnm") {
    known = pnmSize(in, &size);
    pixel_bytes = 6;
  }
  if (!known) return;  // OpenCV's decoder and its own pixel limit decide
  const std::uint64_t bytes = checkedProduct(
      {std::uint64_t(size.width), std::uint64_t(size.height), std::uint64_t(pixel_bytes)}, path);
  checkAllocation(bytes,
                  path + ": a " + std::to_string(size.width) + "x" + std::to_string(size.height) + " image",
                  "the header's size is implausible, or raise --max-memory");
}

}  // namespace io_internal

cv::Mat readImage(const std::string& path, int flags) {
  requireReadableFile(path);
  io_internal::checkImageBudget(path);
  cv::Mat image;
  try {
    image = cv::imread(path, flags);
  } catch (const cv::Exception&) {
    throwNotDecodable(path);
  }
  if (image.empty()) throwNotDecodable(path);
  return image;
}

cv::Mat readMask(const std::string& path) {
  const cv::Mat raw = readImage(path, cv::IMREAD_UNCHANGED);
  std::vector<cv::Mat> channels;
  cv::split(raw, channels);
  // Grey+alpha and colour+alpha: drop the alpha plane.
  if (channels.size() == 2 || channels.size() == 4) channels.pop_back();
  cv::Mat mask = cv::Mat::zeros(raw.size(), CV_8UC1);
  for (const cv::Mat& c : channels) {
    cv::Mat nonzero;
    cv::compare(c, cv::Scalar(0), nonzero, cv::CMP_GT);
    mask |= nonzero;
  }
  return mask;
}

cv::Size readImageSize(const std::string& path) {
  requireReadableFile(path);
  const std::string ext = lowerExtension(path);
  std::ifstream in(path, std::ios::binary);
  cv::Size size;
  bool ok = false;
  if (ext == ".png") {
    ok = pngSize(in, &size);
  } else if (ext == ".jpg" || ext == ".jpeg") {
    ok = jpegSize(in, &size);
  } else if (ext == ".ppm" || ext == ".pgm" || ext == ".pbm" || ext == ".pnm") {
    ok = pnmSize(in, &size);
  }
  if (ok) {
    io_internal::checkImageBudget(path);  // the caller will read or allocate an image this size
    return size;
  }
  // Unknown format or a header this parser does not follow: let OpenCV decide.
  return readImage(path, cv::IMREAD_UNCHANGED).size();
}

std::vector<std::string> listImageFiles(const std::string& folder) {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) throw IoError(folder + ": not a folder");
  std::vector<std::string> out;
  for (const fs::path& f : io_internal::listFiles(folder)) {
    if (io_internal::isImageExtension(f.extension().string(), io_internal::ImageKind::Photo))
      out.push_back(f.string());
  }
  if (out.empty()) {
    throw InputError(folder + ": no image (" +
                     io_internal::imageExtensionList(io_internal::ImageKind::Photo) + ") in the folder");
  }
  return out;
}

void writeImage(const std::string& path, const cv::Mat& image) {
  if (image.empty()) throw InputError(path + ": cannot write an empty image");
  const std::string ext = lowerExtension(path);
  const int depth = image.depth();
  const int channels = image.channels();
  std::vector<int> params;
  bool fits = false;
  if (ext == ".png") {
    fits = (depth == CV_8U || depth == CV_16U) && (channels == 1 || channels == 3 || channels == 4);
  } else if (ext == ".jpg" || ext == ".jpeg") {
    fits = depth == CV_8U && (channels == 1 || channels == 3);
    params = {cv::IMWRITE_JPEG_QUALITY, 95};
  } else if (ext == ".ppm") {
    fits = (depth == CV_8U || depth == CV_16U) && channels == 3;
  } else if (ext == ".pgm") {
    fits = (depth == CV_8U || depth == CV_16U) && channels == 1;
  } else {
    throw InputError(path + ": unsupported image extension '" + ext +
                     "' (use .png, .jpg, .jpeg, .ppm or .pgm)");
  }
  if (!fits) {
    throw InputError(path + ": a " + ext + " file cannot hold an image of type " +
                     cv::typeToString(image.type()));
  }
  std::vector<uchar> bytes;
  bool encoded = false;
  try {
    encoded = cv::imencode(ext, image, bytes, params);
  } catch (const cv::Exception& e) {
    throw InputError(path + ": cannot encode image: " + e.what());
  }
  if (!encoded) throw InputError(path + ": cannot encode image as " + ext);
  writeTextAtomically(path, std::string(bytes.begin(), bytes.end()));
}

cv::Mat greyImage8(const cv::Mat& image, const std::string& who) {
  if (image.empty()) throw InputError(who + ": empty image");
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else if (image.channels() == 4)
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  else
    grey = image;
  if (grey.depth() != CV_8U || grey.channels() != 1) throw InputError(who + ": expected an 8-bit image");
  return grey;
}

cv::Mat toBgrMat(const RgbImage& image) {
  cv::Mat bgr(image.height, image.width, CV_8UC3);
  for (int y = 0; y < image.height; ++y) {
    auto* row = bgr.ptr<cv::Vec3b>(y);
    for (int x = 0; x < image.width; ++x) {
      const Color& c = image.at(x, y);
      row[x] = cv::Vec3b(c[2], c[1], c[0]);
    }
  }
  return bgr;
}

}  // namespace vdbscan
