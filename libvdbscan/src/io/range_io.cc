#include "vdbscan/io/range_io.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <sstream>
#include <unordered_map>

#include "io_internal.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/mesh_io.h"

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
  if (io_internal::lowerExtension(path) == ".exr") return readExrDepth(path, w, h);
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
      else if (io_internal::endsWith(name, ".depth.pfm") || io_internal::endsWith(name, ".depth.exr"))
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

void readPlyClouds(const std::string& folder, CloudFrame frame, RangeSequence* seq) {
  for (const fs::path& p : io_internal::listFiles(folder)) {
    const std::string name = p.filename().string();
    if (name.rfind("cloud-", 0) != 0 || io_internal::lowerExtension(name) != ".ply") continue;
    const std::string stem = name.substr(0, name.size() - 4);
    const std::string pose = (fs::path(folder) / (stem + ".pose.txt")).string();
    const Eigen::Isometry3d world_from_sensor = readPoseMatrix(pose);
    Mesh cloud = readMesh(p.string());
    if (frame == CloudFrame::World) {
      const Eigen::Isometry3d sensor_from_world = world_from_sensor.inverse();
      for (Eigen::Vector3d& v : cloud.vertices) v = sensor_from_world * v;
    }
    seq->scans.push_back(depthImageFromCloud(cloud.vertices, world_from_sensor, p.string()));
    seq->files.push_back(p.string());
    seq->files.push_back(pose);
  }
  if (seq->scans.empty()) throw InputError(folder + ": no cloud-NNNNNN.ply point cloud");
}

/// The fan geometry of a stripe or line folder: "columns first_angle_deg angle_step_deg pitch".
FanGeometry readFanGeometry(const std::string& path, int* columns) {
  const std::vector<double> v = readNumbers(path);
  if (v.size() != 4)
    throw InputError(path + ": expected 4 numbers (columns, first angle and angle step in degrees, " +
                     "pitch or thickness in world units), got " + std::to_string(v.size()));
  if (!(v[0] >= 1) || v[0] != std::floor(v[0]) || v[0] > 1e6)
    throw InputError(path + ": the column count must be a positive integer, got " + std::to_string(v[0]));
  *columns = static_cast<int>(v[0]);
  FanGeometry g;
  g.angle0 = v[1] * M_PI / 180;
  g.angle_step = v[2] * M_PI / 180;
  g.pitch = v[3];
  if (!(g.angle_step > 0)) throw InputError(path + ": the angle step must be > 0 degrees");
  if (!(g.pitch > 0)) throw InputError(path + ": the pitch (stripe spacing / profile thickness) must be > 0");
  return g;
}

/// One sensor_from_world per line of a line scan's poses file: 12 numbers, the 3x4 [R | t] of
/// profile-to-world row by row.
std::vector<Eigen::Isometry3d> readProfilePoses(const std::string& path, int rows) {
  if (!fs::exists(path)) throw InputError(path + ": missing profile poses file");
  std::vector<Eigen::Isometry3d> out;
  for (const auto& line : tokenizeLines(readTextFile(path))) {
    if (line.tokens.size() != 12)
      throw InputError(
          path, line.number,
          "expected 12 numbers (a 3x4 profile-to-world [R | t]), got " + std::to_string(line.tokens.size()));
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    for (int k = 0; k < 12; ++k) {
      double x;
      if (!parseFiniteDouble(line.tokens[static_cast<std::size_t>(k)], &x))
        throw InputError(path, line.number,
                         "'" + line.tokens[static_cast<std::size_t>(k)] + "' is not a finite number");
      m(k / 4, k % 4) = x;
    }
    out.push_back(rigidFromMatrix(m, path + ":" + std::to_string(line.number)).inverse());
  }
  if (static_cast<int>(out.size()) != rows)
    throw InputError(path + ": " + std::to_string(out.size()) + " profile poses for the " +
                     std::to_string(rows) + " profiles (rows) of the range image");
  return out;
}

