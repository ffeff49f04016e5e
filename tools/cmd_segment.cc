// `vdbscan segment DATASET --method NAME --out MASKDIR`: silhouette masks from photographs.
#include <array>
#include <filesystem>
#include <sstream>

#include "command.h"
#include "turntable_flags.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/turntable/segmentation.h"

namespace vdbscan::cli {
namespace {

struct SegmentCliOptions {
  std::string dataset;
  std::string out;
  SegmentOptions segment;  ///< every method's parameters, the library's defaults
  std::string background;  ///< --background: the plate's file
  bool strict = false;     ///< --strict: implausible masks exit 1 (written, to be looked at)
} opt;

/// A key colour B, G, R (the library's order) as the command line writes it, R,G,B.
std::vector<int> rgbOf(const std::array<int, 3>& bgr) { return {bgr[2], bgr[1], bgr[0]}; }

std::string rgbText(const std::array<int, 3>& bgr) {
  return std::to_string(bgr[2]) + "," + std::to_string(bgr[1]) + "," + std::to_string(bgr[0]);
}

void setup(CLI::App& app) {
  app.description(
      "Segment every photograph of a data-set folder into a silhouette mask (255 = object,\n"
      "0 = backdrop) and write MASKDIR/<image name>.png. Methods:\n"
      "  threshold   brightest colour channel > --threshold (dark backdrop; the Middlebury\n"
      "              recipe is the default: 0.19, dilate 10 px, erode 7 px)\n"
      "  otsu        the same with Otsu's threshold per image\n"
      "  edges       Sobel edges, closed, regions enclosed by them flood-filled\n"
      "  background  difference from a photograph of the empty backdrop (--background)\n"
      "  colorkey    colour distance from the backdrop colour (--key, e.g. 0,0,255 blue;\n"
      "              without --key, the dominant colour of each image's border)\n"
      "Every method then dilates by --dilate and erodes by --erode (disc kernels).\n"
      "The foreground fraction and border colour of each view are printed and written to the\n"
      "--json report. A view whose foreground is below 0.5 % or above 90 % of the image is\n"
      "named in a warning; when most views are, the command fails (exit 2) and writes nothing.\n"
      "Examples:\n"
      "  vdbscan segment ../shared/data/middlebury/dinoSparseRing --out masks/dino\n"
      "  vdbscan segment shots --method colorkey --key 0,0,255 --dilate 2 --erode 2 --out shots/masks");
  SegmentOptions& so = opt.segment;
  app.add_option("DATASET", opt.dataset, "Folder of photographs (PNG, JPEG, PPM)")->required();
  app.add_option("--out", opt.out, "Mask folder (created)")->required();
  addEnumOption(app, "--method", so.method, "Segmentation method");
  app.add_option("--threshold", so.threshold, "threshold: brightest channel / 255 above this is object")
      ->capture_default_str();
  app.add_option("--dilate", so.dilate_px, "Dilation radius after segmenting, px")->capture_default_str();
  app.add_option("--erode", so.erode_px, "Erosion radius after the dilation, px")->capture_default_str();
  app.add_option("--edge-threshold", so.edge_threshold, "edges: gradient magnitude, grey levels per px")
      ->capture_default_str();
  app.add_option("--edge-close", so.edge_close_px, "edges: closing radius joining edge fragments, px")
      ->capture_default_str();
  app.add_option("--background", opt.background, "background: photograph of the empty backdrop");
  app.add_option("--difference", so.difference_threshold,
                 "background: largest channel difference / 255 above this is object")
      ->capture_default_str();
  app.add_option_function<std::vector<int>>(
         "--key",
         [&so](const std::vector<int>& rgb) {
           so.key_bgr = {rgb[2], rgb[1], rgb[0]};
           so.estimate_key = false;
         },
         "colorkey: backdrop colour R,G,B (0..255); default: estimated per image, the dominant "
         "colour of its border")
      ->delimiter(',')
      ->expected(3);
  app.add_option("--key-distance", so.key_distance, "colorkey: colour distance / 255 above this is object")
      ->capture_default_str();
  app.add_flag("--largest", so.largest_component, "Keep only the largest object region of each mask");
  addStrictFlag(app, &opt.strict);
}

int run(Context& ctx) {
  SegmentOptions so = opt.segment;
  so.parallelism = ctx.parallelism;
  if (so.method == SegmentMethod::Background) {
    if (opt.background.empty()) throw InputError("segment: --method background needs --background FILE");
    so.background = readImage(opt.background);
    ctx.addInput(opt.background);
  }
  so.validate();

  const std::vector<std::string> paths = listImageFiles(opt.dataset);
  ctx.addInput(opt.dataset);
  std::vector<cv::Mat> images;
  {
    Timer t(ctx, "read");
    for (const auto& p : paths) {
      images.push_back(readImage(p));
      if (so.method == SegmentMethod::Background && images.back().size() != so.background.size()) {
        throw InputError(p + ": image size differs from the background plate " + opt.background);
      }
    }
  }
  SegmentSummary summary;
  std::vector<cv::Mat> masks;
  std::vector<std::string> warnings;
  {
    Timer t(ctx, "segment");
    masks = segmentImages(images, so, &summary, ctx.progress);
    std::vector<std::string> names;
    for (const auto& p : paths) names.push_back(std::filesystem::path(p).stem().string());
    warnings = checkSegmentation(summary, so, names);  // InputError when most views are implausible
  }
  {
    Timer t(ctx, "write");
    for (std::size_t i = 0; i < paths.size(); ++i) {
      const std::string out =
          (std::filesystem::path(opt.out) / std::filesystem::path(paths[i]).stem()).string() + ".png";
      writeImage(out, masks[i]);
      ctx.addOutput(out);
    }
  }
  auto& p = ctx.report["parameters"];
  p["method"] = toString(so.method);
  p["threshold"] = so.threshold;
  p["dilate_px"] = so.dilate_px;
  p["erode_px"] = so.erode_px;
  if (so.method == SegmentMethod::Edges) {
    p["edge_threshold"] = so.edge_threshold;
    p["edge_close_px"] = so.edge_close_px;
  }
  if (so.method == SegmentMethod::Background) p["difference"] = so.difference_threshold;
  if (so.method == SegmentMethod::ColorKey) {
    p["key_rgb"] = so.estimate_key ? nlohmann::json("estimated") : nlohmann::json(rgbOf(so.key_bgr));
    p["key_distance"] = so.key_distance;
  }
  p["largest"] = so.largest_component;
  auto& s = ctx.report["summary"];
  s["views"] = paths.size();
  s["foreground_fraction"] = nlohmann::json::object();
  s["thresholds"] = nlohmann::json::object();
  s["border_rgb"] = nlohmann::json::object();
  s["key_estimated"] = summary.key_estimated;
  ctx.print("segmented " + std::to_string(paths.size()) + " images with " + toString(so.method) + " into " +
            opt.out);
  for (std::size_t i = 0; i < paths.size(); ++i) {
    const std::string name = std::filesystem::path(paths[i]).stem().string();
    s["foreground_fraction"][name] = summary.foreground_fraction[i];
    s["thresholds"][name] = summary.thresholds[i];
    s["border_rgb"][name] = rgbOf(summary.border_bgr[i]);
    std::ostringstream line;
    line.precision(4);
    line << "  " << name << ": foreground " << 100.0 * summary.foreground_fraction[i] << " %";
    if (so.method == SegmentMethod::Otsu) line << " (threshold " << summary.thresholds[i] << ")";
    line << ", border " << rgbText(summary.border_bgr[i]) << (summary.key_estimated ? " (the key)" : "");
    ctx.print(line.str());
  }
  for (const auto& w : warnings) ctx.print("warning: " + w);
  p["strict"] = opt.strict;
  return trustStatus(ctx, "segment", warnings, opt.strict);
}

const bool registered = registerCommand(
    {"segment", "Silhouette masks from photographs (threshold, Otsu, edges, ...)", 22, setup, run});

}  // namespace
}  // namespace vdbscan::cli
