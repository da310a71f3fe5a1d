// Contact detection (coal) and the contact law; the same steps as src/vsa_pin/contact.py.
#include "contact.hpp"

#include <cmath>
#include <stdexcept>

#include <coal/collision.h>
#include <coal/shape/convex.h>
#include <coal/shape/geometric_shapes.h>

namespace vsa {

namespace {

std::shared_ptr<coal::CollisionGeometry> make_shape(int kind, const std::vector<double> &p, const Points &points) {
  auto need = [&](std::size_t k) {
    if (p.size() != k) throw std::invalid_argument("shape kind " + std::to_string(kind) + " takes " + std::to_string(k) + " parameters");
  };
  switch (kind) {
    case CONVEX: {
      if (points.rows() < 4) throw std::invalid_argument("a convex shape needs at least 4 points");
      auto pts = std::make_shared<std::vector<coal::Vec3s>>();
      for (Eigen::Index i = 0; i < points.rows(); ++i) pts->emplace_back(points(i, 0), points(i, 1), points(i, 2));
      const auto count = static_cast<unsigned int>(pts->size());
      return std::shared_ptr<coal::CollisionGeometry>(coal::ConvexBase::convexHull(pts, count, false, "Qt"));
    }
    case BOX: need(3); return std::make_shared<coal::Box>(p[0], p[1], p[2]);
    case SPHERE: need(1); return std::make_shared<coal::Sphere>(p[0]);
    case CAPSULE: need(2); return std::make_shared<coal::Capsule>(p[0], p[1]);
    case CYLINDER: need(2); return std::make_shared<coal::Cylinder>(p[0], p[1]);
    case HALFSPACE: need(4); return std::make_shared<coal::Halfspace>(coal::Vec3s(p[0], p[1], p[2]), p[3]);
    default: throw std::invalid_argument("unknown shape kind " + std::to_string(kind));
  }
}

}  // namespace

struct Object;
double gap(const Object &o, const Eigen::Vector3d &c);

struct LinkShape {
  int joint;
  Eigen::Matrix3d R;
  Eigen::Vector3d t, center;
  double radius;
  std::shared_ptr<coal::CollisionGeometry> shape;
  std::vector<Eigen::Vector3d> corners;  // a box's or a hull's corners in its frame (none: a round shape)
};

struct Object {
  int kind;
  bool halfspace;
  Eigen::Matrix3d R;  // the pose, for the broad phase
  Eigen::Vector3d t, half;  // box: half edges; capsule, cylinder: (r, half length, 0)
  Eigen::Vector3d normal = Eigen::Vector3d::Zero(), center;
  double offset = 0.0, radius, k, d, mu;
  double exponent = 0.0;  // Hunt-Crossley's e (0: the linear law)
  coal::Transform3s pose;
  std::shared_ptr<coal::CollisionGeometry> shape;
};

struct ContactSet {
  std::vector<LinkShape> links;
  std::vector<Object> objects;
  coal::CollisionRequest request;
  double slip = 1e-3;
  explicit ContactSet(double slip_velocity) : slip(slip_velocity) {
    request.enable_contact = true;
    request.num_max_contacts = 1;
    request.security_margin = 0.0;
  }
};

void ContactSetDeleter::operator()(ContactSet *c) const { delete c; }

ContactSetPtr new_contact_set(double slip_velocity) { return ContactSetPtr(new ContactSet(slip_velocity)); }

void add_link_shape(ContactSet &set, int joint, const Eigen::Matrix4d &placement, int kind, const std::vector<double> &params,
                    const Points &points, const Eigen::Vector3d &center, double radius) {
  LinkShape s;
  s.joint = joint;
  s.R = placement.topLeftCorner<3, 3>();
  s.t = placement.topRightCorner<3, 1>();
  s.center = center;
  s.radius = radius;
  s.shape = make_shape(kind, params, points);
  if (kind == CONVEX) {
    const auto &hull = static_cast<const coal::ConvexBase &>(*s.shape);
    for (const auto &v : *hull.points) s.corners.emplace_back(v[0], v[1], v[2]);
  } else if (kind == BOX) {
    const Eigen::Vector3d h = 0.5 * Eigen::Vector3d(params[0], params[1], params[2]);
    for (int sx : {-1, 1})
      for (int sy : {-1, 1})
        for (int sz : {-1, 1}) s.corners.emplace_back(sx * h[0], sy * h[1], sz * h[2]);
  }
  set.links.push_back(std::move(s));
}

void add_object(ContactSet &set, int kind, const std::vector<double> &params, const Points &points, const Eigen::Matrix4d &pose,
                const Eigen::Vector3d &center, double radius, double k, double d, double mu, double exponent) {
  Object o;
  o.kind = kind;
  o.halfspace = kind == HALFSPACE;
  o.R = pose.topLeftCorner<3, 3>();
  o.t = pose.topRightCorner<3, 1>();
  o.half.setZero();
  if (kind == BOX) o.half = 0.5 * Eigen::Vector3d(params[0], params[1], params[2]);
  if (kind == CAPSULE || kind == CYLINDER) o.half = Eigen::Vector3d(params[0], 0.5 * params[1], 0.0);
  if (o.halfspace) {
    o.normal = Eigen::Vector3d(params[0], params[1], params[2]);
    o.offset = params[3];
  }
  o.center = center;
  o.radius = radius;
  o.k = k;
  o.d = d;
  o.mu = mu;
  o.exponent = exponent;
  o.pose = coal::Transform3s(coal::Matrix3s(pose.topLeftCorner<3, 3>()), coal::Vec3s(pose.topRightCorner<3, 1>()));
  o.shape = make_shape(kind, params, points);
  set.objects.push_back(std::move(o));
}

// distance [m] from c to the object (<= 0 inside; a mesh: to its bounding sphere), as contact._gaps
double gap(const Object &o, const Eigen::Vector3d &c) {
  if (o.halfspace) return c.dot(o.normal) - o.offset;
  if (o.kind == BOX || o.kind == CAPSULE || o.kind == CYLINDER) {
    const Eigen::Vector3d local = o.R.transpose() * (c - o.t);
    if (o.kind == BOX) return (local - local.cwiseMax(-o.half).cwiseMin(o.half)).norm();
    const Eigen::Vector3d axis(0.0, 0.0, std::min(std::max(local[2], -o.half[1]), o.half[1]));
    return (local - axis).norm() - o.half[0];
  }
  return (c - o.center).norm() - o.radius;
}

// contact._flat_contact: the corners' depths against a half-space, or against a box by its face
// when that is exact (the deepest corner within the face by the overlap D, D <= the half edge);
// false: ask coal. `n` is the normal from the link into the object.
bool flat_contact(const Object &o, const std::vector<Eigen::Vector3d> &world, Eigen::Vector3d &n, std::vector<double> &depth) {
  depth.resize(world.size());
  if (o.halfspace) {
    n = -o.normal;
    for (std::size_t i = 0; i < world.size(); ++i) depth[i] = o.offset - world[i].dot(o.normal);
    return true;
  }
  if (o.kind != BOX) return false;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = Eigen::Vector3d::Constant(-INFINITY);
  std::vector<Eigen::Vector3d> local(world.size());
  for (std::size_t i = 0; i < world.size(); ++i) {
    local[i] = o.R.transpose() * (world[i] - o.t);
    lo = lo.cwiseMin(local[i]);
    hi = hi.cwiseMax(local[i]);
  }
  double overlap[6];
  for (int k = 0; k < 3; ++k) {
    overlap[k] = o.half[k] - lo[k];      // faces +x +y +z
    overlap[k + 3] = o.half[k] + hi[k];  // faces -x -y -z
  }
  int face = 0;
  for (int f = 1; f < 6; ++f)
    if (overlap[f] < overlap[face]) face = f;
  const double D = overlap[face];
  if (D <= 0.0) {  // an axis of the box separates them
    n.setZero();
    std::fill(depth.begin(), depth.end(), -1.0);
    return true;
  }
  const int k = face % 3;
  const double sign = face < 3 ? 1.0 : -1.0;
  std::size_t deepest = 0;
  for (std::size_t i = 1; i < local.size(); ++i)
    if (sign * local[i][k] < sign * local[deepest][k]) deepest = i;
  if (D > o.half[k]) return false;
  for (int j = 0; j < 3; ++j)
    if (j != k && std::abs(local[deepest][j]) > o.half[j] - D) return false;
  n = -sign * o.R.col(k);
  for (std::size_t i = 0; i < local.size(); ++i) depth[i] = o.half[k] - sign * local[i][k];
  return true;
}

const char *coal_version() { return COAL_VERSION; }

int object_count(const ContactSet &set) { return static_cast<int>(set.objects.size()); }
int link_shape_count(const ContactSet &set) { return static_cast<int>(set.links.size()); }

int contact_wrenches(const ContactSet &set, const std::vector<JointMotion> &joints, bool velocity, std::vector<Wrench> *wrench,
                     ObjectTotals *totals) {
  const std::size_t m = set.objects.size();
  std::vector<double> weight(totals ? m : 0, 0.0);
  std::vector<Eigen::Vector3d> world;
  std::vector<double> depths;
  int touching = 0;
  for (std::size_t o = 0; o < m; ++o) {
    const Object &obj = set.objects[o];
    for (std::size_t g = 0; g < set.links.size(); ++g) {
      const LinkShape &s = set.links[g];
      const JointMotion &J = joints[static_cast<std::size_t>(s.joint)];
      const Eigen::Vector3d c = J.R * s.center + J.p;  // broad phase: bounding spheres
      if (gap(obj, c) > s.radius) continue;
      const Eigen::Matrix3d R = J.R * s.R;
      const Eigen::Vector3d t = J.R * s.t + J.p;
      // one touching point: the law of contact.py, F_n = max(0, k delta + d n.v_p), regularised Coulomb friction
      auto touch = [&](const Eigen::Vector3d &n, double depth, const Eigen::Vector3d &p) {
        const double power = obj.exponent > 0.0 ? std::pow(depth, obj.exponent) : depth;  // Hunt-Crossley: k delta^e, d delta^e delta'
        const double scale = power / depth, damp = obj.exponent > 0.0 ? power : 1.0;
        Eigen::Vector3d f;
        if (!velocity) {
          f = -(obj.k * scale * depth) * n;
        } else {
          const Eigen::Vector3d vp = J.v + J.w.cross(p);
          const double rate = n.dot(vp);
          const double fn = std::max(0.0, obj.k * scale * depth + obj.d * damp * rate);
          f = -fn * n;
          if (obj.mu > 0.0 && fn > 0.0) {
            const Eigen::Vector3d vt = vp - rate * n;
            const double sv = std::sqrt(vt.dot(vt)) / set.slip;
            const double gain = sv > 1e-12 ? std::tanh(sv) / sv : 1.0;
            f = f - (obj.mu * fn * gain / set.slip) * vt;
          }
        }
        ++touching;
        if (wrench) {
          Wrench &w = (*wrench)[static_cast<std::size_t>(s.joint)];
          w.head<3>() += f;
          w.tail<3>() += p.cross(f);
        }
        if (totals) {
          for (int a = 0; a < 3; ++a) totals->force[3 * o + a] += f[a];
          const double wgt = f.norm() + 1e-300;
          if (weight[o] == 0.0)
            for (int a = 0; a < 3; ++a) totals->point[3 * o + a] = 0.0;
          for (int a = 0; a < 3; ++a) totals->point[3 * o + a] += wgt * p[a];
          weight[o] += wgt;
          totals->depth[o] = std::max(totals->depth[o], depth);
          totals->energy += obj.exponent > 0.0 ? obj.k * std::pow(depth, obj.exponent + 1.0) / (obj.exponent + 1.0)
                                               : 0.5 * obj.k * depth * depth;
        }
      };
      if (!s.corners.empty() && (obj.halfspace || obj.kind == BOX)) {  // exact without coal where it can be
        world.resize(s.corners.size());
        for (std::size_t i = 0; i < world.size(); ++i) world[i] = R * s.corners[i] + t;
        Eigen::Vector3d n;
        if (flat_contact(obj, world, n, depths)) {
          for (std::size_t i = 0; i < world.size(); ++i)
            if (depths[i] > 0.0) touch(n, depths[i], world[i]);
          continue;
        }
      }
      coal::CollisionResult result;
      coal::collide(s.shape.get(), coal::Transform3s(R, t), obj.shape.get(), obj.pose, set.request, result);
      if (!result.isCollision()) continue;
      const coal::Contact &hit = result.getContact(0);
      const double deepest = -hit.penetration_depth;
      if (!(deepest > 0.0)) continue;
      const Eigen::Vector3d n = hit.normal;
      if (s.corners.empty()) {  // a round shape: coal's deepest point
        touch(n, deepest, hit.nearest_points[0]);
        continue;
      }
      const Eigen::Vector3d surface = hit.nearest_points[1];
      for (const auto &c : s.corners) {  // every corner past the object's surface plane
        const Eigen::Vector3d p = R * c + t;
        const double depth = (p - surface).dot(n);
        if (depth > 0.0) touch(n, depth, p);
      }
    }
  }
  if (totals)
    for (std::size_t o = 0; o < m; ++o)
      if (weight[o] > 0.0)
        for (int a = 0; a < 3; ++a) totals->point[3 * o + a] /= weight[o];
  return touching;
}

}  // namespace vsa
