#include "vdbscan/synth/mark_rig.h"

#include <cmath>

#include "photo_internal.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/parallel.h"

namespace vdbscan {

MarkTarget gridMarkTarget(int cols, int rows, double spacing, double radius,
                          const std::vector<double>& heights) {
  if (cols < 1 || rows < 1 || !(spacing > 0) || !(radius > 0) || radius * 2 >= spacing || heights.empty())
    throw InputError("gridMarkTarget: needs cols, rows >= 1, 0 < 2 radius < spacing and at least one height");
  MarkTarget t;
  t.radius = radius;
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < cols; ++i)
      t.centers_in_world.emplace_back((i - (cols - 1) / 2.0) * spacing, (j - (rows - 1) / 2.0) * spacing,
                                      heights[static_cast<size_t>(j) % heights.size()]);
  return t;
}

std::vector<View> mirrorRigViews(int width, int height, double focal_px, double distance,
                                 double elevation_deg, double azimuth_jitter_deg, double k1) {
  if (width < 8 || height < 8 || !(focal_px > 0) || !(distance > 0) ||
      !(elevation_deg > 0 && elevation_deg < 90))
    throw InputError("mirrorRigViews: bad image size, focal length, distance or elevation");
  std::vector<View> views;
  const double jitter[4] = {1, -1, 0.5, -0.5};
  const int qw = width / 2, qh = height / 2;
  for (int k = 0; k < 4; ++k) {
    const double az = (90.0 * k + azimuth_jitter_deg * jitter[k]) * M_PI / 180,
                 el = elevation_deg * M_PI / 180;
    const Eigen::Vector3d c =
        distance * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    const cv::Rect region((k % 2) * qw, (k / 2) * qh, qw, qh);
    Eigen::Matrix3d K;
    K << focal_px, 0, region.x + (qw - 1) / 2.0, 0, focal_px, region.y + (qh - 1) / 2.0, 0, 0, 1;
    Distortion d;
    d.k1 = k1;
    View v;
    v.camera = Camera::lookAt(c, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), K, width, height, d);
    v.name = "mirror" + std::to_string(k);
    v.camera.setName(v.name);
    v.region = region;
    views.push_back(std::move(v));
  }
  return views;
}

void MarkRenderOptions::validate() const {
  if (supersampling < 1 || supersampling > 16)
    throw InputError("MarkRenderOptions::supersampling must be in 1..16");
  if (!(blur_sigma_px >= 0)) throw InputError("MarkRenderOptions::blur_sigma_px must be >= 0");
  if (!(noise_sigma >= 0)) throw InputError("MarkRenderOptions::noise_sigma must be >= 0");
}

cv::Mat renderMarkImage(const std::vector<View>& views, const MarkTarget& target,
                        const MarkRenderOptions& options) {
  options.validate();
  if (views.empty()) throw InputError("renderMarkImage: no view");
  const int width = views[0].camera.width(), height = views[0].camera.height();
  cv::Mat img(height, width, CV_32F, cv::Scalar(options.background_grey));
  const double r2 = target.radius * target.radius;
  for (const View& view : views) {
    const cv::Rect region = view.effectiveRegion() & cv::Rect(0, 0, width, height);
    const Camera& cam = view.camera;
    // Only pixels near a mark's image can differ from the background.
    cv::Mat near = cv::Mat::zeros(height, width, CV_8U);
    for (const Eigen::Vector3d& c : target.centers_in_world) {
      Eigen::Vector2d lo(1e18, 1e18), hi(-1e18, -1e18);
      for (int k = 0; k < 32; ++k) {
        const double a = k * M_PI / 16;
        Eigen::Vector2d px;
        if (!cam.project(c + target.radius * Eigen::Vector3d(std::cos(a), std::sin(a), 0), &px)) continue;
        lo = lo.cwiseMin(px);
        hi = hi.cwiseMax(px);
      }
      if (lo.x() > hi.x()) continue;
      const cv::Rect box(static_cast<int>(std::floor(lo.x())) - 2, static_cast<int>(std::floor(lo.y())) - 2,
                         static_cast<int>(hi.x() - lo.x()) + 6, static_cast<int>(hi.y() - lo.y()) + 6);
      near(box & region).setTo(1);
    }
    parallelFor(region.y, region.y + region.height, options.parallelism, {}, [&](std::int64_t yy) {
      const int y = static_cast<int>(yy);
      float* row = img.ptr<float>(y);
      const std::uint8_t* mask = near.ptr<std::uint8_t>(y);
      const int n = options.supersampling;
      for (int x = region.x; x < region.x + region.width; ++x) {
        if (!mask[x]) continue;
        int dark = 0;
        for (int sy = 0; sy < n; ++sy)
          for (int sx = 0; sx < n; ++sx) {
            const Eigen::Vector2d px(x - 0.5 + (sx + 0.5) / n, y - 0.5 + (sy + 0.5) / n);
            const Ray ray = cam.ray(px);
            if (std::abs(ray.direction.z()) < 1e-12) continue;
            // The background plane is z = 0; a mark in front of it (smaller ray parameter) wins.
            double nearest = -ray.origin.z() / ray.direction.z();
            bool hit = false;
            for (const Eigen::Vector3d& c : target.centers_in_world) {
              const double t = (c.z() - ray.origin.z()) / ray.direction.z();
              if (t <= 0 || t > nearest + 1e-9) continue;
              if ((ray.at(t) - c).squaredNorm() <= r2) nearest = t, hit = true;
            }
            dark += hit;
          }
        const double f = static_cast<double>(dark) / (n * n);
        row[x] =
            static_cast<float>(options.background_grey + f * (options.mark_grey - options.background_grey));
      }
    });
  }
  return photo_internal::photograph(img, options.blur_sigma_px, options.noise_sigma, options.seed);
}

}  // namespace vdbscan
