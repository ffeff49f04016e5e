#include "vdbscan/multiview/measure_marks.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/io/image_io.h"

namespace vdbscan {

void MarkMeasurementOptions::validate() const {
  detection.validate();
  matching.validate();
  triangulation.validate();
  if (!(max_rms_px > 0)) throw InputError("MarkMeasurementOptions::max_rms_px must be > 0");
}

std::string MarkMeasurement::briefReport() const {
  std::ostringstream s;
  s << "marks per view:";
  for (const auto& m : marks) s << " " << m.size();
  s << "\n" << matching.briefReport();
  s << "\n" << points.size() << " points triangulated";
  if (dropped_rms) s << " (" << dropped_rms << " tracks dropped for reprojection error)";
  s << "\npair for the two-view result: " << pair_choice.reason;
  return s.str();
}

nlohmann::json MarkMeasurement::toJson() const {
  nlohmann::json j;
  j["views"] = nlohmann::json::array();
  for (size_t v = 0; v < views.size(); ++v) {
    const cv::Rect r = views[v].effectiveRegion();
    j["views"].push_back({{"name", views[v].name},
                          {"image", views[v].image},
                          {"region", {r.x, r.y, r.width, r.height}},
                          {"marks", v < marks.size() ? marks[v].size() : 0}});
  }
  j["matching"] = matching.toJson();
  j["matching"]["dropped_rms"] = dropped_rms;
  j["pair_choice"] = pair_choice.toJson();
  nlohmann::json list = nlohmann::json::array();
  double sigma_sum = 0;
  for (const MeasuredMark& p : points) {
    nlohmann::json jp;
    jp["views"] = p.views;
    nlohmann::json px = nlohmann::json::array();
    for (const auto& q : p.pixels) px.push_back({q.x(), q.y()});
    jp["pixels"] = px;
    jp["all_views"] = p.all_views.toJson();
    if (p.in_best_pair) jp["best_pair"] = p.best_pair.toJson();
    sigma_sum += std::sqrt(p.all_views.covariance.trace());
    list.push_back(std::move(jp));
  }
  j["points"] = list;
  j["point_count"] = points.size();
  j["mean_sigma"] = points.empty() ? 0.0 : sigma_sum / static_cast<double>(points.size());
  return j;
}

MarkMeasurement measureMarks(const std::vector<View>& views, const std::vector<cv::Mat>& images,
                             const MarkMeasurementOptions& options, Progress* progress) {
  options.validate();
  if (views.size() != images.size())
    throw InputError("measureMarks: " + std::to_string(views.size()) + " views for " +
                     std::to_string(images.size()) + " images");
  if (views.size() < 2) throw InputError("measureMarks: needs at least 2 views");
  for (size_t v = 0; v < views.size(); ++v) {
    if (images[v].cols != views[v].camera.width() || images[v].rows != views[v].camera.height())
      throw InputError("measureMarks: view " + std::to_string(v) + " ('" + views[v].name + "') has a " +
                       std::to_string(views[v].camera.width()) + "x" +
                       std::to_string(views[v].camera.height()) + " camera but a " +
                       std::to_string(images[v].cols) + "x" + std::to_string(images[v].rows) + " image");
  }
  MarkMeasurement out;
  out.views = views;
  out.marks.resize(views.size());
  {
    ProgressStage stage(progress, "detect marks");
    parallelFor(0, static_cast<std::int64_t>(views.size()), options.parallelism, {progress},
                [&](std::int64_t v) {
                  out.marks[v] = detectMarks(images[v], views[v].effectiveRegion(), options.detection);
                });
  }
  TriangulationOptions triangulation = options.triangulation;
  triangulation.parallelism = options.parallelism;
  CameraSet cameras;
  std::vector<std::vector<Eigen::Vector2d>> centres(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    cameras.push_back(views[v].camera);
    for (const Mark& m : out.marks[v]) centres[v].push_back(m.ellipse.center);
  }
  const std::vector<MarkTrack> tracks = matchAcrossViews(cameras, centres, options.matching, &out.matching);
  std::vector<PointObservations> obs;
  for (const MarkTrack& t : tracks) {
    PointObservations o;
    o.views = t.views;
    for (size_t k = 0; k < t.views.size(); ++k)
      o.pixels.push_back(centres[static_cast<size_t>(t.views[k])][static_cast<size_t>(t.marks[k])]);
    obs.push_back(std::move(o));
  }
  std::vector<TriangulatedPoint> all;
  {
    ProgressStage stage(progress, "triangulate");
    all = triangulatePoints(cameras, obs, triangulation, stage.get());
  }
  std::vector<std::vector<int>> views_of_point;
  std::vector<Eigen::Vector3d> points;
  std::vector<size_t> kept;
  for (size_t i = 0; i < all.size(); ++i) {
    if (!all[i].in_front || all[i].rms_px > options.max_rms_px) {
      ++out.dropped_rms;
      continue;
    }
    kept.push_back(i);
    views_of_point.push_back(obs[i].views);
    points.push_back(all[i].point_in_world);
  }
  out.pair_choice = choosePointPair(cameras, views_of_point, points);
  const PointPair* best = out.pair_choice.best();
  std::vector<PointObservations> pair_obs;
  std::vector<size_t> pair_index;
  for (size_t i : kept) {
    MeasuredMark m;
    m.views = obs[i].views;
    m.pixels = obs[i].pixels;
    m.all_views = all[i];
    if (best) {
      auto ia = std::find(m.views.begin(), m.views.end(), best->a),
           ib = std::find(m.views.begin(), m.views.end(), best->b);
      if (ia != m.views.end() && ib != m.views.end()) {
        PointObservations p;
        p.views = {best->a, best->b};
        p.pixels = {m.pixels[static_cast<size_t>(ia - m.views.begin())],
                    m.pixels[static_cast<size_t>(ib - m.views.begin())]};
        pair_obs.push_back(std::move(p));
        pair_index.push_back(out.points.size());
        m.in_best_pair = true;
      }
    }
    out.points.push_back(std::move(m));
  }
  const std::vector<TriangulatedPoint> two = triangulatePoints(cameras, pair_obs, triangulation, progress);
  for (size_t k = 0; k < two.size(); ++k) out.points[pair_index[k]].best_pair = two[k];
  return out;
}

MarkMeasurement measureMarks(const Dataset& dataset, const MarkMeasurementOptions& options,
                             Progress* progress) {
  options.validate();
  std::vector<cv::Mat> loaded(dataset.image_paths.size());
  std::vector<cv::Mat> images;
  images.reserve(dataset.views.size());
  for (std::size_t v = 0; v < dataset.views.size(); ++v) {
    const auto i = static_cast<std::size_t>(dataset.image_of_view.at(v));
    if (loaded[i].empty()) loaded[i] = readImage(dataset.image_paths[i], cv::IMREAD_GRAYSCALE);
    images.push_back(loaded[i]);
  }
  return measureMarks(dataset.views, images, options, progress);
}

}  // namespace vdbscan
