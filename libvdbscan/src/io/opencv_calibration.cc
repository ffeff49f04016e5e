#include "vdbscan/io/opencv_calibration.h"

#include <filesystem>
#include <opencv2/core/persistence.hpp>

#include "io_internal.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/laser_io.h"

namespace vdbscan {

using namespace io_internal;

namespace {

cv::Mat toCv(const Eigen::Matrix3d& M) {
  cv::Mat m(3, 3, CV_64F);
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) m.at<double>(a, b) = M(a, b);
  return m;
}

cv::Mat column(const double* values, int n) {
  return cv::Mat(n, 1, CV_64F, const_cast<double*>(values)).clone();
}

// A FileStorage in memory of the format `path` asks for; InputError naming `what` otherwise.
cv::FileStorage openForWriting(const std::string& path, const std::string& what) {
  const CalibrationFileFormat format = calibrationFileFormat(path);
  if (format != CalibrationFileFormat::OpenCvYaml && format != CalibrationFileFormat::OpenCvXml)
    throw InputError(path + ": " + what + " must be an OpenCV .yml/.yaml or .xml file");
  const bool xml = format == CalibrationFileFormat::OpenCvXml;
  return cv::FileStorage(xml ? ".xml" : ".yml",
                         cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                             (xml ? cv::FileStorage::FORMAT_XML : cv::FileStorage::FORMAT_YAML));
}

/// The matrix sizes of a FileStorage text (YAML `rows: N` / `cols: N`, XML `<rows>N</rows>`):
/// each must be a plain integer in 0..10000, the product at most 10^7. OpenCV 4.6 allocates
/// what they say before reading the data (48 GB for a mangled size) and crashes on some that
/// are not numbers (found by the opencv_yaml / opencv_xml fuzz targets).
void checkMatrixSizes(const std::string& path, const std::string& text, bool xml) {
  const auto value = [&](const std::string& key, std::size_t at) {
    std::size_t b = at, e = at;
    if (xml) {
      e = text.find("</" + key + ">", at);
      if (e == std::string::npos) e = at;
    } else {
      e = text.find_first_of("\r\n", at);
      if (e == std::string::npos) e = text.size();
    }
    while (b < e && (text[b] == ' ' || text[b] == '\t')) ++b;
    while (e > b && (text[e - 1] == ' ' || text[e - 1] == '\t')) --e;
    if (b == e || e - b > 5 || text.find_first_not_of("0123456789", b) < e)
      throw InputError(path + ": OpenCV FileStorage matrix " + key + " '" +
                       text.substr(b, std::min<std::size_t>(e - b, 20)) + "' is not a size in 0..10000");
    const long v = std::stol(text.substr(b, e - b));
    if (v > 10000)
      throw InputError(path + ": OpenCV FileStorage matrix " + key + " " + std::to_string(v) +
                       " is above 10000");
    return v;
  };
  long rows = -1;
  for (const std::string key : {"rows", "cols"}) {
    const std::string tag = xml ? "<" + key + ">" : key + ":";
    for (std::size_t at = text.find(tag); at != std::string::npos; at = text.find(tag, at + 1)) {
      const long v = value(key, at + tag.size());
      if (key == "rows") rows = std::max(rows, v);
      if (key == "cols" && rows >= 0 && rows * v > 10000000)
        throw InputError(path + ": OpenCV FileStorage matrix of more than 10^7 elements");
    }
  }
}

cv::FileStorage openForReading(const std::string& path) {
  // OpenCV 4.6's parsers crash on some malformed files (found by the opencv_xml and opencv_yaml
  // fuzz targets): a truncated XML such as "<?xml version=" (SIGSEGV), NUL bytes in the text,
  // matrix sizes that are not numbers or are huge. The text is checked before OpenCV reads it.
  const CalibrationFileFormat format = calibrationFileFormat(path);
  if ((format == CalibrationFileFormat::OpenCvXml || format == CalibrationFileFormat::OpenCvYaml) &&
      std::filesystem::exists(path)) {
    const std::string text = readTextFile(path);
    const bool xml = format == CalibrationFileFormat::OpenCvXml;
    if (text.find('\0') != std::string::npos)
      throw InputError(path + ": not an OpenCV FileStorage text file (it holds NUL bytes)");
    if (xml && (text.find("<opencv_storage>") == std::string::npos ||
                text.find("</opencv_storage>") == std::string::npos))
      throw InputError(path +
                       ": not an OpenCV FileStorage XML file (no <opencv_storage> ... </opencv_storage>)");
    checkMatrixSizes(path, text, xml);
  }
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::READ);
  } catch (const cv::Exception&) {
    throw InputError(path + ": not a readable OpenCV FileStorage file");
  } catch (const std::exception& e) {  // std::length_error from the parser on some corrupt files
    throw InputError(path + ": not a readable OpenCV FileStorage file (" + e.what() + ")");
  }
  if (!fs.isOpened()) throw IoError(path + ": cannot open");
  return fs;
}

