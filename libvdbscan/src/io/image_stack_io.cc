// PNG / TIFF slice stacks through OpenCV, one slice decoded at a time (multi-page TIFF: one
// page at a time), 8/16-bit greyscale kept at full depth (IMREAD_ANYDEPTH).
#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>

#include "io_internal.h"
#include "vdbscan/core/error.h"
#include "volume_internal.h"

namespace fs = std::filesystem;

namespace vdbscan::io_internal {
namespace {

constexpr int kFlags = cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE;

SampleType typeOf(const cv::Mat& m, const std::string& file) {
  switch (m.depth()) {
    case CV_8U:
      return SampleType::UInt8;
    case CV_8S:
      return SampleType::Int8;
    case CV_16U:
      return SampleType::UInt16;
    case CV_16S:
      return SampleType::Int16;
    case CV_32S:
      return SampleType::Int32;
    case CV_32F:
      return SampleType::Float32;
    case CV_64F:
      return SampleType::Float64;
    default:
      throw InputError(file + ": unsupported image depth");
  }
}

/// One slice as float, x fastest.
void toFloat(const cv::Mat& m, std::vector<float>* out) {
  cv::Mat f;
  m.convertTo(f, CV_32F);
  out->resize(std::size_t(f.rows) * std::size_t(f.cols));
  for (int r = 0; r < f.rows; ++r) {
    const float* row = f.ptr<float>(r);
    std::copy(row, row + f.cols, out->data() + std::size_t(r) * f.cols);
  }
}

/// PNG / TIFF slices, one decoded per readSlice().
class ImageStackSlices final : public VolumeSliceReader {
 public:
  ImageStackSlices(const std::string& path, const VolumeReadOptions& options);
  void readSlice(int k, float* out) override;