/// "stripe" or "line" folders: PREFIX-scanner.txt, PREFIX-NNNNNN.range.pfm with
/// PREFIX-NNNNNN.pose.txt (stripe) or PREFIX-NNNNNN.poses.txt (line).
void readFanScans(const std::string& folder, RangeModel model, RangeSequence* seq) {
  const std::string prefix = model == RangeModel::Stripe ? "stripe" : "line";
  const std::string gpath = (fs::path(folder) / (prefix + "-scanner.txt")).string();
  int columns = 0;
  const FanGeometry geometry = readFanGeometry(gpath, &columns);
  seq->files.push_back(gpath);
  const std::string suffix = ".range.pfm";
  for (const fs::path& p : io_internal::listFiles(folder)) {
    const std::string name = p.filename().string();
    if (name.rfind(prefix + "-", 0) != 0 || name.size() <= suffix.size() ||
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0)
      continue;
    const std::string stem = name.substr(0, name.size() - suffix.size());
    int w = 0, h = 0;
    DepthImage img;
    img.depth = readPfmDepth(p.string(), &w, &h);
    if (w != columns)
      throw InputError(p.string() + ": " + std::to_string(w) + " columns, but " + gpath + " says " +
                       std::to_string(columns));
    img.model = model;
    img.fan = geometry;
    img.name = p.string();
    Eigen::Isometry3d sensor_from_world;
    std::string pose;
    if (model == RangeModel::Stripe) {
      pose = (fs::path(folder) / (stem + ".pose.txt")).string();
      sensor_from_world = readPoseMatrix(pose).inverse();
    } else {
      pose = (fs::path(folder) / (stem + ".poses.txt")).string();
      img.fan.profiles = readProfilePoses(pose, h);
      sensor_from_world = img.fan.profiles.front();
    }
    img.camera = Camera(Eigen::Matrix3d::Identity(), sensor_from_world, w, h);
    img.camera.setName(name);
    img.validate();
    seq->scans.push_back(std::move(img));
    seq->files.push_back(p.string());
    seq->files.push_back(pose);
  }
  if (seq->scans.empty()) throw InputError(folder + ": no " + prefix + "-NNNNNN.range.pfm scan");
}

bool hasPlyClouds(const std::string& folder) {
  for (const fs::path& p : io_internal::listFiles(folder)) {
    const std::string name = p.filename().string();
    if (name.rfind("cloud-", 0) == 0 && io_internal::lowerExtension(name) == ".ply") return true;
  }
  return false;
}

}  // namespace

