// A CT volume of any size meshed within a memory budget by streaming slabs of slices
// (docs/scaling.md): a first pass over the slices builds the histogram and the thresholds, a
// second reads one slab of slices at a time plus the overlap the mesher needs, meshes the
// cells the slab owns (DualMarchingCubes::meshSlab), hands the part to a sink (the
// incremental PLY writer, io/ply_stream.h) and drops it. The result is the mesh that
// extractCtSurface() makes of the whole volume read by readVolume(): the same vertices and
// faces, in slab order.
//
// The same run distributed over ranks (streamCtSurfaceDistributed, docs/scaling.md "Many
// machines"): each rank streams a contiguous range of slabs, the histogram is summed over the
// ranks, and the ranks' parts are renumbered and handed to rank 0's sink in slab order, so the
// mesh is the same whatever the number of ranks.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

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
  /// Threshold, histogram, padding and mesher options as for extractCtSurface(). Streaming
  /// meshes with dual marching cubes and does not refine vpm (that meshes the whole volume
  /// several times: refused). Padding is detected (`surface.detect_padding`) when the volume is
  /// read with no background, as `vdbscan ct` does in memory: the padding is then the
  /// background, left out of the histogram; this needs integer samples spanning fewer than
  /// 65,536 values (InputError otherwise).
  CtSurfaceOptions surface;

  /// Throws InputError naming the bad field.
  void validate() const;
};

struct CtStreamSummary {
  VolumeSummary volume;        ///< as readVolume() would report it (min, max, active voxels)
  PaddingReport padding;       ///< what padding detection found (not run with a background)
  Histogram histogram;         ///< of the active samples, equal to computeHistogram's
  ThresholdReport thresholds;  ///< every method's value and the one used
  MesherSummary mesher;        ///< summed over the slabs
  int slab_slices = 0;         ///< slices per slab used
  int slabs = 0;
  int passes = 0;                ///< passes over the file (2, or 3 for non-integer data)
  std::uint64_t bytes_read = 0;  ///< sample bytes read, every pass
  std::uint64_t vertices = 0;    ///< of the whole mesh
  std::uint64_t quads = 0, triangles = 0;
  std::size_t peak_slab_voxels = 0;  ///< most voxels a slab grid held (over every rank)
  double seconds_histogram = 0.0, seconds_mesh = 0.0;
  int ranks = 1;                               ///< ranks of the run (1 for streamCtSurface)
  std::vector<std::uint64_t> rank_bytes_read;  ///< sample bytes each rank read (sum: bytes_read)
  std::vector<int> rank_slabs;                 ///< slabs each rank meshed
  /// Each rank's time for its own slabs (mesh pass, before the exchange); the rest of
  /// seconds_mesh is waiting for the other ranks and writing their parts.
  std::vector<double> rank_seconds_mesh;

  /// Two lines: thresholds, then slabs and mesh counts.
  std::string briefReport() const;
  /// {padding, histogram, thresholds, threshold_method, threshold, voxels_above, mesh {mesher, vertices,
  /// quads, triangles}, stream {slab_slices, slabs, passes, bytes_read, peak_slab_voxels, and with
  /// more than one rank ranks, rank_bytes_read, rank_slabs, rank_seconds_mesh}, seconds}.
  nlohmann::json toJson() const;
};

/// What the ranks of a distributed run exchange: MPI in the command (tools/ct_mpi.cc), one rank
/// in streamCtSurface(), threads in the tests. sum, min, max and broadcast are collective (every
/// rank calls them in the same order); send and receive pair two ranks, and the messages
/// between two ranks arrive in the order they were sent.
class SlabCommunicator {
 public:
  virtual ~SlabCommunicator() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  /// Element-wise sum, minimum, maximum over the ranks (the same length on every rank); the
  /// result on every rank.
  virtual void sum(std::vector<std::uint64_t>& values) = 0;
  virtual void min(std::vector<double>& values) = 0;
  virtual void max(std::vector<double>& values) = 0;
  /// Rank `root`'s `bytes` on every rank.
  virtual void broadcast(std::vector<std::uint8_t>& bytes, int root) = 0;
  virtual void send(int to, const std::vector<std::uint8_t>& bytes) = 0;
  virtual std::vector<std::uint8_t> receive(int from) = 0;
};

/// Streams the volume at `path` (raw or NRRD, read with `read`) through the histogram, the
/// threshold and the slab mesher into `sink`. Throws what readVolume() and extractCtSurface()
/// throw for bad input, InputError for options streaming does not support; Cancelled via
/// `progress`.
void streamCtSurface(const std::string& path, const VolumeReadOptions& read, const CtStreamOptions& options,
                     MeshPartSink& sink, CtStreamSummary* summary = nullptr, Progress* progress = nullptr);

/// streamCtSurface() over the ranks of `comm`, called by every rank with the same arguments.
/// Rank r of A (the ranks that get slabs, at most the number of slabs) meshes slabs
/// [r S / A, (r + 1) S / A) of the S slabs, reading only their slices and the overlap below
/// (it recomputes the block layer below its first slab, whose vertices the previous rank
/// numbers); the histogram tables are summed over the ranks (exactly: integer counts), so every
/// rank uses the same threshold; the vertex counts give each rank its global numbers, the
/// previous rank's seam the numbers of the faces across a rank boundary. Rank 0 hands its own
/// slabs' parts to `sink` as it meshes them, then every other rank's in rank order (the other
/// ranks hold their part until then; their `sink` is not used and may be null), so the sink
/// receives the mesh streamCtSurface() makes, in the same order. `summary` (every rank) holds
/// the totals of the run. An error on any rank is thrown on every rank: the same exception
/// type, the message of the lowest failing rank (prefixed "rank R: " on the others when R is
/// not 0); Cancelled when any rank was cancelled.
void streamCtSurfaceDistributed(const std::string& path, const VolumeReadOptions& read,
                                const CtStreamOptions& options, SlabCommunicator& comm, MeshPartSink* sink,
                                CtStreamSummary* summary = nullptr, Progress* progress = nullptr);

}  // namespace vdbscan
