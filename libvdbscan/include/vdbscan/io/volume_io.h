// CT volume readers: headerless raw (one file or a numbered stack of slice files), NRRD
// (attached or detached header; raw or gzip encoding), DICOM series (GDCM) and PNG / TIFF
// image stacks (OpenCV, 8/16-bit, one file per slice or multi-page TIFF), each into one
// FloatGrid (named "density" by default) with the scan's spacing in its transform; the caller
// registers it in a Workspace when it saves one. Writers: headerless raw and NRRD.
//
// Conventions
// - Index space: sample (i, j, k) is column i, row j of slice k (x fastest in the file), at
//   index point (i, j, k). World = origin + i * axis_i + j * axis_j + k * axis_k, where the
//   axes are the voxel steps in world units (raw: diagonal, from the spacing option; NRRD:
//   `space directions` or `spacings`; DICOM: orientation times pixel spacing and the slice
//   step). Nothing is resampled: anisotropic slices keep their spacing.
// - Units of the values: as stored, with the DICOM RescaleSlope / RescaleIntercept applied
//   (Hounsfield units for CT). Values are stored as float: integers beyond 2^24 lose precision.
// - Sparse air: a sample whose value is <= the background value is not stored; it reads as
//   the grid's background value (= that background value), inactive. Every other sample is
//   an active voxel. The background is VolumeReadOptions::background when set; otherwise the
//   DICOM PixelPaddingValue when every slice declares the same one; otherwise the lowest value
//   of the sample type (float: the lowest finite float), so that nothing but samples at that
//   floor is dropped. Set it to the scanner's padding (outside the field of view) or to just
//   above the air value to keep air sparse.
// - Streaming: files are read one slice at a time (VolumeSliceReader); no more than one slice
//   is ever held as a dense array, so memory grows with the stored (non-background) voxels
//   only. Volumes larger than memory are meshed slab by slab (ct/ct_stream.h).
//
// - Memory: every size product is checked for overflow and the dense slice buffers against
//   the memory budget (core/memory.h, --max-memory) before they are allocated; a refusal is
//   an InputError giving the size needed.
//
// Errors: IoError when a file cannot be opened or read; InputError naming the file for a
// truncated file, a size that does not match the dimensions, mixed slice sizes, a malformed
// header (NRRD: with its line), an inconsistent DICOM series (mixed sizes, orientations or
// sample formats, duplicate positions, uneven slice spacing i.e. a missing slice).
#pragma once

#include <openvdb/openvdb.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/progress.h"

namespace vdbscan {

/// Sample type of a raw or NRRD file.
enum class SampleType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

/// "int8", "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64".
template <>
struct EnumNames<SampleType> {
  static constexpr const char* what = "sample type";
  static constexpr std::pair<SampleType, const char*> table[] = {
      {SampleType::Int8, "int8"},       {SampleType::UInt8, "uint8"},    {SampleType::Int16, "int16"},
      {SampleType::UInt16, "uint16"},   {SampleType::Int32, "int32"},    {SampleType::UInt32, "uint32"},
      {SampleType::Float32, "float32"}, {SampleType::Float64, "float64"}};
};

/// Byte order of multi-byte samples.
enum class ByteOrder { Little, Big };

/// "le", "be": the suffixes of a raw type name ("int16be").
template <>
struct EnumNames<ByteOrder> {
  static constexpr const char* what = "byte order";
  static constexpr std::pair<ByteOrder, const char*> table[] = {{ByteOrder::Little, "le"},
                                                                {ByteOrder::Big, "be"}};
};

/// Bytes per sample of `type`.
std::size_t sampleBytes(SampleType type);

/// Layout of a headerless raw volume.
struct RawLayout {
  openvdb::Coord dims{0, 0, 0};  ///< samples along x (columns), y (rows), z (slices); > 0
  SampleType type = SampleType::Int16;
  ByteOrder order = ByteOrder::Little;
  openvdb::Vec3d spacing{1.0, 1.0, 1.0};  ///< voxel size per axis, world units; > 0
  openvdb::Vec3d origin{0.0, 0.0, 0.0};   ///< world position of sample (0,0,0)
  /// Bytes skipped at the start of each file (a vendor header). The rest of the file must be
  /// exactly the samples: a single file holds dims.z slices, a stack file one slice.
  std::size_t header_bytes = 0;

