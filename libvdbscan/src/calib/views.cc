#include "vdbscan/calib/views.h"

#include <algorithm>
#include <filesystem>
#include <map>

#include <nlohmann/json.hpp>

#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/image_io.h"

namespace vdbscan {

namespace fs = std::filesystem;

cv::Rect View::effectiveRegion() const {
  if (region.width > 0 && region.height > 0) return region;
  return cv::Rect(0, 0, camera.width(), camera.height());
}

namespace {

std::string stemOf(const std::string& name) { return fs::path(name).stem().string(); }

}  // namespace

std::vector<View> readViews(const std::string& cameras_json, std::string* units) {
  const CameraSet cameras = readCamerasJson(cameras_json, units);
  // Parsed a second time for the two extra fields; readCamerasJson has validated the rest.
  const nlohmann::json doc = nlohmann::json::parse(readTextFile(cameras_json));
  const auto& list = doc["cameras"];
  std::vector<View> views;
  for (size_t i = 0; i < cameras.size(); ++i) {
    View v;
    v.camera = cameras[i];
    v.name = cameras[i].name();
    const auto& j = list[i];
    const std::string who = cameras_json + ": cameras[" + std::to_string(i) + "]" +
                            (v.name.empty() ? "" : " ('" + v.name + "')");
    if (j.contains("image")) {
      if (!j["image"].is_string() || j["image"].get<std::string>().empty())
        throw InputError(who + ": 'image' must be a non-empty string");
      v.image = stemOf(j["image"].get<std::string>());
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
                         std::to_string(v.camera.width()) + "x" + std::to_string(v.camera.height()) + " image");
      }
      v.region = cv::Rect(val[0], val[1], val[2], val[3]);
    }
    views.push_back(std::move(v));
  }
  return views;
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

ViewSet openViewSet(const std::string& folder, const std::string& cameras_file) {
  if (!fs::is_directory(folder)) throw IoError(folder + ": no such folder");
  ViewSet set;
  set.folder = folder;
  for (const auto& entry : fs::directory_iterator(folder)) {
    if (!entry.is_regular_file()) continue;
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".ppm" || ext == ".pgm" || ext == ".pnm")
      set.image_paths.push_back(entry.path().string());
  }
  std::sort(set.image_paths.begin(), set.image_paths.end());
  if (set.image_paths.empty()) throw InputError(folder + ": no image (.png .jpg .jpeg .ppm .pgm .pnm) in the folder");
  set.camera_file = cameras_file.empty() ? (fs::path(folder) / "cameras.json").string() : cameras_file;
  if (!fs::exists(set.camera_file))
    throw InputError(set.camera_file + ": no camera file (cameras.json, with optional 'image' and 'region' per camera)");
  set.views = readViews(set.camera_file, &set.units);
  if (set.views.empty()) throw InputError(set.camera_file + ": no camera");
  std::map<std::string, int> by_stem;
  for (size_t i = 0; i < set.image_paths.size(); ++i) by_stem[stemOf(set.image_paths[i])] = static_cast<int>(i);
  std::vector<cv::Size> sizes(set.image_paths.size(), cv::Size(-1, -1));
  for (size_t v = 0; v < set.views.size(); ++v) {
    View& view = set.views[v];
    int index = -1;
    const std::string& key = !view.image.empty() ? view.image : view.name;
    if (!key.empty()) {
      auto it = by_stem.find(key);
      if (it == by_stem.end()) {
        throw InputError(set.camera_file + ": camera " + std::to_string(v) + " ('" + view.name + "') needs image '" +
                         key + "', which is not in " + folder);
      }
      index = it->second;
    } else {
      if (set.views.size() != set.image_paths.size()) {
        throw InputError(set.camera_file + ": camera " + std::to_string(v) + " names no image and the file has " +
                         std::to_string(set.views.size()) + " cameras for " + std::to_string(set.image_paths.size()) +
                         " images in " + folder);
      }
      index = static_cast<int>(v);
    }
    cv::Size& size = sizes[static_cast<size_t>(index)];
    if (size.width < 0) size = readImageSize(set.image_paths[static_cast<size_t>(index)]);
    if (size.width != view.camera.width() || size.height != view.camera.height()) {
      throw InputError(set.camera_file + ": camera " + std::to_string(v) + " ('" + view.name + "') is " +
                       std::to_string(view.camera.width()) + "x" + std::to_string(view.camera.height()) + " but " +
                       set.image_paths[static_cast<size_t>(index)] + " is " + std::to_string(size.width) + "x" +
                       std::to_string(size.height));
    }
    view.image = stemOf(set.image_paths[static_cast<size_t>(index)]);
    set.image_of_view.push_back(index);
  }
  return set;
}

}  // namespace vdbscan
