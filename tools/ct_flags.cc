#include "ct_flags.h"

#include <sstream>

#include "vdbscan/core/error.h"

namespace vdbscan::cli {

namespace {

openvdb::Vec3d vec3(const std::vector<double>& v) { return openvdb::Vec3d(v[0], v[1], v[2]); }

/// "1,1,2"
std::string text(const openvdb::Vec3d& v) {
  std::ostringstream os;
  os << v[0] << "," << v[1] << "," << v[2];
  return os.str();
}

/// Given on the command line.
bool given(const CLI::Option* option) { return option && option->count() > 0; }

/// A flag X,Y,Z setting `target`.
CLI::Option* addVec3Flag(CLI::App& app, const std::string& name, openvdb::Vec3d& target,
                         const std::string& help) {
  return app
      .add_option_function<std::vector<double>>(
          name, [&target](const std::vector<double>& v) { target = vec3(v); }, help)
      ->delimiter(',')
      ->expected(3);
}

}  // namespace

void addCtVolumeFlags(CLI::App& app, CtFlags& f, const std::string& prefix) {
  addEnumOption(app, "--format", f.read.format,
                prefix + "auto | raw | nrrd | dicom | image (PNG / TIFF stack)");
  auto setDims = [&f](const std::vector<int>& d) { f.read.raw.dims = openvdb::Coord(d[0], d[1], d[2]); };
  f.raw_dims = app.add_option_function<std::vector<int>>(
                      "--raw-dims", setDims, prefix + "Raw input: samples X,Y,Z (columns, rows, slices)")
                   ->delimiter(',')
                   ->expected(3)
                   ->check(CLI::Range(1, 1 << 30).description(""));
  app.add_option("--raw-type", f.raw_type,
                 prefix + "Raw input: " + enumNameList<SampleType>() + ", with " +
                     toString(ByteOrder::Little) + " (default) or " + toString(ByteOrder::Big) +
                     " appended, e.g. int16be")
      ->capture_default_str();
  const RawLayout defaults;
  f.spacing = addVec3Flag(app, "--spacing", f.read.raw.spacing,
                          prefix + "Raw and image stacks: voxel size SX,SY,SZ in world units (default " +
                              text(defaults.spacing) + ")");
  f.origin = addVec3Flag(app, "--origin", f.read.raw.origin,
                         prefix + "Raw and image stacks: world position of sample (0,0,0) (default " +
                             text(defaults.origin) + ")");
  app.add_option("--header-bytes", f.read.raw.header_bytes,
                 prefix + "Raw input: bytes to skip at the start of each file");
  app.add_option(
      "--background", f.read.background,
      prefix +
          "Samples <= this value are air/padding, left sparse (default: the DICOM padding value, else "
          "the lowest value of the sample type)");
  app.add_flag("--allow-absolute-data-file", f.read.allow_absolute_data_file,
               prefix + "NRRD: accept an absolute 'data file:' path (default: relative to the header only)");
}

void addCtFilterFlags(CLI::App& app, CtFlags& f) {
  f.downsample_flag = app.add_option("--downsample", f.downsample.factor,
                                     "In-plane under-sampling factor (2: 512 -> 256; default 1: none)");
  f.bits_flag = app.add_option("--bits", f.quantize.bits,
                               "Intensity under-sampling: values onto 2^B levels (8: 12 -> 8 bits)");
  app.add_option("--bits-range", f.bits_range, "Value range LO,HI the --bits levels span (default: min..max)")
      ->delimiter(',')
      ->expected(2);
  f.median_flag =
      app.add_option("--median", f.median.radius, "2-D median per slice of radius R pixels (1 = 3 x 3)");
  f.diffusion_flag = app.add_option("--diffusion", f.diffusion.iterations,
                                    "Perona-Malik anisotropic diffusion, N iterations");
  app.add_option("--kappa", f.diffusion.kappa, "Diffusion edge scale, value units per smallest voxel step")
      ->capture_default_str();
  f.gaussian_flag = app.add_option("--gaussian", f.gaussian.sigma, "Gaussian filter sigma, world units");
}

void addCtThresholdFlags(CLI::App& app, CtFlags& f, const std::string& prefix) {
  app.add_option("--threshold", f.threshold,
                 prefix + "otsu | mpm | vpm | iso50 | a value in the volume's units")
      ->capture_default_str();
  app.add_option("--bins", f.surface.histogram.bins,
                 prefix + "Histogram bins (default: one per integer for integer data, else 1024)");
  app.add_option("--reference-volume", f.surface.threshold.reference_volume,
                 prefix + "Reference volume for vpm, world units^3");
  app.add_flag("--sharp", f.surface.sharp_features,
               prefix + "Sharp features: QEF vertex placement (keeps machined edges and corners)");
}

void addCtMesherFlags(CLI::App& app, CtFlags& f) {
  addEnumOption(app, "--mesher", f.surface.mesher,
                "dmc (dual marching cubes) or mc (classic marching cubes, face-mean disambiguation)");
  app.add_flag("--triangles", f.surface.triangles, "Write triangles instead of quads");
  app.add_flag_callback(
      "--no-normals", [&f] { f.surface.normals = false; }, "Do not compute vertex normals");
}

bool isRawInput(const CtFlags& f) {
  return f.read.format == VolumeFormat::Raw || (f.read.format == VolumeFormat::Auto && given(f.raw_dims));
}

VolumeReadOptions volumeReadOptions(const CtFlags& f) {
  VolumeReadOptions ro = f.read;
  if (isRawInput(f)) {
    if (!given(f.raw_dims)) throw InputError("raw input needs --raw-dims X,Y,Z");
    ro.raw.setType(f.raw_type);
  } else if (ro.raw.header_bytes) {
    throw InputError("--header-bytes describes raw input (give --raw-dims)");
  }
  ro.validate();
  return ro;
}

void checkSpacingFlags(const CtFlags& f, const std::string& path, const VolumeSummary& vs) {
  if ((vs.format == "nrrd" || vs.format == "dicom") && (given(f.spacing) || given(f.origin))) {
    throw InputError(path + ": --spacing and --origin apply to raw and image-stack input; " + vs.format +
                     " carries its own");
  }
}

CtFilterOptions filterOptions(const CtFlags& f, const Parallelism& parallelism) {
  CtFilterOptions o;
  o.parallelism = parallelism;
  if (given(f.downsample_flag) && f.downsample.factor != 1) o.downsample = f.downsample;
  if (given(f.bits_flag) && f.quantize.bits != 0) o.quantize = f.quantize;
  if (!f.bits_range.empty()) {
    if (!(f.bits_range[1] > f.bits_range[0])) throw InputError("--bits-range: HI must be above LO");
    if (o.quantize) {
      o.quantize->lo = f.bits_range[0];
      o.quantize->hi = f.bits_range[1];
    }
  }
  if (given(f.median_flag) && f.median.radius != 0) o.median = f.median;
  if (given(f.diffusion_flag) && f.diffusion.iterations != 0) o.diffusion = f.diffusion;
  if (given(f.gaussian_flag) && f.gaussian.sigma != 0.0) o.gaussian = f.gaussian;
  o.validate();
  return o;
}

CtSurfaceOptions surfaceOptions(const CtFlags& f, const Parallelism& parallelism) {
  CtSurfaceOptions o = f.surface;
  try {
    o.threshold.setMethodOrValue(f.threshold);
  } catch (const InputError& e) {
    throw InputError(std::string("--") + e.what());  // "--threshold 'x': ..."
  }
  o.parallelism = parallelism;
  return o;
}

nlohmann::json ctParameters(const CtFlags& f) {
  nlohmann::json p;
  p["threshold"] = f.threshold;
  if (f.surface.threshold.reference_volume) p["reference_volume"] = *f.surface.threshold.reference_volume;
  p["sharp"] = f.surface.sharp_features;
  p["triangles"] = f.surface.triangles;
  p["mesher"] = toString(f.surface.mesher);
  p["filters"] = filterOptions(f, {}).toJson();
  if (isRawInput(f)) {
    const openvdb::Coord& d = f.read.raw.dims;
    p["raw_dims"] = {d.x(), d.y(), d.z()};
    p["raw_type"] = f.raw_type;
  }
  return p;
}

}  // namespace vdbscan::cli
