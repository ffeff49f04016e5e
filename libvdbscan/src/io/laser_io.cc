#include "vdbscan/io/laser_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "io_internal.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/mesh_io.h"

namespace vdbscan {
namespace {

using namespace io_internal;

bool isNameChar(char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; }

/// Where the body of "NAME = [" starts in `text` (just after the '['), or npos. A plain scan,
/// linear in the file: no regular expression, whose backtracking in GCC's implementation
/// recurses once per character and overflows the stack on a long bracket.
std::size_t findAssignment(const std::string& text, const std::string& name, bool need_bracket) {
  for (std::size_t p = text.find(name); p != std::string::npos; p = text.find(name, p + 1)) {
    if (p > 0 && isNameChar(text[p - 1])) continue;
    std::size_t q = p + name.size();
    if (q < text.size() && isNameChar(text[q])) continue;
    while (q < text.size() && std::isspace(static_cast<unsigned char>(text[q]))) ++q;
    if (q >= text.size() || text[q] != '=') continue;
    ++q;
    if (!need_bracket) return q;
    while (q < text.size() && std::isspace(static_cast<unsigned char>(text[q]))) ++q;
    if (q < text.size() && text[q] == '[') return q + 1;
  }
  return std::string::npos;
}

/// The numbers between the brackets of "NAME = [ ... ]" in `text`; InputError when absent.
std::vector<double> bracketNumbers(const std::string& text, const std::string& name,
                                   const std::string& path) {
  const std::size_t open = findAssignment(text, name, true);
  const std::size_t close = open == std::string::npos ? open : text.find(']', open);
  if (close == std::string::npos) throw InputError(path, 0, "no '" + name + " = [ ... ]' found");
  std::string body = text.substr(open, close - open);
  for (char& c : body)
    if (c == ';' || c == ',') c = ' ';
  std::vector<double> v;
  for (const TextLine& line : tokenizeLines(body, false))
    for (const std::string& tok : line.tokens) {
      double x = 0;
      if (!parseFiniteDouble(tok, &x)) throw InputError(path, 0, name + ": '" + tok + "' is not a number");
      v.push_back(x);
    }
  return v;
}

}  // namespace

Eigen::Vector3d RangeProfile::point(int i) const {
  return ranges[i] * Eigen::Vector3d(std::cos(angles[i]), std::sin(angles[i]), 0.0);
}

Eigen::Vector3d RangeProfile::pointAt(double index) const {
  const int i = std::clamp(static_cast<int>(std::floor(index)), 0, size() - 1);
  const int j = std::min(i + 1, size() - 1);
  const double f = std::clamp(index - i, 0.0, 1.0);
  const double a = (1 - f) * angles[i] + f * angles[j], r = (1 - f) * ranges[i] + f * ranges[j];
  return r * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0);
}

RangeProfile readHokuyoLog(const std::string& path, double first_angle_deg, double step_deg) {
  if (!(step_deg > 0)) throw InputError(path + ": the beam step must be > 0 degrees");
  const std::string text = readTextFile(path);
  RangeProfile p;
  p.name = std::filesystem::path(path).stem().string();
  for (const TextLine& line : tokenizeLines(text, false)) {
    std::string tok = line.tokens[0];
    for (std::size_t k = 1; k < line.tokens.size(); ++k) tok += " " + line.tokens[k];
    double r = 0;
    if (line.tokens.size() != 1 || !parseFiniteDouble(line.tokens[0], &r))
      throw InputError(path, line.number, "'" + tok + "' is not a range");
    if (!(r >= 0)) throw InputError(path, line.number, "range " + tok + " is negative");
    p.angles.push_back((first_angle_deg + step_deg * static_cast<double>(p.ranges.size())) * M_PI / 180.0);
    p.ranges.push_back(r);
  }
  if (p.ranges.size() < 3) throw InputError(path, 0, "fewer than 3 ranges");
  return p;
}

std::vector<Eigen::Vector3d> readPointFile(const std::string& path) {
  const std::string ext = lowerExtension(path);
  std::vector<Eigen::Vector3d> pts;
  if (ext == ".ply") {
    pts = readMesh(path).vertices;
  } else if (ext == ".xyz" || ext == ".txt") {
    for (const TextLine& line : tokenizeLines(readTextFile(path))) {
      if (line.tokens.size() < 3) throw InputError(path, line.number, "expected 'x y z'");
      Eigen::Vector3d q;
      for (int k = 0; k < 3; ++k)
        if (!parseFiniteDouble(line.tokens[k], &q[k]))
          throw InputError(
              path, line.number,
              "'" + line.tokens[0] + " " + line.tokens[1] + " " + line.tokens[2] + "' is not three numbers");
      pts.push_back(q);
    }
  } else {
    throw InputError(path + ": unknown point file extension '" + ext + "' (expected .xyz or .ply)");
  }
  if (pts.empty()) throw InputError(path, 0, "no points");
  return pts;
}

void writePointFile(const std::string& path, const std::vector<Eigen::Vector3d>& points) {
  if (lowerExtension(path) != ".xyz")
    throw InputError(path + ": point files are written as .xyz (x y z per line)");
  std::string text;
  text.reserve(points.size() * 40);
  char buf[96];
  for (const auto& p : points) {
    std::snprintf(buf, sizeof(buf), "%.9g %.9g %.9g\n", p.x(), p.y(), p.z());
    text += buf;
  }
  writeTextAtomically(path, text);
}

LaserScan readLaserScan(const std::string& path) {
  LaserScan s;
  s.path = path;
  s.name = std::filesystem::path(path).stem().string();
  const std::string ext = lowerExtension(path);
  if (ext == ".log") {
    s.profile = readHokuyoLog(path);
    for (int i = 0; i < s.profile->size(); ++i)
      if (s.profile->ranges[i] > 0) s.points_in_laser.push_back(s.profile->point(i));
  } else if (ext == ".xyz" || ext == ".ply" || ext == ".txt") {
    s.points_in_laser = readPointFile(path);
  } else {
    throw InputError(path + ": unknown scan extension '" + ext + "' (expected .log, .xyz or .ply)");
  }
  return s;
}

Camera readBouguetIntrinsics(const std::string& path, int width, int height, bool one_based) {
  const std::string text = readTextFile(path);
  const std::vector<double> k = bracketNumbers(text, "K", path);
  if (k.size() != 9) throw InputError(path, 0, "K has " + std::to_string(k.size()) + " numbers, expected 9");
  Eigen::Matrix3d K;
  K << k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8];
  if (one_based) {
    K(0, 2) -= 1.0;
    K(1, 2) -= 1.0;
  }
  Distortion d;
  if (findAssignment(text, "kc", false) != std::string::npos) {
    std::vector<double> kc = bracketNumbers(text, "kc", path);
    if (kc.size() > 5) throw InputError(path, 0, "kc has " + std::to_string(kc.size()) + " terms, at most 5");
    kc.resize(5, 0.0);
    d.k1 = kc[0];
    d.k2 = kc[1];
    d.p1 = kc[2];
    d.p2 = kc[3];
    d.k3 = kc[4];
  }
  try {
    return Camera(K, Eigen::Isometry3d::Identity(), width, height, d);
  } catch (const InputError& e) {
    throw InputError(path, 0, e.what());
  }
}

}  // namespace vdbscan
