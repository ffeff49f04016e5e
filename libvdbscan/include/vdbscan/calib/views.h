// Views for multi-view measurement: ordinary calibrated cameras, and virtual views that are
// rectangular regions of one image, each with its own camera (the peg-in-hole paper's mirror
// rig: one camera sees the scene through four mirror faces as four views in one image).
//
// Frames and units: every view's camera works in the pixel coordinates of the WHOLE image it
// belongs to (Camera convention: (0,0) is the centre of the top-left pixel), so a virtual
// view's camera has the full image's width and height and its principal point may lie outside
// its region. `region` only says which pixels belong to the view. World units are the camera
// file's (`units`).
//
// File: cameras.json (docs/formats.md) with two optional fields per camera, `image` (the base
// name or file name of the image the view is in) and `region` ({"x","y","width","height"},
// pixels, the top-left pixel of the region and its size). Files without them are ordinary
// cameras.json files (one image per camera, whole image).
#pragma once

#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "vdbscan/geometry/camera.h"

namespace vdbscan {

/// One view: a camera and the part of an image it sees.
struct View {
  std::string name;   ///< the camera's name ("" when the file gives none)
  Camera camera;      ///< pixel coordinates of the whole image
  std::string image;  ///< base name of the image (no folder, no extension); "" = match by name/order
  /// Pixels of the image that belong to the view; empty (0x0) means the whole image.
  cv::Rect region;
  /// The region, or the whole image when none is given.
  cv::Rect effectiveRegion() const;
};

/// Reads cameras.json (readCamerasJson) and the optional `image` and `region` fields of each
/// camera. InputError naming the file and the camera when a region is not four non-negative
/// integers with positive size inside the camera's width x height.
std::vector<View> readViews(const std::string& cameras_json, std::string* units = nullptr);

/// Writes views as cameras.json with their `image` and `region` fields (atomically).
void writeViews(const std::string& path, const std::vector<View>& views, const std::string& units = "m");

/// A folder of images and one cameras.json, possibly with several views per image.
struct ViewSet {
  std::string folder;
  std::string camera_file;
  std::string units;
  std::vector<std::string> image_paths;  ///< sorted by file name
  std::vector<View> views;               ///< in the camera file's order
  std::vector<int> image_of_view;        ///< index into image_paths, one per view
};

/// Opens FOLDER: images (.png .jpg .jpeg .ppm .pgm .pnm, sorted) and FOLDER/cameras.json (or
/// `cameras_file` when given). A view's image is its `image` field; without one, the image whose
/// base name is the camera's name; without a name either, the image at the view's position
/// (then the counts must agree). InputError naming the files when an image is missing, no image
/// or camera file is found, or an image's size differs from its cameras' width x height; IoError
/// when the folder does not exist.
ViewSet openViewSet(const std::string& folder, const std::string& cameras_file = "");

}  // namespace vdbscan
