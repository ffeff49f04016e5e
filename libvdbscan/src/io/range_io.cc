#include "vdbscan/io/range_io.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <sstream>

#include "io_internal.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/image_io.h"

namespace vdbscan {

namespace fs = std::filesystem;
using io_internal::parseFiniteDouble;
using io_internal::tokenizeLines;

namespace {

/// Every number of a text file, in order; InputError naming the file and line for another token.
std::vector<double> readNumbers(const std::string& path) {
  std::vector<double> out;
  for (const auto& line : tokenizeLines(readTextFile(path))) {
    for (const auto& t : line.tokens) {
      double v;
      if (!parseFiniteDouble(t, &v))
        throw InputError(path, line.number, "'" + t + "' is not a finite number");
      out.push_back(v);
    }
  }
  return out;
}

Eigen::Matrix3d readIntrinsics(const std::string& path) {
  const std::vector<double> v = readNumbers(path);
  if (v.size() != 9)
    throw InputError(path + ": expected a 3x3 intrinsic matrix (9 numbers), got " + std::to_string(v.size()));
  Eigen::Matrix3d K;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K(r, c) = v[3 * r + c];
  if (K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0 || K(2, 2) != 1 || !(K(0, 0) > 0) || !(K(1, 1) > 0))
    throw InputError(path + ": not an intrinsic matrix [fx s cx; 0 fy cy; 0 0 1] with fx, fy > 0");
  return K;
}

Distortion readDistortion(const std::string& path) {
  const std::vector<double> v = readNumbers(path);
  if (v.size() != 5)
    throw InputError(path + ": expected k1 k2 p1 p2 k3 (5 numbers), got " + std::to_string(v.size()));
  return Distortion{v[0], v[1], v[2], v[3], v[4]};
}

Eigen::Isometry3d readPoseMatrix(const std::string& path) {
  if (!fs::exists(path)) throw InputError(path + ": missing pose file");
  const std::vector<double> v = readNumbers(path);
  if (v.size() != 16)
    throw InputError(path + ": expected a 4x4 pose matrix (16 numbers), got " + std::to_string(v.size()));
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = v[4 * r + c];
  return rigidFromMatrix(m, path);
}

DepthImage makeImage(const std::string& path, std::vector<float> depth, int w, int h,
                     const Eigen::Matrix3d& K, const Distortion& dist,
                     const Eigen::Isometry3d& world_from_cam) {
  DepthImage img;
  img.camera = Camera(K, world_from_cam.inverse(), w, h, dist);
  img.camera.setName(fs::path(path).filename().string());
  img.depth = std::move(depth);
  img.name = path;
  img.validate();
  return img;
}

std::vector<float> readDepthFile(const std::string& path, double scale, int* w, int* h) {
  if (io_internal::lowerExtension(path) == ".pfm") return readPfmDepth(path, w, h);
  return readDepthPng(path, scale, w, h);
}

void checkSize(const std::string& path, int w, int h, int w0, int h0) {
  if (w != w0 || h != h0) {
    throw InputError(path + ": " + std::to_string(w) + "x" + std::to_string(h) +
                     " pixels, but the first frame is " + std::to_string(w0) + "x" + std::to_string(h0));
  }
}

void read3DMatch(const std::string& folder, const RangeReadOptions& o, RangeSequence* seq) {
  const std::string kpath = (fs::path(folder) / "camera-intrinsics.txt").string();
  const Eigen::Matrix3d K = readIntrinsics(kpath);
  seq->files.push_back(kpath);
  Distortion dist;
  const std::string dpath = (fs::path(folder) / "camera-distortion.txt").string();
  if (fs::exists(dpath)) {
    dist = readDistortion(dpath);
    seq->files.push_back(dpath);
  }
  const double scale = o.depth_scale > 0 ? o.depth_scale : 1000.0;
  std::vector<fs::path> dirs;
  for (const auto& e : fs::directory_iterator(folder)) {
    if (e.is_directory() && e.path().filename().string().rfind("seq-", 0) == 0) dirs.push_back(e.path());
  }
  std::sort(dirs.begin(), dirs.end());
  if (dirs.empty()) dirs.push_back(folder);
  int w0 = -1, h0 = -1;
  for (const auto& dir : dirs) {
    for (const fs::path& p : io_internal::listFiles(dir.string())) {
      const std::string name = p.filename().string();
      std::string stem;
      if (io_internal::endsWith(name, ".depth.png"))
        stem = name.substr(0, name.size() - 10);
      else if (io_internal::endsWith(name, ".depth.pfm"))
        stem = name.substr(0, name.size() - 10);
      else
        continue;
      const std::string pose = (dir / (stem + ".pose.txt")).string();
      int w, h;
      std::vector<float> depth = readDepthFile(p.string(), scale, &w, &h);
      if (w0 < 0) {
        w0 = w;
        h0 = h;
      }
      checkSize(p.string(), w, h, w0, h0);
      seq->scans.push_back(makeImage(p.string(), std::move(depth), w, h, K, dist, readPoseMatrix(pose)));
      seq->files.push_back(p.string());
      seq->files.push_back(pose);
    }
  }
  if (seq->scans.empty())
    throw InputError(folder + ": no frame-NNNNNN.depth.png in the scene or its seq-NN folders");
}

void readTum(const std::string& folder, const RangeReadOptions& o, RangeSequence* seq) {
  Eigen::Matrix3d K;
  K << 525.0, 0, 319.5, 0, 525.0, 239.5, 0, 0, 1;
  const std::string kpath = (fs::path(folder) / "camera-intrinsics.txt").string();
  if (fs::exists(kpath)) {
    K = readIntrinsics(kpath);
    seq->files.push_back(kpath);
  }
  const std::string gpath = (fs::path(folder) / "groundtruth.txt").string();
  std::map<double, Eigen::Isometry3d> poses;
  for (const auto& line : tokenizeLines(readTextFile(gpath))) {
    if (line.tokens.size() != 8)
      throw InputError(gpath, line.number, "expected 'timestamp tx ty tz qx qy qz qw' (8 numbers)");
    double v[8];
    for (int k = 0; k < 8; ++k) {
      if (!parseFiniteDouble(line.tokens[k], &v[k]))
        throw InputError(gpath, line.number, "'" + line.tokens[k] + "' is not a finite number");
    }
    Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    if (std::abs(q.norm() - 1.0) > 1e-2)
      throw InputError(gpath, line.number,
                       "the quaternion is not a rotation (norm " + std::to_string(q.norm()) + ")");
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = q.normalized().toRotationMatrix();
    T.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
    poses[v[0]] = T;
  }
  seq->files.push_back(gpath);
  if (poses.empty()) throw InputError(gpath + ": no pose");
  const double scale = o.depth_scale > 0 ? o.depth_scale : 5000.0;
  int w0 = -1, h0 = -1;
  for (const fs::path& p : io_internal::listFiles((fs::path(folder) / "depth").string())) {
    if (io_internal::lowerExtension(p.string()) != ".png") continue;
    double t;
    if (!parseFiniteDouble(p.stem().string(), &t))
      throw InputError(p.string() +
                       ": a TUM depth frame is named by its timestamp (e.g. 1305031102.160407.png)");
    auto it = poses.lower_bound(t);
    double best = std::numeric_limits<double>::infinity();
    const Eigen::Isometry3d* pose = nullptr;
    if (it != poses.end() && it->first - t < best) {
      best = it->first - t;
      pose = &it->second;
    }
    if (it != poses.begin() && t - std::prev(it)->first < best) {
      best = t - std::prev(it)->first;
      pose = &std::prev(it)->second;
    }
    if (!pose || best > o.max_time_difference) {
      ++seq->skipped_without_pose;
      continue;
    }
    int w, h;
    std::vector<float> depth = readDepthPng(p.string(), scale, &w, &h);
    if (w0 < 0) {
      w0 = w;
      h0 = h;
    }
    checkSize(p.string(), w, h, w0, h0);
    seq->scans.push_back(makeImage(p.string(), std::move(depth), w, h, K, Distortion{}, *pose));
    seq->files.push_back(p.string());
  }
  if (seq->scans.empty())
    throw InputError(folder + ": no depth/*.png frame with a pose within " +
                     std::to_string(o.max_time_difference) + " s in groundtruth.txt");
}

}  // namespace

std::vector<float> readDepthPng(const std::string& path, double scale, int* width, int* height) {
  if (!(scale > 0)) throw InputError(path + ": the depth scale must be > 0");
  const cv::Mat m = readImage(path, cv::IMREAD_UNCHANGED);
  if (m.type() != CV_16UC1)
    throw InputError(path + ": expected a 16-bit single-channel depth PNG, got " +
                     std::to_string(m.channels()) + " channel(s) of depth code " + std::to_string(m.depth()));
  *width = m.cols;
  *height = m.rows;
  std::vector<float> out(static_cast<std::size_t>(m.cols) * m.rows);
  for (int j = 0; j < m.rows; ++j) {
    const std::uint16_t* row = m.ptr<std::uint16_t>(j);
    for (int i = 0; i < m.cols; ++i)
      out[static_cast<std::size_t>(j) * m.cols + i] = static_cast<float>(row[i] / scale);
  }
  return out;
}

void writeDepthPng(const std::string& path, const std::vector<float>& depth, int width, int height,
                   double scale) {
  if (!(scale > 0)) throw InputError(path + ": the depth scale must be > 0");
  if (width <= 0 || height <= 0 || depth.size() != static_cast<std::size_t>(width) * height)
    throw InputError(path + ": the depth array does not match " + std::to_string(width) + "x" +
                     std::to_string(height));
  cv::Mat m(height, width, CV_16UC1);
  for (int j = 0; j < height; ++j) {
    for (int i = 0; i < width; ++i) {
      const double v = std::round(depth[static_cast<std::size_t>(j) * width + i] * scale);
      if (!(v >= 0 && v <= 65535))
        throw InputError(path + ": depth " + std::to_string(depth[static_cast<std::size_t>(j) * width + i]) +
                         " does not fit in 16 bits at scale " + std::to_string(scale));
      m.at<std::uint16_t>(j, i) = static_cast<std::uint16_t>(v);
    }
  }
  writeImage(path, m);
}

std::vector<float> readPfmDepth(const std::string& path, int* width, int* height) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path + ": cannot open");
  std::string magic;
  double scale = 0;
  int w = 0, h = 0;
  in >> magic >> w >> h >> scale;
  if (magic != "Pf")
    throw InputError(path + ": not a single-channel PFM (magic '" + magic + "', expected 'Pf')");
  if (!in || w <= 0 || h <= 0 || w > 65536 || h > 65536 || scale == 0 || !std::isfinite(scale))
    throw InputError(path + ": bad PFM header");
  in.get();  // the single white-space byte before the data
  std::vector<float> raw(static_cast<std::size_t>(w) * h);
  in.read(reinterpret_cast<char*>(raw.data()), static_cast<std::streamsize>(raw.size() * sizeof(float)));
  if (in.gcount() != static_cast<std::streamsize>(raw.size() * sizeof(float)))
    throw InputError(path + ": PFM data shorter than " + std::to_string(w) + "x" + std::to_string(h) +
                     " floats");
  const std::uint16_t probe = 1;
  const bool host_little = *reinterpret_cast<const unsigned char*>(&probe) == 1;
  const bool file_little = scale < 0;
  std::vector<float> out(raw.size());
  for (int j = 0; j < h; ++j) {
    for (int i = 0; i < w; ++i) {
      float v = raw[static_cast<std::size_t>(h - 1 - j) * w + i];
      if (host_little != file_little) {
        unsigned char b[4];
        std::memcpy(b, &v, 4);
        std::swap(b[0], b[3]);
        std::swap(b[1], b[2]);
        std::memcpy(&v, b, 4);
      }
      if (std::isinf(v) && v > 0) v = 0.0f;
      out[static_cast<std::size_t>(j) * w + i] = v;
    }
  }
  *width = w;
  *height = h;
  return out;
}

