#include "vdbscan/geometry/raycaster.h"

#include <embree3/rtcore.h>

#include <cmath>
#include <string>

#include "vdbscan/core/error.h"

namespace vdbscan {

struct RayCaster::Impl {
  Mesh mesh;
  Eigen::AlignedBox3d bounds;
  // Embree stores float vertices relative to this point (the centre of the bounds), so that
  // float rounding is relative to the object's size, not to its distance from the origin.
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  void toEmbree(const Ray& ray, double t_min, double t_max, RTCRay* r) const {
    const Eigen::Vector3d o = ray.origin - offset;
    r->org_x = static_cast<float>(o.x());
    r->org_y = static_cast<float>(o.y());
    r->org_z = static_cast<float>(o.z());
    r->dir_x = static_cast<float>(ray.direction.x());
    r->dir_y = static_cast<float>(ray.direction.y());
    r->dir_z = static_cast<float>(ray.direction.z());
    // The float traversal may be off by a few ulps: widen its interval slightly and apply the
    // exact bounds to the refined double distance afterwards.
    const double slack = 1e-5 * (std::abs(t_min) + o.norm() + bounds.diagonal().norm()) + 1e-30;
    r->tnear = static_cast<float>(std::max(0.0, t_min - slack));
    r->tfar =
        std::isfinite(t_max) ? static_cast<float>(t_max + slack) : std::numeric_limits<float>::infinity();
    r->time = 0;
    r->mask = 0xFFFFFFFFu;
    r->id = 0;
    r->flags = 0;
  }
};

namespace {

[[noreturn]] void embreeFailed(RTCDevice device, const std::string& what) {
  throw Error("Embree: " + what + " failed (error " + std::to_string(rtcGetDeviceError(device)) + ")");
}

}  // namespace

RayCaster::RayCaster(const Mesh& input) : impl_(std::make_unique<Impl>()) {
  input.validate("ray caster mesh");
  Mesh& mesh = impl_->mesh;
  mesh.vertices = input.vertices;
  mesh.triangles = input.triangles;
  mesh.quads = input.quads;
  mesh.colors = input.colors;
  mesh.triangulate();
  if (mesh.triangles.empty()) throw InputError("ray caster mesh: no faces to cast rays against");
  impl_->bounds = mesh.bounds();
  impl_->offset = impl_->bounds.center();

  impl_->device = rtcNewDevice(nullptr);
  if (!impl_->device) throw Error("Embree: cannot create a device");
  RTCDevice device = impl_->device;
  impl_->scene = rtcNewScene(device);
  if (!impl_->scene) embreeFailed(device, "rtcNewScene");
  // Robust mode makes the traversal watertight: no ray slips between two triangles sharing
  // an edge, which would punch pin-holes into silhouettes.
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);

  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  if (!geom) embreeFailed(device, "rtcNewGeometry");
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                         3 * sizeof(float), mesh.vertices.size()));
  auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                            3 * sizeof(unsigned), mesh.triangles.size()));
  if (!vb || !ib) {
    rtcReleaseGeometry(geom);
    embreeFailed(device, "buffer allocation");
  }
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3d p = mesh.vertices[i] - impl_->offset;
    vb[3 * i] = static_cast<float>(p.x());
    vb[3 * i + 1] = static_cast<float>(p.y());
    vb[3 * i + 2] = static_cast<float>(p.z());
  }
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    for (int k = 0; k < 3; ++k) ib[3 * i + k] = static_cast<unsigned>(mesh.triangles[i][k]);
  }
  rtcCommitGeometry(geom);
  rtcAttachGeometry(impl_->scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(impl_->scene);
  if (rtcGetDeviceError(device) != RTC_ERROR_NONE) embreeFailed(device, "scene build");
}

RayCaster::~RayCaster() = default;
RayCaster::RayCaster(RayCaster&&) noexcept = default;
RayCaster& RayCaster::operator=(RayCaster&&) noexcept = default;

