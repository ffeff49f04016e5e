#include "vdbscan/io/dataset.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>

#include "io_internal.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/image_io.h"

namespace vdbscan {

namespace fs = std::filesystem;
using namespace io_internal;

namespace {

// A camera name as an image base name: "view0001.png" and "view0001" both match view0001.png.
std::string matchKey(const std::string& name) {
  const fs::path p(name);
  return isImageExtension(p.extension().string(), ImageKind::Mask) ? p.stem().string() : name;
}

std::string sizeText(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

std::string joinNames(const std::vector<fs::path>& paths) {
  std::string s;
  for (const auto& p : paths) s += (s.empty() ? "" : ", ") + p.filename().string();
  return s;
}

// The camera file of `folder` by the documented priority; "" when there is none.
std::string discoverCameraFile(const std::string& folder, const std::vector<fs::path>& files, int width,
                               int height, std::string* rejected) {
  std::vector<fs::path> par, matrices;
  for (const auto& f : files) {
    const std::string name = f.filename().string();
    if (name == "cameras.json") return f.string();
    const std::string lname = lowercase(name);
    if (endsWith(lname, "_par.txt")) {
      par.push_back(f);
    } else if (endsWith(lname, ".txt") && lname.rfind("readme", 0) != 0 && !endsWith(lname, "_ang.txt") &&
               !endsWith(lname, "_good_silhouette_images.txt")) {
      matrices.push_back(f);
    }
  }
  if (par.size() == 1) return par[0].string();
  if (par.size() > 1) {
    throw InputError(folder + ": several Middlebury camera files (" + joinNames(par) +
                     "); choose one with --cameras");
  }
  std::vector<fs::path> valid;
  for (const auto& f : matrices) {
    try {
      if (detectCameraFileFormat(f.string()) != CameraFileFormat::ProjectionMatrices) continue;
      readProjectionMatrices(f.string(), width, height);
      valid.push_back(f);
    } catch (const InputError& e) {
      // Perhaps some other note in the folder; kept to explain a failed discovery.
      if (rejected) *rejected += std::string(rejected->empty() ? "" : "; ") + e.what();
    }
  }
  if (valid.size() == 1) return valid[0].string();
  if (valid.size() > 1) {
    throw InputError(folder + ": several projection-matrix files (" + joinNames(valid) +
                     "); choose one with --cameras");
  }
  return "";
}

// One camera per image, by name or by order (camera files without views): `ds.cameras` in
// image order, renamed to the images, and the views in the file's order.
void matchCameras(Dataset& ds, CameraFileFormat format, const std::vector<View>& file_views,
                  const std::vector<std::string>& stems, const std::vector<cv::Size>& sizes) {
  if (file_views.size() != ds.image_paths.size()) {
    throw InputError(ds.camera_file + ": holds " + std::to_string(file_views.size()) +
                     " cameras but the folder " + ds.folder + " has " +
                     std::to_string(ds.image_paths.size()) + " images");
  }
  const bool by_name = std::all_of(file_views.begin(), file_views.end(),
                                   [](const View& v) { return !v.camera.name().empty(); });
  std::vector<size_t> camera_of(ds.image_paths.size());
  if (by_name) {
    std::map<std::string, size_t> index;
    for (size_t c = 0; c < file_views.size(); ++c) {
      if (!index.emplace(matchKey(file_views[c].camera.name()), c).second) {
        throw InputError(ds.camera_file + ": two cameras are named '" + file_views[c].camera.name() + "'");
      }
    }
    for (size_t i = 0; i < stems.size(); ++i) {
      const auto it = index.find(stems[i]);
      if (it == index.end()) {
        throw InputError(ds.camera_file + ": has no camera named '" + stems[i] + "' for image " +
                         ds.image_paths[i]);
      }
      camera_of[i] = it->second;
    }
  } else {
    for (size_t i = 0; i < camera_of.size(); ++i) camera_of[i] = i;
  }
  ds.views = file_views;
  ds.image_of_view.assign(file_views.size(), -1);
  for (size_t i = 0; i < ds.image_paths.size(); ++i) {
    const Camera& src = file_views[camera_of[i]].camera;
    const int w = sizes[i].width, h = sizes[i].height;
    if (format == CameraFileFormat::Json) {
      if (src.width() != w || src.height() != h) {
        throw InputError(
            "image " + ds.image_paths[i] + " is " + sizeText(w, h) + " but its camera " +
            (src.name().empty() ? "#" + std::to_string(camera_of[i] + 1) : "'" + src.name() + "'") + " in " +
            ds.camera_file + " is " + sizeText(src.width(), src.height()));
      }
      ds.cameras.push_back(src);
    } else {
      // These formats carry no image size: the camera takes its image's.
      Camera cam(src.K(), src.camFromWorld(), w, h, src.distortion());
      cam.setName(src.name());
      ds.cameras.push_back(std::move(cam));
    }
    View& view = ds.views[camera_of[i]];
    view.camera = ds.cameras.back();
    view.image = stems[i];
    ds.image_of_view[camera_of[i]] = static_cast<int>(i);
    ds.cameras.back().setName(stems[i]);
  }
}

// Views (cameras.json with `image` or `region`): each view's image is its `image` field, else
// the image named like the camera, else the one at its position. `ds.cameras` is filled when
// every image has exactly one whole-image view.
void matchViews(Dataset& ds, const std::vector<View>& file_views, const std::vector<std::string>& stems,
                const std::vector<cv::Size>& sizes) {
  std::map<std::string, int> by_stem;
  for (size_t i = 0; i < stems.size(); ++i) by_stem[stems[i]] = static_cast<int>(i);
  ds.views = file_views;
  std::vector<int> views_of_image(stems.size(), 0);
  bool whole = true;
  for (size_t v = 0; v < ds.views.size(); ++v) {
    View& view = ds.views[v];
    int index = -1;
    const std::string key = !view.image.empty() ? view.image : matchKey(view.name);
    if (!key.empty()) {
      const auto it = by_stem.find(key);
      if (it == by_stem.end()) {
        throw InputError(ds.camera_file + ": camera " + std::to_string(v) + " ('" + view.name +
                         "') needs image '" + key + "', which is not in " + ds.folder);
      }
      index = it->second;
    } else {
      if (ds.views.size() != ds.image_paths.size()) {
        throw InputError(ds.camera_file + ": camera " + std::to_string(v) +
                         " names no image and the file has " + std::to_string(ds.views.size()) +
                         " cameras for " + std::to_string(ds.image_paths.size()) + " images in " + ds.folder);
      }
      index = static_cast<int>(v);
    }
    const cv::Size& size = sizes[static_cast<size_t>(index)];
    if (size.width != view.camera.width() || size.height != view.camera.height()) {
      throw InputError(ds.camera_file + ": camera " + std::to_string(v) + " ('" + view.name + "') is " +
                       sizeText(view.camera.width(), view.camera.height()) + " but " +
                       ds.image_paths[static_cast<size_t>(index)] + " is " +
                       sizeText(size.width, size.height));
    }
    view.image = stems[static_cast<size_t>(index)];
    ds.image_of_view.push_back(index);
    ++views_of_image[static_cast<size_t>(index)];
    whole = whole && view.effectiveRegion() == cv::Rect(0, 0, size.width, size.height);
  }
  if (whole && std::all_of(views_of_image.begin(), views_of_image.end(), [](int n) { return n == 1; })) {
    ds.cameras.resize(stems.size());
    for (size_t v = 0; v < ds.views.size(); ++v) {
      const size_t i = static_cast<size_t>(ds.image_of_view[v]);
      ds.cameras[i] = ds.views[v].camera;
      ds.cameras[i].setName(stems[i]);
    }
  }
}

}  // namespace

std::vector<int> Dataset::goodViews() const {
  std::vector<int> views;
  for (size_t i = 0; i < image_paths.size(); ++i) {
    if (good_silhouette.empty() || good_silhouette[i]) views.push_back(static_cast<int>(i));
  }
  return views;
}

namespace {

// The "support_plane" of a JSON document ({"normal": [x, y, z], "offset": d}, normalised), or
// none when it has no such field; InputError naming `source` when it is malformed.
std::optional<Plane> supportPlaneOf(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object() || !j.contains("support_plane")) return std::nullopt;
  const auto& sp = j["support_plane"];
  Plane plane;
  bool ok = sp.is_object() && sp.contains("normal") && sp["normal"].is_array() && sp["normal"].size() == 3 &&
            sp.contains("offset") && sp["offset"].is_number();
  if (ok) {
    for (int a = 0; a < 3; ++a) {
      ok = ok && sp["normal"][a].is_number();
      if (ok) plane.normal[a] = sp["normal"][a].get<double>();
    }
  }
  if (ok) plane.offset = sp["offset"].get<double>();
  const double n = ok ? plane.normal.norm() : 0.0;
  if (!ok || !(n > 0) || !std::isfinite(n) || !std::isfinite(plane.offset)) {
    throw InputError(source + ": support_plane must be {\"normal\": [x, y, z] (non-zero), \"offset\": d}");
  }
  plane.normal /= n;
  plane.offset /= n;
  return plane;
}

}  // namespace

Dataset openDataset(const std::string& folder, const DatasetOptions& options) {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) throw IoError(folder + ": no such data-set folder");
  Dataset ds;
  ds.folder = folder;
  const std::vector<fs::path> files = listFiles(folder);