void writePfmDepth(const std::string& path, const std::vector<float>& depth, int width, int height) {
  if (width <= 0 || height <= 0 || depth.size() != static_cast<std::size_t>(width) * height)
    throw InputError(path + ": the depth array does not match " + std::to_string(width) + "x" +
                     std::to_string(height));
  std::string body = "Pf\n" + std::to_string(width) + " " + std::to_string(height) + "\n-1\n";
  for (int j = height - 1; j >= 0; --j) {
    for (int i = 0; i < width; ++i)
      io_internal::appendLittleEndian(body, depth[static_cast<std::size_t>(j) * width + i]);
  }
  writeTextAtomically(path, body);
}

void RangeReadOptions::validate() const {
  if (!(depth_scale >= 0) || !std::isfinite(depth_scale))
    throw InputError("range scans: depth scale must be >= 0 (0 = the layout's), got " +
                     std::to_string(depth_scale));
  if (!(max_time_difference > 0))
    throw InputError("range scans: max time difference must be > 0 s, got " +
                     std::to_string(max_time_difference));
}

RangeSequence readRangeScans(const std::string& folder, const RangeReadOptions& options) {
  options.validate();
  if (!fs::is_directory(folder)) throw IoError(folder + ": not a folder");
  RangeSequence seq;
  if (fs::exists(fs::path(folder) / "camera-intrinsics.txt") &&
      !fs::exists(fs::path(folder) / "groundtruth.txt")) {
    seq.layout = "3dmatch";
    read3DMatch(folder, options, &seq);
  } else if (fs::exists(fs::path(folder) / "groundtruth.txt") &&
             fs::is_directory(fs::path(folder) / "depth")) {
    seq.layout = "tum";
    readTum(folder, options, &seq);
  } else {
    throw InputError(
        folder +
        ": not a range-scan folder (a 3DMatch scene has camera-intrinsics.txt and seq-NN/frame-NNNNNN."
        "depth.png with .pose.txt; a TUM sequence has depth/ and groundtruth.txt)");
  }
  return seq;
}

