// Camera-set files: Middlebury `*_par.txt`, plain lists of 3x4 projection matrices, and the
// project's own `cameras.json`, whose cameras may be views that see one region of a shared
// image. Conventions and formats are documented in docs/formats.md.
//
// Errors: IoError when a file cannot be read or written; InputError for malformed content,
// with "FILE:LINE: problem" (wrong number count, non-numeric token, count line disagreeing
// with the camera lines, singular or non-rotation matrix, missing JSON field).
#pragma once

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "vdbscan/geometry/camera.h"

namespace vdbscan {

enum class CameraFileFormat {
  MiddleburyPar,       ///< count line, then `name k11..k33 r11..r33 t1 t2 t3` per camera
  ProjectionMatrices,  ///< 12 numbers per camera (one line, or three lines of 4), image order
  Json,                ///< the project's cameras.json (format "vdbscan-cameras", version 1)
};

/// Version of the cameras.json schema written by writeCamerasJson().
constexpr int kCamerasJsonVersion = 1;

/// Picks the format: `.json` (or content starting with '{') is Json; a name ending in
/// `_par.txt`, or content whose first line is a single integer followed by a line starting
/// with a non-numeric token, is MiddleburyPar; anything else is ProjectionMatrices.
/// IoError when the file cannot be read.
CameraFileFormat detectCameraFileFormat(const std::string& path);

/// Middlebury parameters: the first non-blank line is the camera count, then one line per
/// camera `name k11 k12 k13 k21 k22 k23 k31 k32 k33 r11 .. r33 t1 t2 t3` with P = K [R | t].
/// The file has no image size, so every camera gets `width` x `height` (pixels, > 0). Names
/// are stored without extension ("dinoSR0001.png" -> "dinoSR0001"). K is divided by K(2,2);
/// R must be a rotation to 1e-4 (max abs entry of R R^T - I) and is replaced by the nearest
/// rotation (SVD), which moves the dino's projections by under 0.01 px.
CameraSet readMiddleburyPar(const std::string& path, int width, int height);

/// A text file of projection matrices in image order: 12 numbers per camera, row-major,
/// either on one line or on three lines of 4; `#` starts a comment, blank lines are ignored.
/// Each P is decomposed (Camera::fromProjectionMatrix) into K, R, t; cameras have no names.
CameraSet readProjectionMatrices(const std::string& path, int width, int height);

/// The project's cameras.json. `units`, when given, receives the file's world unit ("m").
CameraSet readCamerasJson(const std::string& path, std::string* units = nullptr);

/// Any of the three, chosen by detectCameraFileFormat(). `width`, `height` are used only by
/// the formats that do not store the image size (InputError when those need them and they
/// are <= 0).
CameraSet readCameras(const std::string& path, int width = 0, int height = 0);

/// The cameras.json document for `cameras`; `units` names the world unit.
nlohmann::json camerasToJson(const CameraSet& cameras, const std::string& units = "m");
/// Parses a cameras.json document; `source` names it in error messages.
CameraSet camerasFromJson(const nlohmann::json& doc, const std::string& source, std::string* units = nullptr);

/// Writes cameras.json atomically (full double precision, so a read gives the same numbers).
void writeCamerasJson(const std::string& path, const CameraSet& cameras, const std::string& units = "m");

/// Writes a Middlebury `_par.txt` atomically, 17 significant digits. The name column is the
/// camera's name, with `image_extension` appended when the name has no extension (unnamed
/// cameras become "view0001" ...). InputError when a camera has distortion, which the format
/// cannot hold.
void writeMiddleburyPar(const std::string& path, const CameraSet& cameras,
                        const std::string& image_extension = ".png");

/// One view of a multi-view set: a camera and the part of an image it sees. Ordinary cameras
/// see a whole image of their own; virtual views are rectangular regions of one image, each
/// with its own camera (the peg-in-hole paper's mirror rig: one camera sees the scene through
/// four mirror faces as four views in one image).
///
/// Every view's camera works in the pixel coordinates of the WHOLE image it belongs to (Camera
/// convention: (0,0) is the centre of the top-left pixel), so a virtual view's camera has the
/// full image's width and height and its principal point may lie outside its region; `region`
/// only says which pixels belong to the view.
struct View {
  std::string name;   ///< the camera's name ("" when the file gives none)
  Camera camera;      ///< pixel coordinates of the whole image
  std::string image;  ///< base name of the image (no folder, no extension); "" = match by name/order
  /// Pixels of the image that belong to the view; empty (0x0) means the whole image.
  cv::Rect region;
  /// The region, or the whole image when none is given.
  cv::Rect effectiveRegion() const;
};

/// Reads cameras.json with the two optional fields of each camera, `image` (the base name or
/// file name of the image the view is in) and `region` ({"x","y","width","height"}, pixels,
/// the top-left pixel of the region and its size); files without them are ordinary
/// cameras.json files (one image per camera, whole image). InputError naming the file and the
/// camera when `image` is not a non-empty string or a region is not four integers with
/// positive size inside the camera's width x height.
std::vector<View> readViews(const std::string& cameras_json, std::string* units = nullptr);
/// The same from a parsed document; `source` names it in error messages.
std::vector<View> viewsFromJson(const nlohmann::json& doc, const std::string& source,
                                std::string* units = nullptr);

/// Writes views as cameras.json with their `image` and `region` fields (atomically).
void writeViews(const std::string& path, const std::vector<View>& views, const std::string& units = "m");

}  // namespace vdbscan
