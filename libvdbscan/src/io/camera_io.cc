#include "vdbscan/io/camera_io.h"

#include <Eigen/SVD>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>
#include <vector>

#include "io_internal.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"

namespace vdbscan {

namespace fs = std::filesystem;
using namespace io_internal;

namespace {

constexpr const char* kJsonFormatName = "vdbscan-cameras";

double number(const std::string& path, const TextLine& line, size_t index) {
  double v = 0;
  if (!parseFiniteDouble(line.tokens[index], &v)) {
    throw InputError(
        path, line.number,
        "'" + line.tokens[index] + "' (field " + std::to_string(index + 1) + ") is not a finite number");
  }
  return v;
}

// A rotation from a file written with limited precision (Middlebury dino: 1.5e-6 off
// orthonormal): checked to 1e-4, then projected onto
// SO(3) so that the Isometry3d is exactly rigid.
Eigen::Matrix3d checkedRotation(const Eigen::Matrix3d& R, const std::string& where_file, int where_line,
                                const std::string& who) {
  const double err = (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!R.allFinite() || err > 1e-4 || R.determinant() <= 0) {
    std::ostringstream msg;
    msg << who << "R is not a rotation (|R R^T - I| = " << err << ", det = " << R.determinant() << ")";
    throw InputError(where_file, where_line, msg.str());
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return svd.matrixU() * svd.matrixV().transpose();
}

Eigen::Isometry3d makePose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = R;
  pose.translation() = t;
  return pose;
}

void requireSize(const std::string& path, int width, int height) {
  if (width <= 0 || height <= 0) {
    throw InputError(path + ": this camera file does not store the image size; it must be given (got " +
                     std::to_string(width) + "x" + std::to_string(height) + ")");
  }
}

std::string fileStem(const std::string& name) { return fs::path(name).stem().string(); }

int lineOfByte(const std::string& text, size_t byte) {
  int line = 1;
  for (size_t i = 0; i < text.size() && i < byte; ++i) line += text[i] == '\n';
  return line;
}

std::string formatDouble(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

}  // namespace

CameraFileFormat detectCameraFileFormat(const std::string& path) {
  const std::string filename = fs::path(path).filename().string();
  if (lowerExtension(path) == ".json") return CameraFileFormat::Json;
  if (endsWith(filename, "_par.txt")) return CameraFileFormat::MiddleburyPar;
  const std::string text = readTextFile(path);
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && text[first] == '{') return CameraFileFormat::Json;
  const auto lines = tokenizeLines(text);
  long long count = 0;
  double v = 0;
  if (lines.size() >= 2 && lines[0].tokens.size() == 1 &&
      parseInteger(lines[0].tokens[0], std::numeric_limits<long long>::min(),
                   std::numeric_limits<long long>::max(), &count) &&
      !parseFiniteDouble(lines[1].tokens[0], &v))
    return CameraFileFormat::MiddleburyPar;
  return CameraFileFormat::ProjectionMatrices;
}

CameraSet readMiddleburyPar(const std::string& path, int width, int height) {
  requireSize(path, width, height);
  const auto lines = tokenizeLines(readTextFile(path));
  if (lines.empty()) throw InputError(path + ": empty file (expected the camera count line)");
  long long count = 0;
  if (lines[0].tokens.size() != 1 ||
      !parseInteger(lines[0].tokens[0], 0, std::numeric_limits<long long>::max(), &count)) {
    throw InputError(path, lines[0].number,
                     "the first line must be the camera count (one non-negative integer), found '" +
                         lines[0].tokens[0] + (lines[0].tokens.size() > 1 ? " ...'" : "'"));
  }
  const long long found = static_cast<long long>(lines.size()) - 1;
  if (found != count) {
    throw InputError(path, lines[0].number,
                     "the count line says " + std::to_string(count) + " cameras but " +
                         std::to_string(found) + " camera lines follow");
  }
  CameraSet cameras;
  cameras.reserve(static_cast<size_t>(count));
  for (size_t i = 1; i < lines.size(); ++i) {
    const TextLine& line = lines[i];
    if (line.tokens.size() != 22) {
      throw InputError(path, line.number,
                       "expected 22 fields (image name, K row-major 9, R row-major 9, t 3), found " +
                           std::to_string(line.tokens.size()));
    }
    Eigen::Matrix3d K, R;
    Eigen::Vector3d t;
    for (int k = 0; k < 9; ++k) K(k / 3, k % 3) = number(path, line, 1 + k);
    for (int k = 0; k < 9; ++k) R(k / 3, k % 3) = number(path, line, 10 + k);
    for (int k = 0; k < 3; ++k) t(k) = number(path, line, 19 + k);
    const double scale = K.cwiseAbs().maxCoeff();
    if (!(K(2, 2) > 0)) throw InputError(path, line.number, "K(3,3) must be positive");
    if (std::abs(K(1, 0)) > 1e-9 * scale || std::abs(K(2, 0)) > 1e-9 * scale ||
        std::abs(K(2, 1)) > 1e-9 * scale)
      throw InputError(path, line.number, "K is not upper triangular");
    K /= K(2, 2);
    K(1, 0) = K(2, 0) = K(2, 1) = 0;
    R = checkedRotation(R, path, line.number, "");
    try {
      Camera cam(K, makePose(R, t), width, height);
      cam.setName(fileStem(line.tokens[0]));
      cameras.push_back(std::move(cam));
    } catch (const InputError& e) {
      throw InputError(path, line.number, e.what());
    }
  }
  return cameras;
}

CameraSet readProjectionMatrices(const std::string& path, int width, int height) {
  requireSize(path, width, height);
  const auto lines = tokenizeLines(readTextFile(path));
  CameraSet cameras;
  Matrix34d P;
  int rows = 0;        // rows of the current camera read from 4-number lines
  int start_line = 0;  // where the current camera started
  auto finish = [&](int line_number) {
    try {
      cameras.push_back(Camera::fromProjectionMatrix(P, width, height));
    } catch (const InputError& e) {
      throw InputError(path, line_number, "camera " + std::to_string(cameras.size() + 1) + ": " + e.what());
    }
  };
  for (const TextLine& line : lines) {
    const size_t n = line.tokens.size();
    if (n == 12) {
      if (rows != 0) {
        throw InputError(path, start_line,
                         "camera " + std::to_string(cameras.size() + 1) + " has only " +
                             std::to_string(rows) + " of its 3 rows of 4 numbers");
      }
      for (int k = 0; k < 12; ++k) P(k / 4, k % 4) = number(path, line, k);
      finish(line.number);
    } else if (n == 4) {
      if (rows == 0) start_line = line.number;
      for (int k = 0; k < 4; ++k) P(rows, k) = number(path, line, k);
      if (++rows == 3) {
        finish(start_line);
        rows = 0;
      }
    } else {
      throw InputError(path, line.number,
                       "expected 12 numbers (one 3x4 projection matrix) or 4 (one of its rows), found " +
                           std::to_string(n));
    }
  }
  if (rows != 0) {
    throw InputError(path, start_line,
                     "camera " + std::to_string(cameras.size() + 1) + " has only " + std::to_string(rows) +
                         " of its 3 rows of 4 numbers");
  }
  if (cameras.empty()) throw InputError(path + ": no projection matrices found");
  return cameras;
}

nlohmann::json camerasToJson(const CameraSet& cameras, const std::string& units) {
  nlohmann::json doc;
  doc["format"] = kJsonFormatName;
  doc["version"] = kCamerasJsonVersion;
  doc["units"] = units;
  doc["cameras"] = nlohmann::json::array();
  for (const Camera& cam : cameras) {
    nlohmann::json j;
    j["name"] = cam.name();
    j["width"] = cam.width();
    j["height"] = cam.height();
    j["K"] = {{"fx", cam.fx()}, {"fy", cam.fy()}, {"cx", cam.cx()}, {"cy", cam.cy()}, {"skew", cam.skew()}};
    const Distortion& d = cam.distortion();
    j["distortion"] = {{"k1", d.k1}, {"k2", d.k2}, {"p1", d.p1}, {"p2", d.p2}, {"k3", d.k3}};
    const Eigen::Matrix3d R = cam.camFromWorld().linear();
    const Eigen::Vector3d t = cam.camFromWorld().translation();
    nlohmann::json r = nlohmann::json::array();
    for (int k = 0; k < 9; ++k) r.push_back(R(k / 3, k % 3));
    j["cam_from_world"] = {{"R", r}, {"t", {t.x(), t.y(), t.z()}}};
    doc["cameras"].push_back(std::move(j));
  }
  return doc;
}

CameraSet camerasFromJson(const nlohmann::json& doc, const std::string& source, std::string* units) {
  if (!doc.is_object()) throw InputError(source + ": the top level must be a JSON object");
  if (doc.contains("format") &&
      (!doc["format"].is_string() || doc["format"].get<std::string>() != kJsonFormatName)) {
    throw InputError(source + ": 'format' must be \"" + kJsonFormatName + "\"");
  }
  if (!doc.contains("version") || !doc["version"].is_number_integer())
    throw InputError(source + ": missing integer field 'version'");
  const int version = doc["version"].get<int>();
  if (version < 1 || version > kCamerasJsonVersion) {
    throw InputError(source + ": unsupported cameras.json version " + std::to_string(version) +
                     " (this build reads version " + std::to_string(kCamerasJsonVersion) + ")");
  }
  if (units) {
    *units =
        doc.contains("units") && doc["units"].is_string() ? doc["units"].get<std::string>() : std::string();
  }
  if (!doc.contains("cameras") || !doc["cameras"].is_array())
    throw InputError(source + ": missing array field 'cameras'");
  CameraSet cameras;
  const auto& list = doc["cameras"];
  for (size_t i = 0; i < list.size(); ++i) {
    const auto& j = list[i];
    std::string who = "cameras[" + std::to_string(i) + "]";
    if (!j.is_object()) throw InputError(source + ": " + who + " is not an object");
    std::string name;
    if (j.contains("name")) {
      if (!j["name"].is_string()) throw InputError(source + ": " + who + ".name is not a string");
      name = j["name"].get<std::string>();
      who += " ('" + name + "')";
    }
    auto num = [&](const nlohmann::json& obj, const std::string& parent, const char* key,
                   bool required) -> double {
      if (!obj.is_object() || !obj.contains(key)) {
        if (!required) return 0.0;
        throw InputError(source + ": " + who + ": missing field '" + parent + key + "'");
      }
      const auto& v = obj[key];
      if (!v.is_number())
        throw InputError(source + ": " + who + ": field '" + parent + key + "' is not a number");
      return v.get<double>();
    };
    auto integer = [&](const char* key) -> int {
      if (!j.contains(key) || !j[key].is_number_integer())
        throw InputError(source + ": " + who + ": missing integer field '" + key + "'");
      return j[key].get<int>();
    };
    const int width = integer("width");
    const int height = integer("height");
    if (!j.contains("K")) throw InputError(source + ": " + who + ": missing field 'K'");
    const auto& jk = j["K"];
    Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
    K(0, 0) = num(jk, "K.", "fx", true);
    K(1, 1) = num(jk, "K.", "fy", true);
    K(0, 2) = num(jk, "K.", "cx", true);
    K(1, 2) = num(jk, "K.", "cy", true);
    K(0, 1) = num(jk, "K.", "skew", false);
    Distortion d;
    if (j.contains("distortion")) {
      const auto& jd = j["distortion"];
      d.k1 = num(jd, "distortion.", "k1", false);
      d.k2 = num(jd, "distortion.", "k2", false);
      d.p1 = num(jd, "distortion.", "p1", false);
      d.p2 = num(jd, "distortion.", "p2", false);
      d.k3 = num(jd, "distortion.", "k3", false);
    }
    if (!j.contains("cam_from_world") || !j["cam_from_world"].is_object())
      throw InputError(source + ": " + who + ": missing object 'cam_from_world'");
    const auto& pose = j["cam_from_world"];
    auto numbers = [&](const char* key, size_t n) {
      if (!pose.contains(key) || !pose[key].is_array() || pose[key].size() != n) {
        throw InputError(source + ": " + who + ": 'cam_from_world." + key + "' must be an array of " +
                         std::to_string(n) + " numbers");
      }
      std::vector<double> out;
      for (const auto& v : pose[key]) {
        if (!v.is_number())
          throw InputError(source + ": " + who + ": 'cam_from_world." + key + "' holds a non-number");
        out.push_back(v.get<double>());
      }
      return out;
    };
    const auto r = numbers("R", 9);
    const auto t = numbers("t", 3);
    Eigen::Matrix3d R;
    for (int k = 0; k < 9; ++k) R(k / 3, k % 3) = r[static_cast<size_t>(k)];
    R = checkedRotation(R, source, 0, who + ": ");
    try {
      Camera cam(K, makePose(R, Eigen::Vector3d(t[0], t[1], t[2])), width, height, d);
      cam.setName(name);
      cameras.push_back(std::move(cam));
    } catch (const InputError& e) {
      throw InputError(source + ": " + who + ": " + e.what());
    }
  }
  return cameras;
}

namespace {

nlohmann::json readJsonDocument(const std::string& path) {
  const std::string text = readTextFile(path);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(path, lineOfByte(text, e.byte), std::string("invalid JSON: ") + e.what());
  } catch (const nlohmann::json::exception& e) {  // e.g. a number out of range: "fx": 1e999
    throw InputError(path + ": invalid JSON: " + e.what());
  }
}

}  // namespace

