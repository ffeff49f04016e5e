// CT phantom: a closed reference mesh -> the volume a CT scanner would reconstruct, with
// partial-volume integration over each voxel's footprint, the slice profile of a thick slice,
// an in-plane point-spread blur, noise and the part's tilt against the scan axis (the CT
// accuracy paper scans its test part at 0 and 45 degrees).
//
// Conventions
// - Scanner frame = world frame of the mesh after the tilt: slices are planes z = const, the
//   scan axis is z, x runs along a row (column index i), y down the rows (row index j). The
//   part is rotated by tilt_deg about the scanner x axis through its volume centroid:
//   point_in_scan = scan_from_part * point_in_part (reported in the summary).
// - Sample (i, j, k) sits at world origin + (i dx, j dy, k dz), the index convention of
//   readVolume() (io/volume_io.h); the origin is a multiple of the spacing on each axis, so the
//   sample lattice is fixed in the world and does not move with the part's bounds.
// - Its value is background + (material - background) * c + noise, where c in [0, 1] is the
//   fraction of the footprint inside the mesh, the footprint being the pixel (dx by dy) times
//   the slice profile (a box of slice_thickness centred on the slice plane; a point when 0),
//   then blurred in-plane by a Gaussian of blur_sigma (ct/filters.h's gaussianKernel) and
//   Gaussian noise of noise_sigma added.
// - The coverage is exact along x (each sub-sample row is cut by the mesh at its exact
//   crossings, found by scan-converting the triangles onto the (y, z) plane with a watertight
//   edge rule) and sampled by the midpoint rule across y (`subsamples` rows per pixel) and
//   across the slice profile (`slice_subsamples`): a face perpendicular to y or z is placed to
//   within dy / (2 subsamples), resp. slice_thickness / (2 slice_subsamples).
// - Stored like readVolume() with VolumeReadOptions::background = grid_background (default
//   background_value): a FloatGrid named grid_name, "density" by default (fog volume,
//   background = that value) whose samples <= it are not stored; every other sample is an
//   active voxel. The caller registers it in a Workspace when it saves one.
#pragma once

#include <openvdb/openvdb.h>

#include <Eigen/Geometry>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/io/volume_io.h"

namespace vdbscan {

struct CtPhantomOptions {
  openvdb::Vec3d spacing{0.205e-3, 0.205e-3,
                         1.0e-3};  ///< pixel x, y and slice step z, world units (mesh units)
  double slice_thickness =
      1.5e-3;               ///< width of the slice profile along z, world units (>= 0; 0 = a point sample)
  double blur_sigma = 0.0;  ///< in-plane Gaussian point-spread sigma, world units
  double tilt_deg =
      0.0;  ///< part rotated by this about the scanner x axis (through its centroid) before scanning
  double background_value = 0.0;   ///< value of empty space (air)
  double material_value = 1000.0;  ///< value of fully covered voxels (> background_value)
  double noise_sigma = 0.0;        ///< Gaussian noise, value units
  double margin = 2.0e-3;          ///< air around the part's bounds, world units
  std::uint64_t seed = 1;          ///< noise seed; the noise of slice k depends on (seed, k) only
  Parallelism parallelism;         ///< slices in parallel; 1 thread gives the same grid
  /// Sub-sample rows per pixel across y (1..256); x is integrated exactly.
  int subsamples = 16;
  /// Sub-samples across the slice profile (1..1024); unused when slice_thickness is 0.
  int slice_subsamples = 32;
  /// Name of the returned grid.
  std::string grid_name = "density";
  /// Samples <= this are not stored and the grid's background is this value, as readVolume()
  /// with VolumeReadOptions::background = grid_background. Default: background_value (air
  /// sparse; with noise about half the air samples fall below it). Set it lower, e.g.
  /// background_value - 6 noise_sigma, to keep the air's noise (a NRRD written from the grid
  /// then holds it).
  std::optional<double> grid_background;
  /// A scanner's padding outside its circular field of view: when set, every sample of a slice
  /// outside the circle inscribed in the slice's extent (centred on it, diameter the smaller of
  /// nx dx and ny dy) is this value exactly (no noise), as scanners store the region they do not
  /// reconstruct; the margin must leave the part inside the circle. Must be below
  /// background_value. The grid background then defaults to fov_padding - 1, so that the
  /// padding is stored as a raw reader with no background would store it.
  std::optional<double> fov_padding;

