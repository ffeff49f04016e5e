// A CT volume of any size meshed within a memory budget by streaming slabs of slices
// (docs/scaling.md): a first pass over the slices builds the histogram and the thresholds, a
// second reads one slab of slices at a time plus the overlap the mesher needs, meshes the
// cells the slab owns (DualMarchingCubes::meshSlab), hands the part to a sink (the
// incremental PLY writer, io/ply_stream.h) and drops it. The result is the mesh that
// extractCtSurface() makes of the whole volume read by readVolume(): the same vertices and
// faces, in slab order.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "vdbscan/core/progress.h"
#include "vdbscan/ct/ct_surface.h"
#include "vdbscan/ct/threshold.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/io/ply_stream.h"
#include "vdbscan/io/volume_io.h"
#include "vdbscan/mesh/dual_marching_cubes.h"

namespace vdbscan {

/// Receives the parts of a streamed mesh in order.
class MeshPartSink {
 public:
  virtual ~MeshPartSink() = default;
  /// `part` holds the next vertices (numbered globally from the count received before) and
  /// faces with global vertex numbers, which may point at earlier parts' vertices.
  virtual void addPart(const Mesh& part) = 0;
};

/// Collects the parts into one Mesh (tests, small volumes).
class MeshCollector : public MeshPartSink {
 public:
  void addPart(const Mesh& part) override;
  Mesh mesh;
};

/// Writes the parts into an incremental PLY file (io/ply_stream.h).
class PlyPartSink : public MeshPartSink {
 public:
  explicit PlyPartSink(PlyStreamWriter& writer) : writer_(writer) {}
  void addPart(const Mesh& part) override { writer_.addPart(part); }

 private:
  PlyStreamWriter& writer_;
};

struct CtStreamOptions {
  /// Slices per slab, a multiple of 8; 0 = the most that keep a slab's dense estimate within a
  /// third of the memory budget (core/memory.h, --max-memory).
  int slab_slices = 0;
  /// Threshold, histogram and mesher options as for extractCtSurface(). Streaming meshes with
  /// dual marching cubes; it does not detect padding (give the background when reading) and
  /// does not refine vpm (that meshes the whole volume several times): both are refused.
  CtSurfaceOptions surface;

  /// Throws InputError naming the bad field.
  void validate() const;
};

struct CtStreamSummary {
  VolumeSummary volume;        ///< as readVolume() would report it (min, max, active voxels)
  Histogram histogram;         ///< of the active samples, equal to computeHistogram's
  ThresholdReport thresholds;  ///< every method's value and the one used
  MesherSummary mesher;        ///< summed over the slabs
  int slab_slices = 0;         ///< slices per slab used
  int slabs = 0;
  int passes = 0;                ///< passes over the file (2, or 3 for non-integer data)
  std::uint64_t bytes_read = 0;  ///< sample bytes read, every pass
  std::uint64_t vertices = 0;    ///< of the whole mesh
  std::uint64_t quads = 0, triangles = 0;
  std::size_t peak_slab_voxels = 0;  ///< most voxels a slab grid held
  double seconds_histogram = 0.0, seconds_mesh = 0.0;

  /// Two lines: thresholds, then slabs and mesh counts.
  std::string briefReport() const;
  /// {histogram, thresholds, threshold_method, threshold, voxels_above, mesh {mesher, vertices,
  /// quads, triangles}, stream {slab_slices, slabs, passes, bytes_read, peak_slab_voxels}, seconds}.
  nlohmann::json toJson() const;
};

/// Streams the volume at `path` (raw or NRRD, read with `read`) through the histogram, the
/// threshold and the slab mesher into `sink`. Throws what readVolume() and extractCtSurface()
/// throw for bad input, InputError for options streaming does not support; Cancelled via
/// `progress`.
void streamCtSurface(const std::string& path, const VolumeReadOptions& read, const CtStreamOptions& options,
                     MeshPartSink& sink, CtStreamSummary* summary = nullptr, Progress* progress = nullptr);

}  // namespace vdbscan