DepthImage depthImageFromCloud(const std::vector<Eigen::Vector3d>& points,
                               const Eigen::Isometry3d& world_from_sensor, const std::string& name) {
  if (points.empty()) throw InputError(name + ": the point cloud is empty");
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < points.size(); ++k) {
    const Eigen::Vector3d& p = points[k];
    if (!p.allFinite()) throw InputError(name + ": point " + std::to_string(k) + " is not finite");
    const double n = p.norm();
    if (!(n > 0)) throw InputError(name + ": point " + std::to_string(k) + " lies at the sensor origin");
    mean += p / n;
  }
  const double mean_norm = mean.norm();
  // The camera frame: z along the mean direction, x and y completing a right-handed frame.
  const Eigen::Vector3d z = mean_norm > 0 ? Eigen::Vector3d(mean / mean_norm) : Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d helper = std::abs(z.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d y = z.cross(helper).normalized();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix3d sensor_from_cam;
  sensor_from_cam.col(0) = x;
  sensor_from_cam.col(1) = y;
  sensor_from_cam.col(2) = z;
  const double min_cos = std::cos(70.0 * M_PI / 180.0);
  std::vector<Eigen::Vector3d> q(points.size());  // (u, v, camera z)
  double u0 = 1e300, u1 = -1e300, v0 = 1e300, v1 = -1e300;
  for (std::size_t k = 0; k < points.size(); ++k) {
    const Eigen::Vector3d c = sensor_from_cam.transpose() * points[k];
    if (!(c.z() >= min_cos * c.norm())) {
      throw InputError(name + ": point " + std::to_string(k) +
                       " lies more than 70 degrees from the cloud's mean direction; one pinhole image "
                       "cannot hold the cloud (split the scan)");
    }
    q[k] = Eigen::Vector3d(c.x() / c.z(), c.y() / c.z(), c.z());
    u0 = std::min(u0, q[k].x());
    u1 = std::max(u1, q[k].x());
    v0 = std::min(v0, q[k].y());
    v1 = std::max(v1, q[k].y());
  }
  // Median nearest-neighbour spacing in the tangent plane, from a hash of cells of the mean
  // spacing sqrt(area / n) (at least the true spacing, so a neighbour is within 3 x 3 cells).
  const double extent = std::max({u1 - u0, v1 - v0, 1e-9});
  const double cell =
      std::max(std::sqrt(std::max((u1 - u0) * (v1 - v0), 1e-18) / points.size()), extent / 65536);
  std::unordered_map<std::int64_t, std::vector<std::uint32_t>> cells;
  auto key = [&](long a, long b) {
    // Unsigned shift: a neighbour cell's index can be -1 (a left shift of a negative is UB).
    return static_cast<std::int64_t>((static_cast<std::uint64_t>(a) << 32) ^
                                     (static_cast<std::uint64_t>(b) & 0xffffffffu));
  };
  auto cellOf = [&](double u, double u_lo) { return static_cast<long>(std::floor((u - u_lo) / cell)); };
  for (std::size_t k = 0; k < q.size(); ++k)
    cells[key(cellOf(q[k].x(), u0), cellOf(q[k].y(), v0))].push_back(static_cast<std::uint32_t>(k));
  std::vector<double> nn;
  const std::size_t stride = std::max<std::size_t>(1, q.size() / 4096);
  for (std::size_t k = 0; k < q.size(); k += stride) {
    const long a = cellOf(q[k].x(), u0), b = cellOf(q[k].y(), v0);
    double best = std::numeric_limits<double>::infinity();
    for (long da = -1; da <= 1; ++da) {
      for (long db = -1; db <= 1; ++db) {
        const auto it = cells.find(key(a + da, b + db));
        if (it == cells.end()) continue;
        for (const std::uint32_t m : it->second) {
          const double d = std::hypot(q[m].x() - q[k].x(), q[m].y() - q[k].y());
          if (d > 0 && d < best) best = d;
        }
      }
    }
    if (std::isfinite(best)) nn.push_back(best);
  }
  double pixel = extent;  // a lone point (or only duplicates): one pixel
  if (!nn.empty()) {
    std::nth_element(nn.begin(), nn.begin() + nn.size() / 2, nn.end());
    pixel = 1.25 * nn[nn.size() / 2];
  }
  pixel = std::max(pixel, extent / 4095);
  const int w = static_cast<int>(std::floor((u1 - u0) / pixel + 0.5)) + 1;
  const int h = static_cast<int>(std::floor((v1 - v0) / pixel + 0.5)) + 1;
  Eigen::Matrix3d K;
  K << 1 / pixel, 0, -u0 / pixel, 0, 1 / pixel, -v0 / pixel, 0, 0, 1;
  std::vector<float> depth(static_cast<std::size_t>(w) * h, 0.0f);
  for (const Eigen::Vector3d& c : q) {
    const int i = std::clamp(static_cast<int>(std::floor((c.x() - u0) / pixel + 0.5)), 0, w - 1);
    const int j = std::clamp(static_cast<int>(std::floor((c.y() - v0) / pixel + 0.5)), 0, h - 1);
    float& d = depth[static_cast<std::size_t>(j) * w + i];
    const float z = static_cast<float>(c.z());
    if (d == 0 || z < d) d = z;
  }
  Eigen::Isometry3d cam_to_sensor = Eigen::Isometry3d::Identity();
  cam_to_sensor.linear() = sensor_from_cam;
  return makeImage(name, std::move(depth), w, h, K, Distortion{}, world_from_sensor * cam_to_sensor);
}

