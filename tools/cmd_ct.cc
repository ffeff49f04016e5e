// `vdbscan ct VOLUME --threshold otsu|mpm|vpm|iso50|VALUE --out MESH`: CT volume -> threshold
// -> isosurface (docs/ct.md).
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <sstream>

#include "command.h"
#include "ct_flags.h"
#include "ct_mpi.h"
#include "mesh_report.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/memory.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/ct/ct_stream.h"
#include "vdbscan/ct/ct_surface.h"
#include "vdbscan/ct/filters.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/io/volume_io.h"

namespace vdbscan::cli {
namespace {

struct CtArgs {
  std::string volume;
  std::string out;
  std::string workspace;
  std::string histogram;
  int slab = 0;
  bool stream = false;
  CtFlags ct;
} args;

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
      "histogram and the thresholds use the kept samples only. Without --background, a\n"
      "scanner's padding (one value far below the rest, e.g. outside the field of view) is\n"
      "found, reported and dropped the same way (docs/ct.md, Padding). Thresholds: otsu, mpm\n"
      "(moment-preserving, Tsai), vpm (volume-preserving: needs --reference-volume in world\n"
      "units^3), iso50 (half-way between the background and material histogram peaks), or a\n"
      "number. Every method's value goes into the report.\n"
      "Filters, applied in this order before the histogram: --downsample F (in-plane block\n"
      "means, 512 -> 256 is 2), --bits B (values onto 2^B levels), --median R (2-D per\n"
      "slice), --diffusion N (Perona-Malik, N iterations, --kappa), --gaussian SIGMA (world\n"
      "units). --mesher mc: the CT paper's classic marching cubes instead of dual marching\n"
      "cubes. vpm is refined until the mesh encloses the reference volume.\n"
      "Streaming (docs/scaling.md): with --slab N or --stream, or on its own when the volume's\n"
      "samples as float would exceed --max-memory, a raw or NRRD volume is read and meshed N\n"
      "slices at a time (plus the overlap the mesher needs) and the PLY mesh written as it\n"
      "goes: the same mesh as in memory, with memory bounded by the slab. Needs a .ply\n"
      "output, the dmc mesher, a threshold method other than vpm and no filters (and\n"
      "--background for samples that are not integers). Under mpirun (mpirun -np N vdbscan\n"
      "ct ...) the ranks share the slabs; rank 0 writes the mesh, the same as one process's.\n"
      "Examples:\n"
      "  vdbscan ct ../shared/data/ct/CThead --raw-dims 256,256,113 --raw-type int16be \\\n"
      "      --spacing 1,1,2 --background 900 --threshold iso50 --out skull.ply\n"
      "  vdbscan ct ../shared/data/ct/egsnrc-dicom-phantom --background -1400 --threshold 200 \\\n"
      "      --out bone.ply --workspace phantom.vdb --json report.json");
  app.add_option("VOLUME", args.volume, "NRRD file, DICOM folder, PNG/TIFF stack, or raw file / slice folder")
      ->required();
  app.add_option("--out", args.out, "Output mesh (.ply, .obj or .stl)")->required();
  addCtThresholdFlags(app, args.ct);
  addCtVolumeFlags(app, args.ct);
  addCtMesherFlags(app, args.ct);
  addCtFilterFlags(app, args.ct);
  app.add_option("--workspace", args.workspace, "Also save the density grid as a workspace .vdb");
  app.add_option("--slab", args.slab,
                 "Stream the volume in slabs of this many slices (a multiple of 8; docs/scaling.md)")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--stream", args.stream,
               "Stream the volume in slabs sized from --max-memory (a third of it per slab)");
  app.add_option("--histogram", args.histogram,
                 "Also write the histogram: FILE.svg a plot (log counts, every threshold), else CSV "
                 "(bin_low,bin_high,count)");
}

/// --histogram: an SVG plot or the bins as CSV.
void writeHistogram(Context& ctx, const Histogram& h, const ThresholdReport& thresholds) {
  const std::string& hist = args.histogram;
  if (hist.size() > 4 && hist.compare(hist.size() - 4, 4, ".svg") == 0) {
    writeTextAtomically(hist, histogramSvg(h, thresholds, args.volume));
    ctx.addOutput(hist);
  } else if (!hist.empty()) {
    std::ostringstream csv;
    csv.precision(10);
    csv << "bin_low,bin_high,count\n";
    for (std::size_t b = 0; b < h.counts.size(); ++b)
      csv << h.edge(b) << "," << h.edge(b + 1) << "," << h.counts[b] << "\n";
    writeTextAtomically(hist, csv.str());
    ctx.addOutput(hist);
  }
}