/// The first line of an OpenCV exception's text ("OpenCV(4.6.0) file:line: error: ...").
std::string firstLine(const std::string& text) { return text.substr(0, text.find('\n')); }

bool isOpenCvStorage(const std::string& path) {
  const CalibrationFileFormat format = calibrationFileFormat(path);
  return format == CalibrationFileFormat::OpenCvYaml || format == CalibrationFileFormat::OpenCvXml;
}

}  // namespace

CalibrationFileFormat calibrationFileFormat(const std::string& path) {
  const std::string name = lowercase(std::filesystem::path(path).filename().string());
  if (endsWith(name, ".json")) return CalibrationFileFormat::CamerasJson;
  if (endsWith(name, "_par.txt")) return CalibrationFileFormat::MiddleburyPar;
  if (endsWith(name, ".yml") || endsWith(name, ".yaml")) return CalibrationFileFormat::OpenCvYaml;
  if (endsWith(name, ".xml")) return CalibrationFileFormat::OpenCvXml;
  return CalibrationFileFormat::Unknown;
}

cv::Mat cvCameraMatrix(const Camera& camera) {
  cv::Mat K(3, 3, CV_64F);
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) K.at<double>(a, b) = camera.K()(a, b);
  return K;
}

cv::Mat cvDistortion(const Camera& camera) {
  const Distortion& d = camera.distortion();
  return (cv::Mat_<double>(5, 1) << d.k1, d.k2, d.p1, d.p2, d.k3);
}

void writeOpenCvCalibration(const std::string& path, const OpenCvCalibration& c) {
  cv::FileStorage fs = openForWriting(path, "an OpenCV calibration file");
  fs << "image_width" << c.camera.width() << "image_height" << c.camera.height();
  fs << "board_width" << c.board_width << "board_height" << c.board_height << "square_size" << c.square_size;
  fs << "camera_matrix" << cvCameraMatrix(c.camera);
  fs << "distortion_coefficients" << cvDistortion(c.camera);
  fs << "intrinsics_std_deviations" << column(c.intrinsics_sigma.data(), 9);
  fs << "avg_reprojection_error" << c.avg_reprojection_error;
  fs << "residual_std_x" << c.residual_std_x << "residual_std_y" << c.residual_std_y;
  if (!c.extrinsics.empty()) {
    cv::Mat ext(static_cast<int>(c.extrinsics.size()), 6, CV_64F);
    for (std::size_t i = 0; i < c.extrinsics.size(); ++i)
      for (int k = 0; k < 6; ++k) ext.at<double>(static_cast<int>(i), k) = c.extrinsics[i][k];
    fs << "extrinsic_parameters" << ext;
  }
  fs << "camera_names" << c.camera_names;
  writeTextAtomically(path, fs.releaseAndGetString());
}

void writeOpenCvStereoCalibration(const std::string& path, const OpenCvStereoCalibration& c) {
  cv::FileStorage fs = openForWriting(path, "an OpenCV stereo calibration file");
  fs << "image_width" << c.left.width() << "image_height" << c.left.height();
  fs << "board_width" << c.board_width << "board_height" << c.board_height << "square_size" << c.square_size;
  fs << "M1" << cvCameraMatrix(c.left) << "D1" << cvDistortion(c.left);
  fs << "M2" << cvCameraMatrix(c.right) << "D2" << cvDistortion(c.right);
  const Eigen::Vector3d t = c.right_from_left.translation();
  fs << "R" << toCv(c.right_from_left.linear()) << "T" << (cv::Mat_<double>(3, 1) << t.x(), t.y(), t.z());
  fs << "E" << toCv(c.E) << "F" << toCv(c.F);
  fs << "rms" << c.rms << "pairs" << c.pairs;
  fs << "M1_D1_std_deviations" << column(c.left_sigma.data(), 9);
  fs << "M2_D2_std_deviations" << column(c.right_sigma.data(), 9);
  fs << "rvec_T_std_deviations" << column(c.right_from_left_sigma.data(), 6);
  writeTextAtomically(path, fs.releaseAndGetString());
}

