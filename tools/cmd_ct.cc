// `vdbscan ct VOLUME --threshold otsu|mpm|vpm|iso50|VALUE --out MESH`: CT volume -> threshold
// -> isosurface (docs/ct.md).
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "command.h"
#include "mesh_report.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/ct/ct_surface.h"
#include "vdbscan/ct/filters.h"
#include "vdbscan/io/volume_io.h"
#include "vdbscan/io/mesh_io.h"

namespace vdbscan::cli {
namespace {

struct CtCliOptions {
  std::string volume;
  std::string out;
  std::string threshold = "otsu";
  std::string format = "auto";
  std::vector<int> raw_dims;
  std::string raw_type = "int16le";
  std::vector<double> spacing;
  std::vector<double> origin;
  std::size_t header_bytes = 0;
  std::optional<double> background;
  int bins = 0;
  std::optional<double> reference_volume;
  bool sharp = false;
  bool triangles = false;
  bool no_normals = false;
  std::string workspace;
  std::string histogram_csv;
  std::string mesher = "dmc";
  int median = 0;
  int diffusion = 0;
  double kappa = 50.0;
  double gaussian = 0.0;
  int downsample = 1;
  int bits = 0;
  std::vector<double> bits_range;
} opt;

void setup(CLI::App& app) {
  app.description(
      "Read a CT volume, choose a threshold from its histogram and extract the material's\n"
      "surface (value >= threshold) as a closed, manifold mesh with the project's dual\n"
      "marching cubes (docs/ct.md). VOLUME is a .nrrd/.nhdr file, a folder holding one DICOM\n"
      "series, 8/16-bit PNG / TIFF slices (a folder, or one multi-page TIFF; --spacing), or\n"
      "headerless raw data (one file, a folder of numbered slice files, or the first of\n"
      "them) described by --raw-dims, --raw-type and --spacing. The anisotropic\n"
      "spacing is kept (no resampling); the mesh is in world units (DICOM, NRRD: mm).\n"
      "Samples <= --background are dropped as air (sparse) and read as that value; the\n"
      "histogram and the thresholds use the kept samples only. Thresholds: otsu, mpm\n"
      "(moment-preserving, Tsai), vpm (volume-preserving: needs --reference-volume in world\n"
      "units^3), iso50 (half-way between the background and material histogram peaks), or a\n"
      "number. Every method's value goes into the report.\n"
      "Filters, applied in this order before the histogram: --downsample F (in-plane block\n"
      "means, 512 -> 256 is 2), --bits B (values onto 2^B levels), --median R (2-D per\n"
      "slice), --diffusion N (Perona-Malik, N iterations, --kappa), --gaussian SIGMA (world\n"
      "units). --mesher mc: the CT paper's classic marching cubes instead of dual marching\n"
      "cubes. vpm is refined until the mesh encloses the reference volume.\n"
      "Examples:\n"
      "  vdbscan ct ../shared/data/ct/CThead --raw-dims 256,256,113 --raw-type int16be \\\n"
      "      --spacing 1,1,2 --background 900 --threshold iso50 --out skull.ply\n"
      "  vdbscan ct ../shared/data/ct/egsnrc-dicom-phantom --background -1400 --threshold 200 \\\n"
      "      --out bone.ply --workspace phantom.vdb --json report.json");
  app.add_option("VOLUME", opt.volume, "NRRD file, DICOM folder, PNG/TIFF stack, or raw file / slice folder")->required();
  app.add_option("--out", opt.out, "Output mesh (.ply, .obj or .stl)")->required();
  app.add_option("--threshold", opt.threshold, "otsu | mpm | vpm | iso50 | a value in the volume's units")
      ->capture_default_str();
  app.add_option("--format", opt.format, "auto | raw | nrrd | dicom | image (PNG / TIFF stack)")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "raw", "nrrd", "dicom", "image"}));
  app.add_option("--raw-dims", opt.raw_dims, "Raw input: samples X,Y,Z (columns, rows, slices)")
      ->delimiter(',')
      ->expected(3);
  app.add_option("--raw-type", opt.raw_type,
                 "Raw input: int8, uint8, int16, uint16, int32, uint32, float32, float64, with le "
                 "(default) or be appended, e.g. int16be")
      ->capture_default_str();
  app.add_option("--spacing", opt.spacing, "Raw and image stacks: voxel size SX,SY,SZ in world units (default 1,1,1)")
      ->delimiter(',')
      ->expected(3);
  app.add_option("--origin", opt.origin, "Raw and image stacks: world position of sample (0,0,0) (default 0,0,0)")
      ->delimiter(',')
      ->expected(3);
  app.add_option("--header-bytes", opt.header_bytes, "Raw input: bytes to skip at the start of each file");
  app.add_option("--background", opt.background,
                 "Samples <= this value are air/padding, left sparse (default: the DICOM padding "
                 "value, else the lowest value of the sample type)");
  app.add_option("--bins", opt.bins, "Histogram bins (default: one per integer for integer data, else 1024)");
  app.add_option("--reference-volume", opt.reference_volume, "Reference volume for vpm, world units^3");
  app.add_flag("--sharp", opt.sharp, "Sharp features: QEF vertex placement (keeps machined edges and corners)");
  app.add_flag("--triangles", opt.triangles, "Write triangles instead of quads");
  app.add_flag("--no-normals", opt.no_normals, "Do not compute vertex normals");
  app.add_option("--workspace", opt.workspace, "Also save the density grid as a workspace .vdb");
  app.add_option("--histogram", opt.histogram_csv,
                 "Also write the histogram: FILE.svg a plot (log counts, every threshold), else CSV "
                 "(bin_low,bin_high,count)");
  app.add_option("--mesher", opt.mesher, "dmc (dual marching cubes) or mc (classic marching cubes, face-mean "
                                         "disambiguation)")
      ->capture_default_str()
      ->check(CLI::IsMember({"dmc", "mc"}));
  app.add_option("--median", opt.median, "2-D median per slice of radius R pixels (1 = 3 x 3)");
  app.add_option("--diffusion", opt.diffusion, "Perona-Malik anisotropic diffusion, N iterations");
  app.add_option("--kappa", opt.kappa, "Diffusion edge scale, value units per smallest voxel step")->capture_default_str();
  app.add_option("--gaussian", opt.gaussian, "Gaussian filter sigma, world units");
  app.add_option("--downsample", opt.downsample, "In-plane under-sampling factor (2: 512 -> 256)")->capture_default_str();
  app.add_option("--bits", opt.bits, "Intensity under-sampling: values onto 2^B levels (8: 12 -> 8 bits)");
  app.add_option("--bits-range", opt.bits_range, "Value range LO,HI the --bits levels span (default: min..max)")
      ->delimiter(',')
      ->expected(2);
}

