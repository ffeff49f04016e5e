// view.html beside a command's other outputs (docs/viewer.md): `--no-view` and the one call a
// command makes once its scene is known. The page is written with writeTextAtomically, so it
// belongs to the run's output set: committed with the other outputs at exit, or not at all.
#pragma once

#include <string>

#include "command.h"
#include "vdbscan/view/viewer.h"

namespace vdbscan::cli {

/// Adds `--no-view` (do not write view.html) to `app`, bound to `*no_view`.
void addNoViewFlag(CLI::App& app, bool* no_view);

/// Writes `path` (the result's view.html) showing `scene` with the default ViewerOptions and
/// lists it among the outputs; the report's `summary.view` gets the ViewerSummary. When
/// three.js (Debian's libjs-three) is not installed, says so on stderr and writes nothing (an
/// earlier page at `path` is dropped): the command's own results do not depend on the viewer.
/// Returns whether it was written.
bool writeViewHtml(Context& ctx, const std::string& path, const ViewerScene& scene, const std::string& kind);

/// For a run that writes no page (`--no-view`): a view.html an earlier run left at `path` would
/// no longer show these outputs, so it is removed when the run's outputs are committed.
void dropViewHtml(const std::string& path);

}  // namespace vdbscan::cli