  /// Sets type and order from a raw type name: a SampleType name with an optional ByteOrder
  /// suffix, "le" (the default) or "be": "int16be", "uint16le", "uint8", "float32". Throws
  /// InputError naming the text and the choices.
  void setType(const std::string& raw_type);
  /// The raw type name of type and order ("int16le"; one-byte types without a suffix).
  std::string typeName() const;

  /// Throws InputError naming the bad field.
  void validate() const;
};

/// File formats readVolume() knows.
enum class VolumeFormat {
  /// .nrrd / .nhdr -> Nrrd; raw dims given -> Raw; .png / .tif / .tiff, or a folder holding
  /// such images -> ImageStack; another folder -> Dicom.
  Auto,
  Raw,  ///< headerless: one file, a folder of numbered slice files, or the first of them
  Nrrd,
  Dicom,  ///< a folder holding one DICOM series (other files in it are skipped)
  /// 8/16-bit greyscale images (OpenCV): a folder of .png / .tif / .tiff slices (numeric order
  /// of the number their names end in, else alphabetical), one multi-page .tif / .tiff, or one
  /// .png. Spacing and origin from RawLayout::spacing / origin.
  ImageStack,
};

/// "auto", "raw", "nrrd", "dicom", "image".
template <>
struct EnumNames<VolumeFormat> {
  static constexpr const char* what = "volume format";
  static constexpr std::pair<VolumeFormat, const char*> table[] = {{VolumeFormat::Auto, "auto"},
                                                                   {VolumeFormat::Raw, "raw"},
                                                                   {VolumeFormat::Nrrd, "nrrd"},
                                                                   {VolumeFormat::Dicom, "dicom"},
                                                                   {VolumeFormat::ImageStack, "image"}};
};

struct VolumeReadOptions {
  VolumeFormat format = VolumeFormat::Auto;
  /// Layout for raw input (required then: dims, type, order, spacing). Auto picks Raw when
  /// raw.dims is set.
  RawLayout raw;
  /// Samples <= this value are inactive background (see the file comment for the default).
  std::optional<double> background;
  /// Name of the returned grid.
  std::string grid_name = "density";
  /// NRRD `data file:` may be an absolute path. Off by default: detached data is read relative
  /// to the header's folder, so that a header from elsewhere cannot make the reader open an
  /// arbitrary file of the machine.
  bool allow_absolute_data_file = false;

  /// Throws InputError naming the bad field.
  void validate() const;
};

/// What readVolume() read.
struct VolumeSummary {
  std::string format;       ///< "raw", "raw stack", "nrrd", "dicom", "image stack"
  std::string sample_type;  ///< as stored in the file(s), e.g. "int16"
  openvdb::Coord dims{0, 0, 0};
  openvdb::Vec3d spacing{0.0, 0.0, 0.0};  ///< world units per voxel along i, j, k
  openvdb::Vec3d origin{0.0, 0.0, 0.0};   ///< world position of sample (0,0,0)
  std::size_t files = 0;                  ///< files read
  std::size_t skipped_files = 0;          ///< DICOM folder: files that are not DICOM
  double background = 0.0;                ///< the background value used
  double min_value = 0.0;                 ///< over every sample, after rescaling
  double max_value = 0.0;
  std::size_t active_voxels = 0;  ///< samples above the background
  double rescale_slope = 1.0;     ///< DICOM (1 for other formats)
  double rescale_intercept = 0.0;
  double seconds = 0.0;