ThresholdOptions parseThreshold(const std::string& text) {
  ThresholdOptions t;
  if (text == "otsu") t.method = ThresholdMethod::Otsu;
  else if (text == "mpm") t.method = ThresholdMethod::MomentPreserving;
  else if (text == "vpm") t.method = ThresholdMethod::VolumePreserving;
  else if (text == "iso50") t.method = ThresholdMethod::Iso50;
  else {
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0') {
      throw InputError("--threshold '" + text + "': use otsu, mpm, vpm, iso50 or a number");
    }
    t.method = ThresholdMethod::Manual;
    t.manual = v;
  }
  return t;
}

int run(Context& ctx) {
  // Everything the flags can get wrong is checked before the volume is read.
  CtSurfaceOptions so;
  so.threshold = parseThreshold(opt.threshold);
  so.threshold.reference_volume = opt.reference_volume;
  so.histogram.bins = opt.bins;
  so.sharp_features = opt.sharp;
  so.triangles = opt.triangles;
  so.normals = !opt.no_normals;
  so.parallelism = ctx.parallelism;
  so.mesher = opt.mesher == "mc" ? CtMesher::MarchingCubes : CtMesher::DualMarchingCubes;
  so.validate();
  MedianFilterOptions median;
  median.radius = opt.median;
  median.parallelism = ctx.parallelism;
  if (opt.median) median.validate();
  DiffusionOptions diffusion;
  diffusion.iterations = opt.diffusion;
  diffusion.kappa = opt.kappa;
  diffusion.parallelism = ctx.parallelism;
  if (opt.diffusion) diffusion.validate();
  GaussianFilterOptions gaussian;
  gaussian.sigma = opt.gaussian;
  gaussian.parallelism = ctx.parallelism;
  if (opt.gaussian != 0.0) gaussian.validate();
  if (opt.downsample < 1 || opt.downsample > 64) throw InputError("--downsample must be in 1..64");
  QuantizeOptions quantize;
  quantize.bits = opt.bits;
  if (!opt.bits_range.empty()) {
    quantize.lo = opt.bits_range[0];
    quantize.hi = opt.bits_range[1];
    if (!(quantize.hi > quantize.lo)) throw InputError("--bits-range: HI must be above LO");
  }
  quantize.parallelism = ctx.parallelism;
  if (opt.bits) quantize.validate();

  VolumeReadOptions ro;
  ro.format = opt.format == "raw"    ? VolumeFormat::Raw
              : opt.format == "image" ? VolumeFormat::ImageStack
              : opt.format == "nrrd" ? VolumeFormat::Nrrd
              : opt.format == "dicom" ? VolumeFormat::Dicom
                                     : VolumeFormat::Auto;
  const bool raw = ro.format == VolumeFormat::Raw || (ro.format == VolumeFormat::Auto && !opt.raw_dims.empty());
  if (raw) {
    if (opt.raw_dims.empty()) throw InputError("raw input needs --raw-dims X,Y,Z");
    ro.raw.dims = openvdb::Coord(opt.raw_dims[0], opt.raw_dims[1], opt.raw_dims[2]);
    parseRawType(opt.raw_type, &ro.raw.type, &ro.raw.order);
    if (!opt.spacing.empty()) ro.raw.spacing = openvdb::Vec3d(opt.spacing[0], opt.spacing[1], opt.spacing[2]);
    if (!opt.origin.empty()) ro.raw.origin = openvdb::Vec3d(opt.origin[0], opt.origin[1], opt.origin[2]);
    ro.raw.header_bytes = opt.header_bytes;
  } else {
    if (opt.header_bytes) throw InputError("--header-bytes describes raw input (give --raw-dims)");
    // Image stacks take their spacing from here too; NRRD and DICOM carry their own.
    if (!opt.spacing.empty()) ro.raw.spacing = openvdb::Vec3d(opt.spacing[0], opt.spacing[1], opt.spacing[2]);
    if (!opt.origin.empty()) ro.raw.origin = openvdb::Vec3d(opt.origin[0], opt.origin[1], opt.origin[2]);
  }
  ro.background = opt.background;
  ro.validate();

  VolumeSummary vs;
  Workspace ws = [&] {
    Timer t(ctx, "read");
    return readVolume(opt.volume, ro, &vs, ctx.progress);
  }();
  ctx.addInput(opt.volume);
  if ((vs.format == "nrrd" || vs.format == "dicom") && (!opt.spacing.empty() || !opt.origin.empty())) {
    throw InputError(opt.volume + ": --spacing and --origin apply to raw and image-stack input; " +
                     vs.format + " carries its own");
  }
  auto density = ws.get<openvdb::FloatGrid>("density");
  nlohmann::json filters = nlohmann::json::array();
  {
    Timer t(ctx, "filters");
    if (opt.downsample > 1) {
      density = downsampleInPlane(*density, opt.downsample, ctx.parallelism, ctx.progress);
      Workspace resampled(density->transform().copy());
      for (const auto& [k, v] : ws.allMeta()) resampled.setMeta(k, v);
      density->setTransform(resampled.transformPtr());
      resampled.insert("density", density);
      ws = std::move(resampled);
      filters.push_back({{"downsample", opt.downsample}});
    }
    if (opt.bits) {
      density = quantizeIntensity(*density, quantize, ctx.progress);
      filters.push_back({{"bits", opt.bits}});
    }
    if (opt.median) {
      density = medianFilterSlices(*density, median, ctx.progress);
      filters.push_back({{"median", opt.median}});
    }
    if (opt.diffusion) {
      density = anisotropicDiffusion(*density, diffusion, ctx.progress);
      filters.push_back({{"diffusion", opt.diffusion}, {"kappa", opt.kappa}});
    }
    if (opt.gaussian != 0.0) {
      density = gaussianFilter(*density, gaussian, ctx.progress);
      filters.push_back({{"gaussian", opt.gaussian}});
    }
    if (!filters.empty()) ws.insert("density", density);
  }

  CtSurfaceSummary ss;
  Mesh mesh = [&] {
    Timer t(ctx, "threshold_and_mesh");
    return extractCtSurface(*density, so, &ss, ctx.progress);
  }();
  ctx.report["timings_s"]["histogram"] = ss.seconds_histogram;
  ctx.report["timings_s"]["mesh"] = ss.seconds_mesh;
  {
    Timer t(ctx, "write");
    writeMesh(opt.out, mesh);
    ctx.addOutput(opt.out);
    if (!opt.workspace.empty()) {
      std::ostringstream params;
      params << "{\"threshold\": \"" << opt.threshold << "\", \"background\": " << vs.background << "}";
      if (vs.format == "dicom") ws.setMeta("units", "mm");  // DICOM positions are in mm
      ws.setMeta("parameters", params.str());
      ws.save(opt.workspace);
      ctx.addOutput(opt.workspace);
    }
    const bool svg = opt.histogram_csv.size() > 4 &&
                     opt.histogram_csv.compare(opt.histogram_csv.size() - 4, 4, ".svg") == 0;
    if (svg) {
      writeTextAtomically(opt.histogram_csv, histogramSvg(ss.histogram, ss.thresholds, opt.volume));
      ctx.addOutput(opt.histogram_csv);
    } else if (!opt.histogram_csv.empty()) {
      std::ostringstream csv;
      csv.precision(10);
      csv << "bin_low,bin_high,count\n";
      const Histogram& h = ss.histogram;
      for (std::size_t b = 0; b < h.counts.size(); ++b) csv << h.edge(b) << "," << h.edge(b + 1) << "," << h.counts[b] << "\n";
      writeTextAtomically(opt.histogram_csv, csv.str());
      ctx.addOutput(opt.histogram_csv);
    }
  }

  auto& p = ctx.report["parameters"];
  p["threshold"] = opt.threshold;
  p["format"] = vs.format;
  p["background"] = vs.background;
  p["bins"] = ss.histogram.counts.size();
  if (opt.reference_volume) p["reference_volume"] = *opt.reference_volume;
  p["sharp"] = opt.sharp;
  p["triangles"] = opt.triangles;
  p["threads"] = ctx.parallelism.threads;
  p["mesher"] = opt.mesher;
  p["filters"] = filters;
  if (raw) {
    p["raw_dims"] = opt.raw_dims;
    p["raw_type"] = opt.raw_type;
  }
  auto& s = ctx.report["summary"];
  s["volume"] = {{"format", vs.format},
                 {"sample_type", vs.sample_type},
                 {"dims", {vs.dims.x(), vs.dims.y(), vs.dims.z()}},
                 {"spacing", {vs.spacing[0], vs.spacing[1], vs.spacing[2]}},
                 {"origin", {vs.origin[0], vs.origin[1], vs.origin[2]}},
                 {"files", vs.files},
                 {"min", vs.min_value},
                 {"max", vs.max_value},
                 {"active_voxels", vs.active_voxels}};
  const Histogram& h = ss.histogram;
  s["histogram"] = {{"bins", h.counts.size()},   {"low", h.lo},          {"high", h.hi()},
                    {"bin_width", h.width},      {"samples", h.total},   {"min", h.min_value},
                    {"max", h.max_value},        {"background_peak", ss.thresholds.peaks.background},
                    {"material_peak", ss.thresholds.peaks.material}};
  const ThresholdReport& tr = ss.thresholds;
  s["thresholds"] = {{"otsu", tr.otsu}, {"mpm", tr.moment_preserving}, {"iso50", tr.iso50}};
  if (tr.volume_preserving) s["thresholds"]["vpm"] = *tr.volume_preserving;
  s["threshold_method"] = toString(tr.method);
  s["threshold"] = tr.threshold;
  s["voxels_above"] = tr.voxels_above;
  s["voxel_volume_above"] = tr.volume_above;
  if (ss.vpm_steps > 0) {
    s["vpm_voxel_count_threshold"] = ss.vpm_count_threshold;
    s["vpm_meshings"] = ss.vpm_steps;
  }
  s["mesh"] = meshFacts(mesh, ss.topology);
  s["mesh"]["enclosed_volume"] = ss.enclosed_volume;
  s["mesh"]["area"] = ss.surface_area;

  ctx.print(opt.volume + ": " + vs.briefReport());
  ctx.print(ss.briefReport());
  std::ostringstream line;
  line << opt.out << ": " << mesh.vertices.size() << " vertices";
  ctx.print(line.str());
  return kExitOk;
}

const bool registered = registerCommand({"ct", "CT volume (raw, NRRD, DICOM, PNG/TIFF) -> threshold -> closed mesh", 70, setup, run});

}  // namespace
}  // namespace vdbscan::cli