/// Whether to stream: asked for, or a raw / NRRD volume whose samples as float exceed the
/// memory budget.
bool wantStreaming(const VolumeReadOptions& ro) {
  if (args.stream || args.slab > 0) return true;
  const VolumeFormat format = detectVolumeFormat(args.volume, ro);
  if (format != VolumeFormat::Raw && format != VolumeFormat::Nrrd) return false;
  const openvdb::Coord d = openVolumeSlices(args.volume, ro)->info().dims;
  const double bytes = double(d.x()) * double(d.y()) * double(d.z()) * sizeof(float);
  return bytes > double(memoryBudget());
}

/// Streams the volume; with `comm` (mpirun) over its ranks, rank 0 writing the mesh and the
/// report.
int runStreaming(Context& ctx, const VolumeReadOptions& ro, const CtSurfaceOptions& so,
                 const CtFilterOptions& filters, SlabCommunicator* comm = nullptr) {
  const std::string why = comm ? "a run over MPI ranks (streamed, docs/scaling.md)"
                               : "streaming (--slab, --stream, or a volume larger than --max-memory)";
  if (!filters.empty()) throw InputError(why + " does not run the filters yet (docs/scaling.md)");
  if (!args.workspace.empty()) throw InputError(why + ": --workspace would hold the whole volume");
  const std::string& out = args.out;
  std::string ext = out.size() >= 4 ? out.substr(out.size() - 4) : "";
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (ext != ".ply") {
    throw InputError(why + " writes the mesh incrementally as binary PLY: give --out NAME.ply");
  }
  CtStreamOptions o;
  o.slab_slices = args.slab;
  o.surface = so;
  o.validate();
  CtStreamSummary ss;
  {
    Timer t(ctx, "stream");
    if (comm && comm->rank() != 0) {
      streamCtSurfaceDistributed(args.volume, ro, o, *comm, nullptr, &ss, ctx.progress);
      return kExitOk;
    }
    writeFileAtomically(out, [&](const std::string& tmp) {
      PlyStreamOptions po;
      po.normals = so.normals;
      PlyStreamWriter writer(tmp, po);
      PlyPartSink sink(writer);
      if (comm) {
        streamCtSurfaceDistributed(args.volume, ro, o, *comm, &sink, &ss, ctx.progress);
      } else {
        streamCtSurface(args.volume, ro, o, sink, &ss, ctx.progress);
      }
      writer.finish();
    });
    ctx.addOutput(out);
  }
  ctx.addInput(args.volume);
  checkSpacingFlags(args.ct, args.volume, ss.volume);
  ctx.report["timings_s"]["histogram"] = ss.seconds_histogram;
  ctx.report["timings_s"]["mesh"] = ss.seconds_mesh;
  writeHistogram(ctx, ss.histogram, ss.thresholds);
  auto& p = ctx.report["parameters"];
  p = ctParameters(args.ct);
  p["format"] = ss.volume.format;
  p["background"] = ss.volume.background;
  p["bins"] = ss.histogram.counts.size();
  p["threads"] = ctx.parallelism.threads;
  p["slab"] = ss.slab_slices;
  p["ranks"] = ss.ranks;
  auto& s = ctx.report["summary"];
  s = ss.toJson();
  s["volume"] = ss.volume.toJson();
  ctx.print(args.volume + ": " + ss.volume.briefReport());
  if (ss.padding.found) ctx.print(ss.padding.briefReport());
  ctx.print(ss.briefReport());
  std::ostringstream line;
  line << out << ": " << ss.vertices << " vertices (written slab by slab";
  if (comm) line << ", " << ss.ranks << " MPI rank(s)";
  line << ")";
  ctx.print(line.str());
  return kExitOk;
}