 private:
  cv::Mat load(const std::pair<std::string, int>& s) const;
  std::vector<std::pair<std::string, int>> slices_;  // (file, page or -1)
  cv::Mat first_;
  SampleType type_ = SampleType::UInt8;
  std::vector<float> values_;
  int next_ = 0;
};

cv::Mat ImageStackSlices::load(const std::pair<std::string, int>& s) const {
  cv::Mat m;
  checkImageBudget(s.first);
  try {
    if (s.second < 0) {
      m = cv::imread(s.first, kFlags);
    } else {
      std::vector<cv::Mat> one;
      if (cv::imreadmulti(s.first, one, s.second, 1, kFlags) && !one.empty()) m = one.front();
    }
  } catch (const cv::Exception& e) {
    throw InputError(s.first + ": cannot decode image: " + e.what());
  }
  if (m.empty()) {
    throw InputError(s.first + (s.second >= 0 ? " page " + std::to_string(s.second) : std::string()) +
                     ": cannot decode image (truncated or not an image?)");
  }
  return m;
}

}  // namespace

ImageStackSlices::ImageStackSlices(const std::string& path, const VolumeReadOptions& options) {
  std::vector<std::pair<std::string, int>>& slices = slices_;
  for (int a = 0; a < 3; ++a) {
    if (!(options.raw.spacing[a] > 0) || !std::isfinite(options.raw.spacing[a])) {
      throw InputError("image stack spacing must be positive and finite");
    }
  }
  // The slices: (file, page) pairs.
  if (fs::is_directory(path)) {
    std::vector<std::string> images;
    for (const fs::path& f : listFiles(path)) {
      if (isImageExtension(f.extension().string(), ImageKind::Slice)) images.push_back(f.string());
    }
    if (images.empty())
      throw InputError(path + ": folder holds no " + imageExtensionList(ImageKind::Slice) + " image");
    // Numeric order when the images are numbered like slice files; else alphabetical.
    std::vector<std::string> numbered;
    {
      std::string prefix = fs::path(images.front()).stem().string();
      while (!prefix.empty() && std::isdigit(static_cast<unsigned char>(prefix.back()))) prefix.pop_back();
      std::vector<std::pair<long, std::string>> byNumber;
      for (const auto& f : images) {
        const std::string stem = fs::path(f).stem().string();
        if (stem.size() <= prefix.size() || stem.compare(0, prefix.size(), prefix) != 0) break;
        const std::string digits = stem.substr(prefix.size());
        if (digits.size() > 9 || !std::all_of(digits.begin(), digits.end(), [](char c) {
              return std::isdigit(static_cast<unsigned char>(c));
            }))
          break;
        byNumber.emplace_back(std::stol(digits), f);
      }
      if (byNumber.size() == images.size()) {
        std::sort(byNumber.begin(), byNumber.end());
        for (std::size_t i = 1; i < byNumber.size(); ++i) {
          if (byNumber[i].first == byNumber[i - 1].first) {
            throw InputError(byNumber[i].second + ": slice number also used by " + byNumber[i - 1].second);
          }
        }
        for (auto& p : byNumber) numbered.push_back(p.second);
      }
    }
    for (const auto& f : numbered.empty() ? images : numbered) slices.emplace_back(f, -1);
  } else {
    if (!fs::exists(path)) throw IoError(path + ": no such file");
    std::size_t pages = 1;
    if (lowerExtension(path) != ".png") {
      try {
        pages = cv::imcount(path, kFlags);
      } catch (const cv::Exception& e) {
        throw InputError(path + ": cannot read as TIFF: " + e.what());
      }
      if (pages == 0) throw InputError(path + ": TIFF without pages");
    }
    for (std::size_t p = 0; p < pages; ++p) slices.emplace_back(path, pages > 1 ? int(p) : -1);
  }

  first_ = load(slices.front());
  const openvdb::Coord dims(first_.cols, first_.rows, int(slices.size()));
  type_ = typeOf(first_, slices.front().first);
  std::set<std::string> files;
  for (const auto& sl : slices) files.insert(sl.first);
  const openvdb::Vec3d& sp = options.raw.spacing;
  info_.format = "image stack";
  info_.sample_type = toString(type_);
  info_.dims = dims;
  info_.spacing = sp;
  info_.origin = options.raw.origin;
  info_.files = files.size();
  info_.background = options.background ? *options.background : typeFloor(type_);
  axes_ = {openvdb::Vec3d(sp[0], 0, 0), openvdb::Vec3d(0, sp[1], 0), openvdb::Vec3d(0, 0, sp[2])};
  origin_ = options.raw.origin;
}

void ImageStackSlices::readSlice(int k, float* out) {
  const openvdb::Coord& dims = info_.dims;
  if (k < next_ || k >= dims.z())
    throw Error("image stack reader: slice " + std::to_string(k) + " out of order");
  const auto& sl = slices_[std::size_t(k)];
  cv::Mat m = k == 0 ? first_ : load(sl);
  if (k == 0) first_ = cv::Mat();  // decoded once; not kept
  const std::string where =
      sl.first + (sl.second >= 0 ? " page " + std::to_string(sl.second) : std::string());
  if (m.cols != dims.x() || m.rows != dims.y()) {
    std::ostringstream os;
    os << where << ": slice of " << m.cols << "x" << m.rows << " pixels in a stack of " << dims.x() << "x"
       << dims.y() << " (" << slices_.front().first << ")";
    throw InputError(os.str());
  }
  if (typeOf(m, where) != type_) {
    throw InputError(where + ": sample type " + toString(typeOf(m, where)) + " in a stack of " +
                     toString(type_));
  }
  toFloat(m, &values_);
  std::copy(values_.begin(), values_.end(), out);
  bytes_read_ += std::uint64_t(m.total() * m.elemSize());
  next_ = k + 1;
}

std::unique_ptr<VolumeSliceReader> openImageStackSlices(const std::string& path,
                                                        const VolumeReadOptions& options) {
  return std::make_unique<ImageStackSlices>(path, options);
}

openvdb::FloatGrid::Ptr readImageStack(const std::string& path, const VolumeReadOptions& options,
                                       VolumeSummary* summary, Progress* progress) {
  ImageStackSlices reader(path, options);
  return readAllSlices(reader, options.grid_name, summary, progress);
}

}  // namespace vdbscan::io_internal