bool RayCaster::intersect(const Ray& ray, RayHit* hit, double t_min, double t_max) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  impl_->toEmbree(ray, t_min, t_max, &rh.ray);
  Eigen::Vector3d n;
  double n_len = 0, t = 0;
  // The widened float interval can return a hit just short of t_min (a shadow ray's own
  // surface): then ask again beyond it, a few times at most.
  for (int attempt = 0;; ++attempt) {
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    const float tfar = rh.ray.tfar;
    rtcIntersect1(impl_->scene, &context, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    // Refine in double against the triangle Embree found: the plane equation gives t, and
    // the barycentrics follow from the hit point (normal equations of the edge vectors).
    const auto& tri = impl_->mesh.triangles[rh.hit.primID];
    const Eigen::Vector3d& v0 = impl_->mesh.vertices[tri[0]];
    n = (impl_->mesh.vertices[tri[1]] - v0).cross(impl_->mesh.vertices[tri[2]] - v0);
    n_len = n.norm();
    const double denom = n.dot(ray.direction);
    t = rh.ray.tfar;
    // A grazing ray makes the plane solve ill-conditioned: keep Embree's distance then.
    if (std::abs(denom) > 1e-9 * n_len) t = n.dot(v0 - ray.origin) / denom;
    if (t >= t_max) return false;
    if (t > t_min) break;
    if (attempt == 8) return false;
    rh.ray.tnear = std::nextafter(rh.ray.tfar, std::numeric_limits<float>::infinity());
    rh.ray.tfar = tfar;
  }
  const auto& tri = impl_->mesh.triangles[rh.hit.primID];
  const Eigen::Vector3d& v0 = impl_->mesh.vertices[tri[0]];
  const Eigen::Vector3d e1 = impl_->mesh.vertices[tri[1]] - v0;
  const Eigen::Vector3d e2 = impl_->mesh.vertices[tri[2]] - v0;
  const Eigen::Vector3d p = ray.origin + t * ray.direction;
  const Eigen::Vector3d w = p - v0;
  const double d11 = e1.dot(e1), d12 = e1.dot(e2), d22 = e2.dot(e2);
  const double w1 = w.dot(e1), w2 = w.dot(e2);
  const double det = d11 * d22 - d12 * d12;
  RayHit out;
  out.t = t;
  out.triangle = static_cast<int>(rh.hit.primID);
  if (det > 0) {
    out.u = (d22 * w1 - d12 * w2) / det;
    out.v = (d11 * w2 - d12 * w1) / det;
  } else {
    out.u = rh.hit.u;
    out.v = rh.hit.v;
  }
  out.point = p;
  out.normal = n_len > 0 ? Eigen::Vector3d(n / n_len) : Eigen::Vector3d::Zero();
  *hit = out;
  return true;
}

bool RayCaster::occluded(const Ray& ray, double t_min, double t_max) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay r;
  // Occlusion has no refinement step, so Embree's interval must not be widened here beyond
  // the float rounding of the bounds themselves.
  impl_->toEmbree(ray, t_min, t_max, &r);
  r.tnear = static_cast<float>(t_min);
  r.tfar = std::isfinite(t_max) ? static_cast<float>(t_max) : std::numeric_limits<float>::infinity();
  rtcOccluded1(impl_->scene, &context, &r);
  return r.tfar == -std::numeric_limits<float>::infinity();
}

bool RayCaster::contains(const Eigen::Vector3d& point) const {
  static const Eigen::Vector3d directions[3] = {Eigen::Vector3d(0.5773, 0.5774, 0.5775).normalized(),
                                                Eigen::Vector3d(-0.2113, 0.7887, -0.5774).normalized(),
                                                Eigen::Vector3d(0.8165, -0.4082, -0.4083).normalized()};
  int inside = 0;
  for (const auto& d : directions) {
    RayHit hit;
    if (intersect(Ray{point, d}, &hit) && !hit.frontFacing(d)) ++inside;
  }
  return inside >= 2;
}

const Mesh& RayCaster::mesh() const { return impl_->mesh; }
std::size_t RayCaster::triangleCount() const { return impl_->mesh.triangles.size(); }
Eigen::AlignedBox3d RayCaster::bounds() const { return impl_->bounds; }

}  // namespace vdbscan