/// `mpirun -np N vdbscan ct ...`: every rank runs this; rank 0 prints, writes the mesh and the
/// report and its exit status is the run's. The library hands an error on any rank to rank 0
/// (naming the rank), so the others exit 0 once MPI is finalized: a non-zero status there would
/// make mpirun kill rank 0 before it reported the error and abandoned its outputs.
int runOverMpi(Context& ctx, const VolumeReadOptions& ro, const CtSurfaceOptions& so,
               const CtFilterOptions& filters) {
  std::optional<MpiSession> session;
  session.emplace();
  SlabCommunicator& comm = session->communicator();
  if (comm.rank() == 0) return runStreaming(ctx, ro, so, filters, &comm);  // finalized on the way out
  ctx.quiet = true;
  try {
    runStreaming(ctx, ro, so, filters, &comm);
  } catch (const std::exception&) {  // rank 0 reports it
  }
  // The other ranks write nothing, not even the --json report rank 0 writes.
  session.reset();
  std::fflush(stdout);
  std::_Exit(kExitOk);
}

int run(Context& ctx) {
  // Under mpirun only rank 0 speaks (a flag error is every rank's).
  if (mpiLaunchRank() > 0) std::cerr.rdbuf(nullptr);
  // Everything the flags can get wrong is checked before the volume is read.
  checkOutputPath(args.out, "--out");
  checkOutputPath(args.workspace, "--workspace");
  checkOutputPath(args.histogram, "--histogram");
  CtSurfaceOptions so = surfaceOptions(args.ct, ctx.parallelism);
  so.validate();
  const CtFilterOptions filters = filterOptions(args.ct, ctx.parallelism);
  const VolumeReadOptions ro = volumeReadOptions(args.ct);
  if (args.slab % 8 != 0)
    throw InputError("--slab must be a multiple of 8, got " + std::to_string(args.slab));
  if (mpiLaunchRanks() > 0) return runOverMpi(ctx, ro, so, filters);
  if (wantStreaming(ro)) return runStreaming(ctx, ro, so, filters);

  VolumeSummary vs;
  openvdb::FloatGrid::Ptr density = [&] {
    Timer t(ctx, "read");
    return readVolume(args.volume, ro, &vs, ctx.progress);
  }();
  ctx.addInput(args.volume);
  checkSpacingFlags(args.ct, args.volume, vs);
  // A scanner's padding (ct/padding.h) found when no --background was given: made sparse
  // here, before the filters, as if read with --background at the padding value.
  PaddingReport padding;
  if (!ro.background) {
    Timer t(ctx, "padding");
    HistogramOptions ho = so.histogram;
    ho.parallelism = ctx.parallelism;
    PaddingOptions po = so.padding;
    po.parallelism = ctx.parallelism;
    padding = detectPadding(*density, computeHistogram(*density, ho, ctx.progress), po, ctx.progress);
    if (padding.found) {
      sparsifyPadding(*density, padding.value, ctx.parallelism);
      vs.background = padding.value;
      vs.active_voxels -= padding.samples;
    }
  }
  so.detect_padding = false;  // done above, or the user's --background holds
  {
    Timer t(ctx, "filters");
    if (!filters.empty()) density = filterCtVolume(*density, filters, ctx.progress);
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
    writeMesh(args.out, mesh);
    ctx.addOutput(args.out);
    if (!args.workspace.empty()) {
      Workspace ws(density->transformPtr());
      ws.insert("density", density);
      ws.setMeta("provenance", "vdbscan readVolume: " + vs.format + " " + args.volume);
      if (vs.format == "dicom") ws.setMeta("units", "mm");  // DICOM positions are in mm
      ws.setMeta("parameters",
                 nlohmann::json{{"threshold", args.ct.threshold}, {"background", vs.background}}.dump());
      ws.save(args.workspace);
      ctx.addOutput(args.workspace);
    }
    writeHistogram(ctx, ss.histogram, ss.thresholds);
  }

  auto& p = ctx.report["parameters"];
  p = ctParameters(args.ct);
  p["format"] = vs.format;
  p["background"] = vs.background;
  p["bins"] = ss.histogram.counts.size();
  p["threads"] = ctx.parallelism.threads;
  auto& s = ctx.report["summary"];
  s = ss.toJson();
  s["volume"] = vs.toJson();
  s["padding"] = padding.toJson();
  s["mesh"].update(meshFacts(mesh, ss.topology));

  ctx.print(args.volume + ": " + vs.briefReport());
  if (padding.found) ctx.print(padding.briefReport());
  ctx.print(ss.briefReport());
  std::ostringstream line;
  line << args.out << ": " << mesh.vertices.size() << " vertices";
  ctx.print(line.str());
  return kExitOk;
}

const bool registered = registerCommand(
    {"ct", "CT volume (raw, NRRD, DICOM, PNG/TIFF) -> threshold -> closed mesh", 70, setup, run});

}  // namespace
}  // namespace vdbscan::cli