  std::vector<std::string> stems;
  std::vector<cv::Size> sizes;
  for (const auto& f : files) {
    if (!isImageExtension(f.extension().string(), ImageKind::Photo)) continue;
    ds.image_paths.push_back(f.string());
    stems.push_back(f.stem().string());
  }
  if (ds.image_paths.empty()) {
    throw InputError(folder + ": no images found (expected " + imageExtensionList(ImageKind::Photo) +
                     " files)");
  }
  for (size_t i = 1; i < stems.size(); ++i) {
    for (size_t j = 0; j < i; ++j) {
      if (stems[i] == stems[j]) {
        throw InputError(folder + ": images '" + fs::path(ds.image_paths[j]).filename().string() + "' and '" +
                         fs::path(ds.image_paths[i]).filename().string() +
                         "' have the same base name; keep one");
      }
    }
  }
  for (const auto& p : ds.image_paths) sizes.push_back(readImageSize(p));

  // Cameras.
  if (!options.cameras_file.empty()) {
    if (!fs::is_regular_file(options.cameras_file, ec))
      throw IoError(options.cameras_file + ": no such camera file");
    ds.camera_file = options.cameras_file;
  } else {
    std::string rejected;
    ds.camera_file = discoverCameraFile(folder, files, sizes[0].width, sizes[0].height, &rejected);
    if (ds.camera_file.empty()) {
      throw InputError(folder +
                       ": no camera file found (expected cameras.json, a Middlebury "
                       "*_par.txt, or a .txt of 3x4 projection matrices); give one with --cameras" +
                       (rejected.empty() ? std::string() : "; not camera files: " + rejected));
    }
  }
  const CameraFileFormat format = detectCameraFileFormat(ds.camera_file);
  std::vector<View> file_views;
  if (format == CameraFileFormat::Json) {
    file_views = readViews(ds.camera_file, &ds.units);
  } else {
    for (const Camera& c : readCameras(ds.camera_file, sizes[0].width, sizes[0].height)) {
      View v;
      v.name = c.name();
      v.camera = c;
      file_views.push_back(std::move(v));
    }
  }
  const bool shared = std::any_of(file_views.begin(), file_views.end(), [](const View& v) {
    return !v.image.empty() || (v.region.width > 0 && v.region.height > 0);
  });
  if (shared) {
    matchViews(ds, file_views, stems, sizes);
    if (!options.shared_images && ds.cameras.empty()) {
      throw InputError(ds.camera_file +
                       ": its cameras are views that share images or see regions of them; "
                       "this command needs one camera per image");
    }
  } else {
    matchCameras(ds, format, file_views, stems, sizes);
  }

