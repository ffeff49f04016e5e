// Calibration files: OpenCV FileStorage (`.yml`, `.yaml`, `.xml`) with the field names of
// OpenCV's calibration samples and of cv::stereoCalibrate, so that OpenCV programs read what
// vdbscan writes and the other way round; intrinsics from any of the camera files the project
// reads; and the image-pair lists of OpenCV's stereo sample. Formats: docs/formats.md.
//
// Units: pixels for intrinsics; the board's unit (the square size's, mm) for translations;
// rotation vectors in radians. Errors: IoError when a file cannot be read or written,
// InputError naming the file when its content is not what the format says.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/geometry/camera.h"

namespace vdbscan {

/// The formats a camera set or a calibration is written in, chosen by the file name (any case).
enum class CalibrationFileFormat {
  CamerasJson,    ///< `*.json`: the project's cameras.json (io/camera_io.h)
  MiddleburyPar,  ///< `*_par.txt`
  OpenCvYaml,     ///< `*.yml`, `*.yaml`
  OpenCvXml,      ///< `*.xml`
  Unknown         ///< anything else
};
CalibrationFileFormat calibrationFileFormat(const std::string& path);

/// K and the five distortion coefficients (k1 k2 p1 p2 k3) of `camera` as OpenCV matrices
/// (3x3 and 5x1, CV_64F).
cv::Mat cvCameraMatrix(const Camera& camera);
cv::Mat cvDistortion(const Camera& camera);

/// One camera's calibration, as OpenCV's calibration sample stores it.
struct OpenCvCalibration {
  Camera camera;  ///< camera_matrix, distortion_coefficients, image_width, image_height (pose ignored)
  int board_width = 0, board_height = 0;  ///< inner corners
  double square_size = 0;                 ///< board units (mm)
  /// intrinsics_std_deviations: fx fy cx cy (px), k1 k2 p1 p2 k3.
  std::array<double, 9> intrinsics_sigma{};
  double avg_reprojection_error = 0;              ///< px
  double residual_std_x = 0, residual_std_y = 0;  ///< px
  /// extrinsic_parameters: one row per view, rotation vector (rad) then translation (board
  /// units), OpenCV's layout; not written when empty.
  std::vector<Eigen::Matrix<double, 6, 1>> extrinsics;
  std::vector<std::string> camera_names;  ///< one per camera of the set
};

/// Writes `calibration` atomically as YAML or XML, by the name's extension; InputError for
/// another extension.
void writeOpenCvCalibration(const std::string& path, const OpenCvCalibration& calibration);

/// A stereo rig's calibration, with the names of OpenCV's stereo sample and cv::stereoCalibrate.
struct OpenCvStereoCalibration {
  Camera left, right;  ///< M1 D1, M2 D2; image_width, image_height are the left camera's
  int board_width = 0, board_height = 0;
  double square_size = 0;
  Eigen::Isometry3d right_from_left = Eigen::Isometry3d::Identity();  ///< R, T
  Eigen::Matrix3d E = Eigen::Matrix3d::Zero(), F = Eigen::Matrix3d::Zero();
  double rms = 0;  ///< px
  int pairs = 0;
  std::array<double, 9> left_sigma{}, right_sigma{};  ///< M1_D1_std_deviations, M2_D2_std_deviations
  /// rvec_T_std_deviations: rotation vector (rad), translation (board units).
  Eigen::Matrix<double, 6, 1> right_from_left_sigma = Eigen::Matrix<double, 6, 1>::Zero();
};

/// Writes `calibration` atomically as YAML or XML, by the name's extension; InputError for
/// another extension.
void writeOpenCvStereoCalibration(const std::string& path, const OpenCvStereoCalibration& calibration);

/// Intrinsics (K, distortion, image size; identity pose) from an OpenCV FileStorage file with
/// camera_matrix, distortion_coefficients (4, 5 or more; only the first five are used) and
/// image_width / image_height, as writeOpenCvCalibration() and OpenCV's calibration sample
/// write them. InputError when a field is missing.
Camera readOpenCvIntrinsics(const std::string& path);

/// Intrinsics from a camera file, by its name: the first camera of a camera set (`.json`), an
/// OpenCV FileStorage file (`.yml`, `.yaml`, `.xml`), or the Caltech toolbox's text (`.txt`,
/// io/laser_io.h's readBouguetIntrinsics; the file has no image size, so `image_size` must be
/// given, and `one_based` removes the toolbox's one-based principal point). IoError when the
/// file does not exist, InputError for another extension or a `.txt` without an image size.
Camera readIntrinsics(const std::string& path, cv::Size image_size = {}, bool one_based = false);

/// Reads an image-pair list as OpenCV's stereo sample takes it (`stereo_calib.xml`: a
/// FileStorage `.xml`/`.yml`/`.yaml` with a sequence `imagelist` of left, right, left, right,
/// ... names). Relative names are taken relative to the list's folder. IoError when
/// unreadable, InputError when `imagelist` is missing, empty or of odd length.
std::vector<std::pair<std::string, std::string>> readStereoImageList(const std::string& path);

}  // namespace vdbscan
