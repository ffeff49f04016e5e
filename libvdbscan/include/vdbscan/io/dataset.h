// The data-set folder of the command line (CLI.md, "Data-set folder"; docs/formats.md):
//
//   FOLDER/  images (*.png, *.jpg, *.jpeg, *.ppm, *.pgm, *.pnm; sorted by file name)
//            one camera file: cameras.json, or *_par.txt (Middlebury), or a .txt of 3x4
//            projection matrices in image order
//            optional *_good_silhouette_images.txt (Middlebury list of usable views)
//   FOLDER/masks/  optional: one mask per image, same base name, any image extension
//
// Cameras are matched to images by name when the camera file names every camera (Middlebury
// par and cameras.json do), else by order. A cameras.json whose cameras carry `image` or
// `region` fields (io/camera_io.h, View) describes views: several may share one image, each
// seeing a region of it (a mirror rig); each view's image is its `image` field, else the image
// named like the camera, else the image at its position.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "vdbscan/geometry/camera.h"
#include "vdbscan/io/camera_io.h"

namespace vdbscan {

/// Overrides of what openDataset() finds in the folder. Empty means: discover.
struct DatasetOptions {
  /// Camera file to use instead of the one in the folder (`--cameras FILE`).
  std::string cameras_file;
  /// Mask folder to use instead of FOLDER/masks (`--masks DIR`); must exist when given.
  std::string masks_dir;
  /// Accept views that share an image or see a region of it (Dataset::views). When false, such
  /// a camera file is an InputError, so that every Dataset has one camera per image.
  bool shared_images = false;
};

/// An opened data set; every vector is in image order.
struct Dataset {
  /// The folder as given.
  std::string folder;
  /// Image files, sorted by file name.
  std::vector<std::string> image_paths;
  /// Empty (no masks), or one mask file per image.
  std::vector<std::string> mask_paths;
  /// The camera file used.
  std::string camera_file;
  /// One camera per image, renamed to the image's base name; width and height are the image's.
  /// Empty when the views do not give every image exactly one whole-image view (possible only
  /// with DatasetOptions::shared_images): use `views` then.
  CameraSet cameras;
  /// Every camera of the camera file as a view, in the file's order: its name in the file, its
  /// camera (sized as its image), the base name of its image and the region it sees (empty:
  /// the whole image).
  std::vector<View> views;
  /// One per view: the index of its image in image_paths.
  std::vector<int> image_of_view;
  /// World unit when the camera file says it (cameras.json), else "".
  std::string units;
  /// The Middlebury `*_good_silhouette_images.txt` list used, or "" when there is none.
  std::string good_silhouette_file;
  /// Empty when there is no such list, else one flag per image: true when the image is listed
  /// (the authors could segment its silhouette).
  std::vector<bool> good_silhouette;

  /// The plane the object stands on (object where signedDistance >= 0), when the folder's
  /// manifest.json gives one (`"support_plane": {"normal": [x, y, z], "offset": d}`, written by
  /// the simulator), else when its cameras.json does (written by `vdbscan calibrate
  /// --turntable`: the board plane); std::nullopt otherwise.
  std::optional<Plane> support_plane;

  size_t size() const { return image_paths.size(); }
  bool hasMasks() const { return !mask_paths.empty(); }
  /// Indices of the views to carve with: the listed good views, or all when there is no list.
  std::vector<int> goodViews() const;
};

/// Opens a data-set folder, checking it is consistent. Image sizes come from the file headers
/// (images are not decoded).
///
/// Camera file discovery, first match wins: cameras.json; the one *_par.txt; the one other
/// .txt (not README*, *_ang.txt, *_good_silhouette_images.txt) that holds projection
/// matrices. Several candidates of the winning kind are an InputError (use `cameras_file`).
///
/// Throws IoError when the folder (or an override) does not exist; InputError, naming the files,
/// when: no image is found; no camera file is found; the numbers of cameras and images differ
/// (both counts and both places are named; for views: when a view names no image and the
/// counts differ); a named camera file has no camera for an image (a view's image is missing);
/// views share images or have regions and `shared_images` is false;
/// an image's size differs from its camera's (cameras.json) or a mask's from its image's; a
/// mask folder exists but lacks the mask of an image (or holds two for one image); the
/// good-silhouette list names an image that is not in the folder; manifest.json is not JSON or
/// its (or cameras.json's) support_plane is malformed.
Dataset openDataset(const std::string& folder, const DatasetOptions& options = {});

}  // namespace vdbscan
