// view.html beside a command's other outputs (docs/viewer.md): `--no-view` and the one call a
// command makes once its scene is known. The page is written with writeTextAtomically, so it
// belongs to the run's output set: committed with the other outputs at exit, or not at all.
#pragma once

#include <functional>
#include <string>

#include "command.h"
#include "vdbscan/view/viewer.h"

namespace vdbscan::cli {

/// Adds `--no-view` (do not write view.html) to `app`, bound to `*no_view`.
void addNoViewFlag(CLI::App& app, bool* no_view);

/// The result's view.html at `path`, as `--no-view` says. Without it: builds the page from
/// `scene()` with the default ViewerOptions, writes it into the run's output set and lists it
/// among the outputs; the report's `summary.view` gets the ViewerSummary. With it, or when
/// three.js (Debian's libjs-three) is not installed (said on stderr): writes nothing, and a
/// page an earlier run left at `path` is removed when the outputs are committed, since it would
/// no longer show them. The command's own results never depend on the viewer. Returns whether
/// the page was written.
bool writeViewHtml(Context& ctx, const std::string& path, bool no_view,
                   const std::function<ViewerScene()>& scene, const std::string& kind);

}  // namespace vdbscan::cli