CameraSet readCamerasJson(const std::string& path, std::string* units) {
  return camerasFromJson(readJsonDocument(path), path, units);
}

CameraSet readCameras(const std::string& path, int width, int height) {
  switch (detectCameraFileFormat(path)) {
    case CameraFileFormat::Json:
      return readCamerasJson(path);
    case CameraFileFormat::MiddleburyPar:
      return readMiddleburyPar(path, width, height);
    case CameraFileFormat::ProjectionMatrices:
      break;
  }
  return readProjectionMatrices(path, width, height);
}

void writeCamerasJson(const std::string& path, const CameraSet& cameras, const std::string& units) {
  writeTextAtomically(path, camerasToJson(cameras, units).dump(2) + "\n");
}

void writeMiddleburyPar(const std::string& path, const CameraSet& cameras,
                        const std::string& image_extension) {
  std::ostringstream out;
  out << cameras.size() << "\n";
  for (size_t i = 0; i < cameras.size(); ++i) {
    const Camera& cam = cameras[i];
    if (!cam.distortion().isZero()) {
      throw InputError(path + ": camera " + std::to_string(i + 1) + " ('" + cam.name() +
                       "') has lens distortion, which a Middlebury _par.txt cannot hold; "
                       "write cameras.json instead");
    }
    std::string name = cam.name();
    if (name.empty()) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "view%04zu", i + 1);
      name = buf;
    }
    if (!fs::path(name).has_extension()) name += image_extension;
    out << name;
    const Eigen::Matrix3d& K = cam.K();
    const Eigen::Matrix3d R = cam.camFromWorld().linear();
    const Eigen::Vector3d t = cam.camFromWorld().translation();
    for (int k = 0; k < 9; ++k) out << ' ' << formatDouble(K(k / 3, k % 3));
    for (int k = 0; k < 9; ++k) out << ' ' << formatDouble(R(k / 3, k % 3));
    for (int k = 0; k < 3; ++k) out << ' ' << formatDouble(t(k));
    out << "\n";
  }
  writeTextAtomically(path, out.str());
}