std::vector<Eigen::Vector3d> cloudFromDepthImage(const DepthImage& image) {
  image.validate();
  std::vector<Eigen::Vector3d> out;
  out.reserve(image.returns());
  for (int j = 0; j < image.height(); ++j) {
    for (int i = 0; i < image.width(); ++i) {
      const float d = image.at(i, j);
      if (d > 0) out.push_back(d * image.camera.pixelToCameraDirection(Eigen::Vector2d(i, j)));
    }
  }
  return out;
}

std::vector<std::string> writePlyCloudScene(const std::string& folder, const std::vector<DepthImage>& scans) {
  if (scans.empty()) throw InputError(folder + ": no scans to write");
  makeDirectories(folder);
  std::vector<std::string> files;
  for (std::size_t k = 0; k < scans.size(); ++k) {
    std::ostringstream stem;
    stem << "cloud-" << std::setw(6) << std::setfill('0') << k;
    const std::string cpath = (fs::path(folder) / (stem.str() + ".ply")).string();
    const std::string ppath = (fs::path(folder) / (stem.str() + ".pose.txt")).string();
    Mesh cloud;
    cloud.vertices = cloudFromDepthImage(scans[k]);
    if (cloud.vertices.empty()) throw InputError(scans[k].name + ": no return to write as a point cloud");
    writeMesh(cpath, cloud);
    std::ostringstream pose;
    pose << std::setprecision(17);
    const Eigen::Matrix4d m = scans[k].camera.worldFromCam().matrix();
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) pose << (c ? " " : "") << m(r, c);
      pose << "\n";
    }
    writeTextAtomically(ppath, pose.str());
    files.push_back(cpath);
    files.push_back(ppath);
  }
  return files;
}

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

namespace {

/// OpenCV 4 decodes and encodes OpenEXR only when OPENCV_IO_ENABLE_OPENEXR is set (read when
/// an EXR is first met); set it for this process unless the environment already decides.
void enableOpenExr() { setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0); }

}  // namespace

std::vector<float> readExrDepth(const std::string& path, int* width, int* height) {
  enableOpenExr();
  if (!fs::exists(path)) throw IoError(path + ": cannot open");
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw InputError(path + ": OpenCV cannot read this OpenEXR file (" + e.what() + ")");
  }
  if (m.empty()) throw InputError(path + ": not a readable OpenEXR image");
  if (m.channels() != 1 || (m.depth() != CV_32F && m.depth() != CV_16F))
    throw InputError(path + ": expected a single-channel float OpenEXR depth image, got " +
                     std::to_string(m.channels()) + " channel(s) of depth code " + std::to_string(m.depth()));
  if (m.depth() != CV_32F) m.convertTo(m, CV_32F);
  *width = m.cols;
  *height = m.rows;
  std::vector<float> out(static_cast<std::size_t>(m.cols) * m.rows);
  for (int j = 0; j < m.rows; ++j) {
    const float* row = m.ptr<float>(j);
    for (int i = 0; i < m.cols; ++i) {
      const float v = row[i];
      out[static_cast<std::size_t>(j) * m.cols + i] = std::isinf(v) && v > 0 ? 0.0f : v;
    }
  }
  return out;
}