  /// Throws InputError naming the bad field.
  void validate() const;
  /// Every field but the parallelism, by its name (spacing as [x, y, z]; grid_background and
  /// fov_padding only when set).
  nlohmann::json toJson() const;
};

struct CtPhantomSummary {
  openvdb::Coord dims{0, 0, 0};                                      ///< samples along x, y, z
  openvdb::Vec3d origin{0.0, 0.0, 0.0};                              ///< world position of sample (0,0,0)
  Eigen::Isometry3d scan_from_part = Eigen::Isometry3d::Identity();  ///< the tilt applied
  double part_volume = 0.0;  ///< enclosed volume of the mesh, world units^3
  /// Sum of the coverage c over all samples times the voxel volume: equals part_volume up to
  /// the sub-sampling error (blur and the profile preserve the sum), world units^3.
  double coverage_volume = 0.0;
  std::size_t active_voxels = 0;
  double seconds = 0.0;

  /// One line: dims, spacing-independent counts, volumes, time.
  std::string briefReport() const;
  /// dims, origin, scan_from_part (4 x 4 rows), part_volume, coverage_volume, active_voxels,
  /// seconds.
  nlohmann::json toJson() const;
};

/// Scans the closed mesh `part` (triangles and/or quads, outward or inward faces) as described
/// in the file comment: the FloatGrid exactly as readVolume() would make it (transform =
/// spacing and origin, background as VolumeReadOptions::background = grid_background would
/// give). Throws InputError for invalid options, an empty mesh, or a mesh that is not closed (a
/// row of the scan enters it and never leaves); Cancelled via `progress` (checked once per
/// slice).
openvdb::FloatGrid::Ptr makeCtPhantom(const Mesh& part, const CtPhantomOptions& options = {},
                                      CtPhantomSummary* summary = nullptr, Progress* progress = nullptr);

/// A large analytic phantom written slice by slice, for the streaming tests and benchmarks
/// (docs/scaling.md): a spherical shell (outer radius 0.45 of the smallest side, inner 0.27)
/// with a tunnel of radius 0.07 along x through it and a ball of radius 0.14 at the centre,
/// blurred by a Gaussian point spread of `blur_voxels` (coverage 0.5 erfc(d / (sqrt(2) sigma))
/// of the signed distance d in voxels), plus deterministic noise (a hash of the sample index:
/// the same volume on every run and machine). Never holds more than one slice.
struct StreamPhantomOptions {
  openvdb::Coord dims{64, 64, 64};
  openvdb::Vec3d spacing{1.0, 1.0, 1.0};  ///< written to the NRRD header (raw: the reader's --spacing)
  double air = 0.0, material = 1000.0;    ///< values of empty and full samples
  double noise = 20.0;                    ///< noise amplitude (uniform, +- noise), value units
  double blur_voxels = 0.8;               ///< point-spread sigma, voxels
  SampleType type = SampleType::Int16;    ///< integers rounded and clamped
  /// NRRD only: gzip encoding instead of raw.
  bool gzip = false;
  /// Throws InputError naming the bad field.
  void validate() const;
};

/// Writes the phantom to `path`: headerless little-endian raw, or a NRRD with attached header
/// when `path` ends in .nrrd. Written atomically; Cancelled via `progress` once per slice.
/// Throws InputError for invalid options, IoError when the file cannot be written.
void writeStreamPhantom(const std::string& path, const StreamPhantomOptions& options,
                        Progress* progress = nullptr);

}  // namespace vdbscan