  /// One line: format, dims, spacing, range, active voxels, time.
  std::string briefReport() const;
  /// format, sample_type, dims, spacing, origin, files, skipped_files, background, min, max,
  /// active_voxels, rescale_slope, rescale_intercept, seconds.
  nlohmann::json toJson() const;
};

/// Reads a CT volume: a FloatGrid named options.grid_name (its grid class fog volume, its
/// background the background value), with the transform described in the file comment. Raw
/// stacks: the files of the folder (or the siblings of the given file) whose names end in a
/// number and share the given file's prefix, in numeric order ("CThead.1" .. "CThead.113");
/// their count must equal raw.dims.z. DICOM: sorted by ImagePositionPatient along the slice
/// normal; spacing from PixelSpacing and the positions. Throws InputError / IoError as
/// described above, Cancelled via `progress` (once per slice).
openvdb::FloatGrid::Ptr readVolume(const std::string& path, const VolumeReadOptions& options = {},
                                   VolumeSummary* summary = nullptr, Progress* progress = nullptr);

/// A volume opened for reading one slice at a time (streaming, docs/scaling.md): the header
/// is parsed and every size and the slice buffers are checked when it is opened, exactly as
/// readVolume() does (the same errors); slices are then read in increasing order. readVolume()
/// reads every format through it: raw (one file or a stack), NRRD (raw and gzip encodings),
/// DICOM series, PNG / TIFF stacks.
class VolumeSliceReader {
 public:
  virtual ~VolumeSliceReader() = default;
  /// What is known before any sample is read: format, sample_type (DICOM: once a slice was
  /// read), dims, spacing, origin, files, background (the value readVolume() would use); min,
  /// max and active voxels stay 0.
  const VolumeSummary& info() const { return info_; }
  /// Voxel steps (world vector per index step along i, j, k) and the world position of sample
  /// (0,0,0), as in the grid readVolume() returns.
  const std::array<openvdb::Vec3d, 3>& axes() const { return axes_; }
  const openvdb::Vec3d& origin() const { return origin_; }
  /// Reads slice `k` (0 <= k < dims.z, not below a slice read before) into `out`: dims.x *
  /// dims.y values, x fastest, as readVolume() stores them (NaN and inf included: the caller
  /// drops them). Throws InputError / IoError naming the file.
  virtual void readSlice(int k, float* out) = 0;
  /// Sample bytes read so far, as stored (uncompressed for gzip NRRD; skipped slices not
  /// counted).
  std::uint64_t bytesRead() const { return bytes_read_; }
  /// An empty grid (no voxel) with the volume's transform, background, class and `name`.
  openvdb::FloatGrid::Ptr makeGrid(const std::string& name) const;

 protected:
  VolumeSummary info_;
  std::array<openvdb::Vec3d, 3> axes_{};
  openvdb::Vec3d origin_{0.0, 0.0, 0.0};
  std::uint64_t bytes_read_ = 0;
};

/// Opens `path` for slice-by-slice reading with `options` (format detection as readVolume()).
/// Throws what readVolume() throws for a bad header.
std::unique_ptr<VolumeSliceReader> openVolumeSlices(const std::string& path,
                                                    const VolumeReadOptions& options = {});

/// The format readVolume() reads `path` as with `options` (never Auto). Throws IoError when the
/// path does not exist, InputError when the format cannot be told.
VolumeFormat detectVolumeFormat(const std::string& path, const VolumeReadOptions& options = {});

/// Writes `values` (x fastest, dims.x * dims.y * dims.z samples, converted to `type` with
/// rounding and clamping for integer types) as a headerless raw file. For tests and for
/// exchanging volumes with other tools. Throws InputError for a size mismatch, IoError when
/// the file cannot be written.
void writeRawVolume(const std::string& path, const float* values, const openvdb::Coord& dims, SampleType type,
                    ByteOrder order);

/// Writes samples (0,0,0) .. dims - 1 of `grid` (inactive samples as the grid's background) as
/// a NRRD file with attached header: `type` (integers rounded and clamped), little-endian, raw
/// encoding, `space directions` / `space origin` from the grid's transform (its linear part
/// and the world position of index (0,0,0)), so that readVolume() reads the same samples and
/// transform back. Streams one slice at a time; written atomically. Throws InputError for
/// non-positive dims or a non-linear transform, IoError when the file cannot be written.
void writeNrrdVolume(const std::string& path, const openvdb::FloatGrid& grid, const openvdb::Coord& dims,
                     SampleType type = SampleType::Float32, Progress* progress = nullptr);

}  // namespace vdbscan