cv::Rect View::effectiveRegion() const {
  if (region.width > 0 && region.height > 0) return region;
  return cv::Rect(0, 0, camera.width(), camera.height());
}

std::vector<View> viewsFromJson(const nlohmann::json& doc, const std::string& source, std::string* units) {
  const CameraSet cameras = camerasFromJson(doc, source, units);
  // camerasFromJson has validated the rest; here the two optional fields.
  const auto& list = doc["cameras"];
  std::vector<View> views;
  for (size_t i = 0; i < cameras.size(); ++i) {
    View v;
    v.camera = cameras[i];
    v.name = cameras[i].name();
    const auto& j = list[i];
    const std::string who =
        source + ": cameras[" + std::to_string(i) + "]" + (v.name.empty() ? "" : " ('" + v.name + "')");
    if (j.contains("image")) {
      if (!j["image"].is_string() || j["image"].get<std::string>().empty())
        throw InputError(who + ": 'image' must be a non-empty string");
      v.image = fileStem(j["image"].get<std::string>());
    }
    if (j.contains("region")) {
      const auto& r = j["region"];
      int val[4];
      const char* keys[4] = {"x", "y", "width", "height"};
      for (int k = 0; k < 4; ++k) {
        if (!r.is_object() || !r.contains(keys[k]) || !r[keys[k]].is_number_integer())
          throw InputError(who + ": missing integer field 'region." + keys[k] + "'");
        val[k] = r[keys[k]].get<int>();
      }
      if (val[0] < 0 || val[1] < 0 || val[2] <= 0 || val[3] <= 0 || val[0] + val[2] > v.camera.width() ||
          val[1] + val[3] > v.camera.height()) {
        throw InputError(who + ": region " + std::to_string(val[2]) + "x" + std::to_string(val[3]) + " at (" +
                         std::to_string(val[0]) + ", " + std::to_string(val[1]) + ") is not inside the " +
                         std::to_string(v.camera.width()) + "x" + std::to_string(v.camera.height()) +
                         " image");
      }
      v.region = cv::Rect(val[0], val[1], val[2], val[3]);
    }
    views.push_back(std::move(v));
  }
  return views;
}

std::vector<View> readViews(const std::string& cameras_json, std::string* units) {
  return viewsFromJson(readJsonDocument(cameras_json), cameras_json, units);
}

void writeViews(const std::string& path, const std::vector<View>& views, const std::string& units) {
  CameraSet cameras;
  for (const View& v : views) {
    cameras.push_back(v.camera);
    cameras.back().setName(v.name);
  }
  nlohmann::json doc = camerasToJson(cameras, units);
  for (size_t i = 0; i < views.size(); ++i) {
    if (!views[i].image.empty()) doc["cameras"][i]["image"] = views[i].image;
    const cv::Rect& r = views[i].region;
    if (r.width > 0 && r.height > 0)
      doc["cameras"][i]["region"] = {{"x", r.x}, {"y", r.y}, {"width", r.width}, {"height", r.height}};
  }
  writeTextAtomically(path, doc.dump(2) + "\n");
}

}  // namespace vdbscan