void writeExrDepth(const std::string& path, const std::vector<float>& depth, int width, int height) {
  if (width <= 0 || height <= 0 || depth.size() != static_cast<std::size_t>(width) * height)
    throw InputError(path + ": the depth array does not match " + std::to_string(width) + "x" +
                     std::to_string(height));
  enableOpenExr();
  const cv::Mat m(height, width, CV_32FC1, const_cast<float*>(depth.data()));
  std::vector<uchar> bytes;
  bool ok = false;
  try {
    ok = cv::imencode(".exr", m, bytes, {cv::IMWRITE_EXR_TYPE, cv::IMWRITE_EXR_TYPE_FLOAT});
  } catch (const cv::Exception& e) {
    throw IoError(path + ": OpenCV cannot write OpenEXR (" + e.what() + ")");
  }
  if (!ok) throw IoError(path + ": OpenCV cannot write OpenEXR");
  writeTextAtomically(path, std::string(bytes.begin(), bytes.end()));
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
  } else if (fs::exists(fs::path(folder) / "stripe-scanner.txt")) {
    seq.layout = "stripe";
    readFanScans(folder, RangeModel::Stripe, &seq);
  } else if (fs::exists(fs::path(folder) / "line-scanner.txt")) {
    seq.layout = "line";
    readFanScans(folder, RangeModel::Line, &seq);
  } else if (hasPlyClouds(folder)) {
    seq.layout = "ply";
    readPlyClouds(folder, options.cloud_frame, &seq);
  } else {
    throw InputError(
        folder +
        ": not a range-scan folder (a 3DMatch scene has camera-intrinsics.txt and seq-NN/frame-NNNNNN."
        "depth.png with .pose.txt; a TUM sequence has depth/ and groundtruth.txt; a point-cloud folder "
        "has cloud-NNNNNN.ply with cloud-NNNNNN.pose.txt; a stripe or line scan folder has "
        "stripe-scanner.txt or line-scanner.txt)");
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

namespace vdbscan {

std::vector<std::string> writeFanScene(const std::string& folder, const std::vector<DepthImage>& scans) {
  if (scans.empty()) throw InputError(folder + ": no scans to write");
  const DepthImage& s0 = scans[0];
  if (s0.model == RangeModel::Pinhole)
    throw InputError(s0.name +
                     ": a depth camera's scans are written in the 3DMatch layout (write3DMatchScene)");
  for (const auto& s : scans) {
    s.validate();
    if (s.model != s0.model || s.width() != s0.width() || s.fan.angle0 != s0.fan.angle0 ||
        s.fan.angle_step != s0.fan.angle_step || s.fan.pitch != s0.fan.pitch)
      throw InputError(s.name +
                       ": a scan folder has one scanner; this scan's model or fan differs from the first's");
  }
  const std::string prefix = s0.model == RangeModel::Stripe ? "stripe" : "line";
  makeDirectories(folder);
  std::vector<std::string> files;
  std::ostringstream g;
  g << std::setprecision(17) << "# columns, first angle (deg), angle step (deg), "
    << (s0.model == RangeModel::Stripe ? "stripe pitch" : "profile thickness") << " (world units)\n"
    << s0.width() << " " << s0.fan.angle0 * 180 / M_PI << " " << s0.fan.angle_step * 180 / M_PI << " "
    << s0.fan.pitch << "\n";
  const std::string gpath = (fs::path(folder) / (prefix + "-scanner.txt")).string();
  writeTextAtomically(gpath, g.str());
  files.push_back(gpath);
  for (std::size_t k = 0; k < scans.size(); ++k) {
    std::ostringstream stem;
    stem << prefix << "-" << std::setw(6) << std::setfill('0') << k;
    const std::string rpath = (fs::path(folder) / (stem.str() + ".range.pfm")).string();
    writePfmDepth(rpath, scans[k].depth, scans[k].width(), scans[k].height());
    std::ostringstream pose;
    pose << std::setprecision(17);
    std::string ppath;
    if (s0.model == RangeModel::Stripe) {
      ppath = (fs::path(folder) / (stem.str() + ".pose.txt")).string();
      const Eigen::Matrix4d m = scans[k].camera.worldFromCam().matrix();
      for (int r = 0; r < 4; ++r) {
        for (int c = 0; c < 4; ++c) pose << (c ? " " : "") << m(r, c);
        pose << "\n";
      }
    } else {
      ppath = (fs::path(folder) / (stem.str() + ".poses.txt")).string();
      pose << "# per profile (row of the range image): profile-to-world [R | t], 3x4 row by row\n";
      for (const Eigen::Isometry3d& sensor_from_world : scans[k].fan.profiles) {
        const Eigen::Matrix4d m = sensor_from_world.inverse().matrix();
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 4; ++c) pose << (r || c ? " " : "") << m(r, c);
        pose << "\n";
      }
    }
    writeTextAtomically(ppath, pose.str());
    files.push_back(rpath);
    files.push_back(ppath);
  }
  return files;
}

}  // namespace vdbscan
