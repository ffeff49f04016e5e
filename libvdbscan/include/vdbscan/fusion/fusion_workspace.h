// The workspace of a fusion run (docs/range-scans.md): what `vdbscan fuse` writes as
// workspace.vdb and reads back to add scans, in one place for the command line and the Python
// binding.
#pragma once

#include <string>

#include "vdbscan/core/workspace.h"
#include "vdbscan/fusion/fusion.h"

namespace vdbscan {

/// The world unit of a scan layout (RangeSequence::layout): "m" for the layouts defined in
/// metres (3dmatch, tum), else "scan world units".
std::string fusionUnits(const std::string& layout);

/// The workspace of `result`: the grids "solid" and "labels" (and "tsdf", "tsdf_weight" when
/// the result has a TSDF) on the solid's transform, with the metadata "units"
/// (fusionUnits(layout)), "provenance" (as given) and "parameters" (options.toJson()).
Workspace fusionWorkspace(const FusionResult& result, const FusionOptions& options, const std::string& layout,
                          const std::string& provenance);

/// The earlier result held by a fused workspace (solid, labels and, when present, the TSDF
/// grids), for addScans. InputError prefixed with `what` (the file) when "solid" or "labels" is
/// missing or only one of "tsdf" and "tsdf_weight" is there.
FusionResult fusionFromWorkspace(const Workspace& workspace, const std::string& what);

}  // namespace vdbscan
