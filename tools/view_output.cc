#include "view_output.h"

#include <filesystem>
#include <iostream>

#include "vdbscan/core/atomic_file.h"

namespace vdbscan::cli {

void addNoViewFlag(CLI::App& app, bool* no_view) {
  app.add_flag("--no-view", *no_view,
               "Do not write view.html (the result in 3-D in a browser, docs/viewer.md)");
}

bool writeViewHtml(Context& ctx, const std::string& path, bool no_view,
                   const std::function<ViewerScene()>& scene, const std::string& kind) {
  const ViewerOptions options;
  const auto drop = [&] {
    if (std::filesystem::exists(path)) removeAtCommit(path);
    return false;
  };
  if (no_view) return drop();
  for (const std::string& js : {options.three_js, options.orbit_controls_js}) {
    if (!std::filesystem::exists(js)) {
      std::cerr << "vdbscan: " << path << " not written: " << js
                << " is missing (apt-get install libjs-three; --no-view to skip)\n";
      return drop();
    }
  }
  Timer t(ctx, "view");
  ViewerSummary summary;
  const std::string html = viewerHtml(scene(), options, &summary);
  summary.input_kind = kind;
  writeTextAtomically(path, html);
  ctx.addOutput(path);
  ctx.report["summary"]["view"] = summary.toJson();
  return true;
}

}  // namespace vdbscan::cli
