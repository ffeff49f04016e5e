// `vdbscan segment DATASET --method NAME --out MASKDIR`: silhouette masks from photographs.
#include <algorithm>
#include <filesystem>
#include <sstream>

#include "command.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/turntable/segmentation.h"

namespace vdbscan::cli {
namespace {

struct SegmentCliOptions {
  std::string dataset;
  std::string out;
  std::string method = "threshold";
  double threshold = 0.19;
  int dilate = 10;
  int erode = 7;
  double edge_threshold = 12.0;
  int edge_close = 3;
  std::string background;
  double difference = 0.1;
  std::vector<int> key = {0, 0, 255};
  double key_distance = 0.35;
  bool largest = false;
} opt;

void setup(CLI::App& app) {
  app.description(
      "Segment every photograph of a data-set folder into a silhouette mask (255 = object,\n"
      "0 = backdrop) and write MASKDIR/<image name>.png. Methods:\n"
      "  threshold   brightest colour channel > --threshold (dark backdrop; the Middlebury\n"
      "              recipe is the default: 0.19, dilate 10 px, erode 7 px)\n"
      "  otsu        the same with Otsu's threshold per image\n"
      "  edges       Sobel edges, closed, regions enclosed by them flood-filled\n"
      "  background  difference from a photograph of the empty backdrop (--background)\n"
      "  colorkey    colour distance from the backdrop colour (--key, e.g. 0,0,255 blue)\n"
      "Every method then dilates by --dilate and erodes by --erode (disc kernels).\n"
      "The foreground fraction of each view is printed and written to the --json report.\n"
      "Examples:\n"
      "  vdbscan segment ../shared/data/middlebury/dinoSparseRing --out masks/dino\n"
      "  vdbscan segment shots --method colorkey --key 0,0,255 --dilate 2 --erode 2 --out shots/masks");
  app.add_option("DATASET", opt.dataset, "Folder of photographs (PNG, JPEG, PPM)")->required();
  app.add_option("--out", opt.out, "Mask folder (created)")->required();
  app.add_option("--method", opt.method, "threshold|otsu|edges|background|colorkey")
      ->capture_default_str()
      ->check(CLI::IsMember({"threshold", "otsu", "edges", "background", "colorkey"}));
  app.add_option("--threshold", opt.threshold, "threshold: brightest channel / 255 above this is object")
      ->capture_default_str();
  app.add_option("--dilate", opt.dilate, "Dilation radius after segmenting, px")->capture_default_str();
  app.add_option("--erode", opt.erode, "Erosion radius after the dilation, px")->capture_default_str();
  app.add_option("--edge-threshold", opt.edge_threshold, "edges: gradient magnitude, grey levels per px")
      ->capture_default_str();
  app.add_option("--edge-close", opt.edge_close, "edges: closing radius joining edge fragments, px")
      ->capture_default_str();
  app.add_option("--background", opt.background, "background: photograph of the empty backdrop");
  app.add_option("--difference", opt.difference, "background: largest channel difference / 255 above this is object")
      ->capture_default_str();
  app.add_option("--key", opt.key, "colorkey: backdrop colour R,G,B (0..255)")->delimiter(',')->expected(3);
  app.add_option("--key-distance", opt.key_distance, "colorkey: colour distance / 255 above this is object")
      ->capture_default_str();
  app.add_flag("--largest", opt.largest, "Keep only the largest object region of each mask");
}

std::vector<std::string> listImages(const std::string& folder) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(folder)) throw IoError(folder + ": not a folder");
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(folder)) {
    if (!e.is_regular_file()) continue;
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".ppm" || ext == ".pgm" || ext == ".pnm") {
      out.push_back(e.path().string());
    }
  }
  std::sort(out.begin(), out.end());
  if (out.empty()) throw InputError(folder + ": no image (PNG, JPEG, PPM, PGM) in the folder");
  return out;
}

int run(Context& ctx) {
  SegmentOptions so;
  so.method = parseSegmentMethod(opt.method);
  so.threshold = opt.threshold;
  so.dilate_px = opt.dilate;
  so.erode_px = opt.erode;
  so.edge_threshold = opt.edge_threshold;
  so.edge_close_px = opt.edge_close;
  so.difference_threshold = opt.difference;
  so.key_bgr = {opt.key[2], opt.key[1], opt.key[0]};
  so.key_distance = opt.key_distance;
  so.largest_component = opt.largest;
  if (so.method == SegmentMethod::Background) {
    if (opt.background.empty()) throw InputError("segment: --method background needs --background FILE");
    so.background = readImage(opt.background);
    ctx.addInput(opt.background);
  }
  std::string why;
  if (!so.validate(&why)) throw InputError("segment: " + why);

  const std::vector<std::string> paths = listImages(opt.dataset);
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
  {
    Timer t(ctx, "segment");
    masks = segmentImages(images, so, &summary, ctx.parallelism, ctx.progress);
  }
  {
    Timer t(ctx, "write");
    for (std::size_t i = 0; i < paths.size(); ++i) {
      const std::string out = (std::filesystem::path(opt.out) / std::filesystem::path(paths[i]).stem()).string() + ".png";
      writeImage(out, masks[i]);
      ctx.addOutput(out);
    }
  }
  auto& p = ctx.report["parameters"];
  p["method"] = opt.method;
  p["threshold"] = opt.threshold;
  p["dilate_px"] = opt.dilate;
  p["erode_px"] = opt.erode;
  if (so.method == SegmentMethod::Edges) {
    p["edge_threshold"] = opt.edge_threshold;
    p["edge_close_px"] = opt.edge_close;
  }
  if (so.method == SegmentMethod::Background) p["difference"] = opt.difference;
  if (so.method == SegmentMethod::ColorKey) {
    p["key_rgb"] = opt.key;
    p["key_distance"] = opt.key_distance;
  }
  p["largest"] = opt.largest;
  auto& s = ctx.report["summary"];
  s["views"] = paths.size();
  s["foreground_fraction"] = nlohmann::json::object();
  s["thresholds"] = nlohmann::json::object();
  ctx.print("segmented " + std::to_string(paths.size()) + " images with " + opt.method + " into " + opt.out);
  for (std::size_t i = 0; i < paths.size(); ++i) {
    const std::string name = std::filesystem::path(paths[i]).stem().string();
    s["foreground_fraction"][name] = summary.foreground_fraction[i];
    s["thresholds"][name] = summary.thresholds[i];
    std::ostringstream line;
    line.precision(4);
    line << "  " << name << ": foreground " << 100.0 * summary.foreground_fraction[i] << " %";
    if (so.method == SegmentMethod::Otsu) line << " (threshold " << summary.thresholds[i] << ")";
    ctx.print(line.str());
  }
  return kExitOk;
}

const bool registered =
    registerCommand({"segment", "Silhouette masks from photographs (threshold, Otsu, edges, ...)", 22, setup, run});

}  // namespace
}  // namespace vdbscan::cli
