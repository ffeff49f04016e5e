// The flags `ct` and `inspect --ct` share: the CT volume (format, raw layout, spacing, origin,
// background), the filters applied before the histogram, the threshold and the mesher. Flags
// bind to the library's Options, so their defaults are the library's; the functions below
// check what CLI11 cannot and hand the Options over, validated.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "command.h"
#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/ct/ct_surface.h"
#include "vdbscan/ct/filters.h"
#include "vdbscan/io/volume_io.h"

namespace vdbscan::cli {

struct CtFlags {
  // The volume.
  VolumeReadOptions read;
  std::string raw_type = RawLayout{}.typeName();  ///< parsed only for raw input
  CLI::Option* raw_dims = nullptr;
  CLI::Option* spacing = nullptr;
  CLI::Option* origin = nullptr;
  // The filters: each runs when its flag is given with a value other than its "off" value.
  DownsampleOptions downsample;
  QuantizeOptions quantize;
  MedianFilterOptions median;
  DiffusionOptions diffusion;
  GaussianFilterOptions gaussian;
  std::vector<double> bits_range;
  CLI::Option* downsample_flag = nullptr;
  CLI::Option* bits_flag = nullptr;
  CLI::Option* median_flag = nullptr;
  CLI::Option* diffusion_flag = nullptr;
  CLI::Option* gaussian_flag = nullptr;
  // The threshold and the surface.
  CtSurfaceOptions surface;
  std::string threshold = toString(ThresholdOptions{}.method);
};

/// VOLUME's flags: --format, --raw-dims, --raw-type, --spacing, --origin, --header-bytes,
/// --background. `prefix` starts each help text (e.g. "--ct: ").
void addCtVolumeFlags(CLI::App& app, CtFlags& flags, const std::string& prefix = "");
/// --downsample, --bits, --bits-range, --median, --diffusion, --kappa, --gaussian.
void addCtFilterFlags(CLI::App& app, CtFlags& flags);
/// --threshold, --bins, --reference-volume, --sharp.
void addCtThresholdFlags(CLI::App& app, CtFlags& flags, const std::string& prefix = "");
/// --mesher, --triangles, --no-normals.
void addCtMesherFlags(CLI::App& app, CtFlags& flags);

/// True for raw input: --format raw, or --format auto with --raw-dims.
bool isRawInput(const CtFlags& flags);
/// The read options, validated; InputError for raw input without --raw-dims, a bad
/// --raw-type, --header-bytes without raw input.
VolumeReadOptions volumeReadOptions(const CtFlags& flags);
/// After reading `path`: InputError when --spacing or --origin were given for a format that
/// carries its own (NRRD, DICOM).
void checkSpacingFlags(const CtFlags& flags, const std::string& path, const VolumeSummary& summary);
/// The filter chain of the flags given, validated, on `parallelism`.
CtFilterOptions filterOptions(const CtFlags& flags, const Parallelism& parallelism);
/// The surface options with --threshold parsed, on `parallelism` (not validated: a caller
/// may still fill in the reference volume).
CtSurfaceOptions surfaceOptions(const CtFlags& flags, const Parallelism& parallelism);
/// The report's "parameters" the flags make: threshold, reference_volume (when given), sharp,
/// triangles, mesher, filters, and raw_dims, raw_type for raw input.
nlohmann::json ctParameters(const CtFlags& flags);

}  // namespace vdbscan::cli
