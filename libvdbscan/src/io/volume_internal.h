// Private to the CT volume readers (volume_io.cc, dicom_io.cc, image_stack_io.cc): sample
// decoding, the slice-by-slice sink into a sparse grid, the grid's transform. The file helpers
// (extensions, listing a folder, number parsing) are io_internal.h's.
#pragma once

#include <openvdb/openvdb.h>

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "vdbscan/io/volume_io.h"

namespace vdbscan::io_internal {

/// Lowest value of `type` as a double (float: lowest finite float).
double typeFloor(SampleType type);

/// Decodes `count` samples of `type` / `order` from `bytes` into `out`, as slope * v + intercept.
void decodeSamples(const unsigned char* bytes, std::size_t count, SampleType type, ByteOrder order,
                   double slope, double intercept, float* out);

/// Receives the slices of a volume in order and keeps the samples above the background.
class SliceSink {
 public:
  SliceSink(const openvdb::Coord& dims, double background);
  /// Stores slice `k` (dims.x * dims.y values, x fastest).
  void addSlice(int k, const float* values);
  openvdb::FloatGrid::Ptr grid() const { return grid_; }
  double minValue() const { return min_; }
  double maxValue() const { return max_; }

 private:
  openvdb::Coord dims_;
  float background_;
  openvdb::FloatGrid::Ptr grid_;
  openvdb::FloatGrid::Accessor acc_;
  double min_, max_;
};

/// `grid` named `name`, a fog volume, with the voxel steps `axes` (world vector per index step
/// along i, j, k) and `origin` (world position of sample (0,0,0)) as its transform.
openvdb::FloatGrid::Ptr finishVolumeGrid(openvdb::FloatGrid::Ptr grid, const std::string& name,
                                         const std::array<openvdb::Vec3d, 3>& axes,
                                         const openvdb::Vec3d& origin);

/// Every slice of `reader` into a sparse grid named `name` (the readers' background rule);
/// `summary` gets the reader's info with the range of the samples (volume_io.cc).
openvdb::FloatGrid::Ptr readAllSlices(VolumeSliceReader& reader, const std::string& name,
                                      VolumeSummary* summary, Progress* progress);

/// The slice readers of DICOM series and image stacks (dicom_io.cc, image_stack_io.cc).
std::unique_ptr<VolumeSliceReader> openDicomSlices(const std::string& folder,
                                                   const VolumeReadOptions& options);
std::unique_ptr<VolumeSliceReader> openImageStackSlices(const std::string& path,
                                                        const VolumeReadOptions& options);

/// DICOM series in `folder` (dicom_io.cc).
openvdb::FloatGrid::Ptr readDicomSeries(const std::string& folder, const VolumeReadOptions& options,
                                        VolumeSummary* summary, Progress* progress);

/// PNG / TIFF slices (image_stack_io.cc).
openvdb::FloatGrid::Ptr readImageStack(const std::string& path, const VolumeReadOptions& options,
                                       VolumeSummary* summary, Progress* progress);

}  // namespace vdbscan::io_internal