  // Masks.
  std::string masks_dir = options.masks_dir;
  if (!masks_dir.empty()) {
    if (!fs::is_directory(masks_dir, ec)) throw IoError(masks_dir + ": no such mask folder");
  } else if (fs::is_directory(fs::path(folder) / "masks", ec)) {
    masks_dir = (fs::path(folder) / "masks").string();
  }
  if (!masks_dir.empty()) {
    std::map<std::string, std::vector<fs::path>> by_stem;
    for (const auto& f : listFiles(masks_dir)) {
      if (isImageExtension(f.extension().string(), ImageKind::Mask)) by_stem[f.stem().string()].push_back(f);
    }
    for (size_t i = 0; i < stems.size(); ++i) {
      const auto it = by_stem.find(stems[i]);
      if (it == by_stem.end()) {
        throw InputError(masks_dir + ": no mask for image " + ds.image_paths[i] + " (expected " + stems[i] +
                         ".png or another image file with that base name)");
      }
      if (it->second.size() > 1) {
        throw InputError(masks_dir + ": several masks for image " + ds.image_paths[i] + " (" +
                         joinNames(it->second) + ")");
      }
      const std::string mask = it->second[0].string();
      const cv::Size ms = readImageSize(mask);
      if (ms != sizes[i]) {
        throw InputError("mask " + mask + " is " + sizeText(ms.width, ms.height) + " but image " +
                         ds.image_paths[i] + " is " + sizeText(sizes[i].width, sizes[i].height));
      }
      ds.mask_paths.push_back(mask);
    }
  }