std::vector<std::string> write3DMatchScene(const std::string& folder, const std::vector<DepthImage>& scans,
                                           double depth_scale) {
  if (scans.empty()) throw InputError(folder + ": no scans to write");
  const Camera& c0 = scans[0].camera;
  for (const auto& s : scans) {
    s.validate();
    const Distortion &a = s.camera.distortion(), &b = c0.distortion();
    if (s.camera.K() != c0.K() || s.width() != c0.width() || s.height() != c0.height() || a.k1 != b.k1 ||
        a.k2 != b.k2 || a.p1 != b.p1 || a.p2 != b.p2 || a.k3 != b.k3)
      throw InputError(s.name +
                       ": a 3DMatch scene has one camera; this scan's intrinsics differ from the first's");
  }
  const fs::path seq = fs::path(folder) / "seq-01";
  makeDirectories(seq.string());
  std::vector<std::string> files;
  auto matrixText = [](const Eigen::MatrixXd& m) {
    std::ostringstream ss;
    ss << std::setprecision(17);
    for (int r = 0; r < m.rows(); ++r) {
      for (int c = 0; c < m.cols(); ++c) ss << (c ? " " : "") << m(r, c);
      ss << "\n";
    }
    return ss.str();
  };
  const std::string kpath = (fs::path(folder) / "camera-intrinsics.txt").string();
  writeTextAtomically(kpath, matrixText(c0.K()));
  files.push_back(kpath);
  if (!c0.distortion().isZero()) {
    const Distortion& d = c0.distortion();
    Eigen::MatrixXd m(1, 5);
    m << d.k1, d.k2, d.p1, d.p2, d.k3;
    const std::string dpath = (fs::path(folder) / "camera-distortion.txt").string();
    writeTextAtomically(dpath, matrixText(m));
    files.push_back(dpath);
  }
  for (std::size_t k = 0; k < scans.size(); ++k) {
    std::ostringstream stem;
    stem << "frame-" << std::setw(6) << std::setfill('0') << k;
    const std::string dpath = (seq / (stem.str() + ".depth.png")).string();
    const std::string ppath = (seq / (stem.str() + ".pose.txt")).string();
    writeDepthPng(dpath, scans[k].depth, scans[k].width(), scans[k].height(), depth_scale);
    writeTextAtomically(ppath, matrixText(scans[k].camera.worldFromCam().matrix()));
    files.push_back(dpath);
    files.push_back(ppath);
  }
  return files;
}

}  // namespace vdbscan