Camera readOpenCvIntrinsics(const std::string& path) {
  cv::FileStorage fs = openForReading(path);
  cv::Mat K, dist;
  int width = 0, height = 0;
  try {
    fs["camera_matrix"] >> K;
    fs["distortion_coefficients"] >> dist;
    fs["image_width"] >> width;
    fs["image_height"] >> height;
  } catch (const cv::Exception& e) {
    // OpenCV asserts on nodes of the wrong kind (a scalar where a map is read, ...).
    throw InputError(path + ": malformed OpenCV FileStorage content: " + firstLine(e.what()));
  } catch (const std::exception& e) {
    throw InputError(path + ": malformed OpenCV FileStorage content: " + e.what());
  }
  if (K.rows != 3 || K.cols != 3 || K.channels() != 1)
    throw InputError(path + ": missing or malformed camera_matrix (3x3)");
  if (!dist.empty() && dist.channels() != 1)
    throw InputError(path + ": malformed distortion_coefficients (one channel)");
  if (width <= 0 || height <= 0) throw InputError(path + ": missing image_width / image_height");
  K.convertTo(K, CV_64F);
  Eigen::Matrix3d Ke;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) Ke(a, b) = K.at<double>(a, b);
  Distortion d;
  if (!dist.empty()) {
    dist.convertTo(dist, CV_64F);
    const int n = static_cast<int>(dist.total());
    if (n < 4) throw InputError(path + ": distortion_coefficients needs at least 4 values");
    const double* v = dist.ptr<double>();
    d.k1 = v[0];
    d.k2 = v[1];
    d.p1 = v[2];
    d.p2 = v[3];
    d.k3 = n > 4 ? v[4] : 0.0;
  }
  return Camera(Ke, Eigen::Isometry3d::Identity(), width, height, d);
}

Camera readIntrinsics(const std::string& path, cv::Size image_size, bool one_based) {
  if (!std::filesystem::exists(path)) throw IoError(path + ": no such file");
  if (calibrationFileFormat(path) == CalibrationFileFormat::CamerasJson) {
    const CameraSet set = readCamerasJson(path);
    if (set.empty()) throw InputError(path + ": camera set is empty");
    const Camera& c = set.front();
    return Camera(c.K(), Eigen::Isometry3d::Identity(), c.width(), c.height(), c.distortion());
  }
  if (isOpenCvStorage(path)) return readOpenCvIntrinsics(path);
  if (lowerExtension(path) == ".txt") {
    if (image_size.width <= 0 || image_size.height <= 0)
      throw InputError(
          path + ": Caltech-toolbox intrinsics hold no image size; give it (a .json or OpenCV file has it)");
    return readBouguetIntrinsics(path, image_size.width, image_size.height, one_based);
  }
  throw InputError(path +
                   ": intrinsics must be a .json camera set, an OpenCV .yml/.yaml/.xml file or "
                   "Caltech-toolbox text (.txt)");
}

std::vector<std::pair<std::string, std::string>> readStereoImageList(const std::string& path) {
  if (!std::filesystem::exists(path)) throw IoError(path + ": no such file");
  if (!isOpenCvStorage(path))
    throw InputError(path + ": an image-pair list must be an OpenCV FileStorage .xml, .yml or .yaml file");
  cv::FileStorage fs = openForReading(path);
  std::vector<std::string> names;
  try {
    const cv::FileNode list = fs["imagelist"];
    if (list.empty() || !list.isSeq()) throw InputError(path + ": no 'imagelist' sequence of image names");
    for (const auto& node : list) {
      if (!node.isString()) throw InputError(path + ": 'imagelist' holds something that is not a file name");
      names.push_back(node.string());
    }
  } catch (const InputError&) {
    throw;
  } catch (const cv::Exception& e) {
    throw InputError(path + ": malformed OpenCV FileStorage content: " + firstLine(e.what()));
  } catch (const std::exception& e) {
    throw InputError(path + ": malformed OpenCV FileStorage content: " + e.what());
  }
  if (names.empty() || names.size() % 2 != 0)
    throw InputError(path + ": 'imagelist' has " + std::to_string(names.size()) +
                     " names; it must list left, right, left, right, ...");
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  auto resolve = [&](const std::string& n) {
    const std::filesystem::path p(n);
    return (p.is_absolute() ? p : dir / p).string();
  };
  std::vector<std::pair<std::string, std::string>> pairs;
  for (std::size_t i = 0; i < names.size(); i += 2)
    pairs.emplace_back(resolve(names[i]), resolve(names[i + 1]));
  return pairs;
}

}  // namespace vdbscan