  // Middlebury list of the views with usable silhouettes.
  std::vector<fs::path> lists;
  for (const auto& f : files) {
    if (endsWith(lowercase(f.filename().string()), "_good_silhouette_images.txt")) lists.push_back(f);
  }
  if (lists.size() > 1) {
    throw InputError(folder + ": several good-silhouette lists (" + joinNames(lists) + ")");
  }
  if (lists.size() == 1) {
    ds.good_silhouette_file = lists[0].string();
    ds.good_silhouette.assign(ds.image_paths.size(), false);
    for (const TextLine& line : tokenizeLines(readTextFile(ds.good_silhouette_file))) {
      const std::string& name = line.tokens[0];
      const int number = line.number;
      const std::string stem = fs::path(name).stem().string();
      const auto it = std::find(stems.begin(), stems.end(), stem);
      if (it == stems.end()) {
        throw InputError(ds.good_silhouette_file, number,
                         "'" + name + "' is not an image of the data set in " + folder);
      }
      ds.good_silhouette[static_cast<size_t>(it - stems.begin())] = true;
    }
  }

  // The support plane: manifest.json (a simulated or described turntable), else the camera
  // file's (cameras.json as `vdbscan calibrate --turntable` writes it).
  const fs::path manifest = fs::path(folder) / "manifest.json";
  if (fs::is_regular_file(manifest, ec)) {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(readTextFile(manifest.string()));
    } catch (const nlohmann::json::exception& e) {
      throw InputError(manifest.string() + ": not valid JSON (" + e.what() + ")");
    }
    ds.support_plane = supportPlaneOf(j, manifest.string());
  }
  if (!ds.support_plane && format == CameraFileFormat::Json)
    ds.support_plane = supportPlaneOf(nlohmann::json::parse(readTextFile(ds.camera_file)), ds.camera_file);
  return ds;
}

}  // namespace vdbscan
