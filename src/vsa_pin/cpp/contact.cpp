// Contact detection (coal) and the contact law; the same steps as src/vsa_pin/contact.py.
#include "contact.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <coal/collision.h>
#include <coal/shape/convex.h>
#include <coal/shape/geometric_shapes.h>

namespace vsa {

namespace {

constexpr double SLIP_TIME = 1e-3;   // [s] the friction's slope at rest is at most m / this (contact.SLIP_TIME)
constexpr double DEPTH_NORM = 32.0;  // p of a pair's depth, the p-norm of its points' depths (contact.DEPTH_NORM)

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

constexpr std::size_t CLUSTER_SIZE = 12;  // corners per cluster, at most

}  // namespace

// A group of a shape's corners and a sphere around them, in the shape's frame: a cluster whose sphere
// misses an object has no corner inside it, so only the corners of the clusters that reach it are
// looked at (touching_corners).
struct Cluster {
  Eigen::Vector3d center;
  double radius;
  std::size_t begin, end;  // its corners: order[begin, end)
};

struct LinkShape {
  int joint;
  Eigen::Matrix3d R;
  Eigen::Vector3d t, center;
  double radius, mass;  // bounding sphere; smallest effective mass [kg]
  std::shared_ptr<coal::CollisionGeometry> shape;
  std::vector<Eigen::Vector3d> corners;  // a box's or a hull's corners in its frame (none: a round shape)
  std::vector<Cluster> clusters;         // the corners, in groups of at most CLUSTER_SIZE
  std::vector<std::size_t> order;        // the corners' indices, cluster by cluster
  double reach = 0.0;                    // the farthest corner from the shape's origin, at most [m]
  Eigen::Vector3d box_center = Eigen::Vector3d::Zero(), box_half = Eigen::Vector3d::Zero();  // the corners' bounding box
};

struct Object {
  int kind;
  bool halfspace;
  Eigen::Matrix3d R;  // the pose, for the broad phase
  Eigen::Vector3d t, half;  // box: half edges; capsule, cylinder: (r, half length, 0)
  Eigen::Vector3d normal = Eigen::Vector3d::Zero(), center;
  double offset = 0.0, normal_norm = 0.0, radius, k, d, mu;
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

// splits corners order[begin, end) at the median of their longest extent until each part has at most
// CLUSTER_SIZE, and appends each part with the sphere about its bounding box's centre
static void group(const std::vector<Eigen::Vector3d> &corners, std::vector<std::size_t> &order, std::size_t begin,
                  std::size_t end, std::vector<Cluster> &out) {
  Eigen::Vector3d lo = corners[order[begin]], hi = lo;
  for (std::size_t k = begin + 1; k < end; ++k) {
    lo = lo.cwiseMin(corners[order[k]]);
    hi = hi.cwiseMax(corners[order[k]]);
  }
  if (end - begin <= CLUSTER_SIZE) {
    Cluster c{0.5 * (lo + hi), 0.0, begin, end};
    for (std::size_t k = begin; k < end; ++k) c.radius = std::max(c.radius, (corners[order[k]] - c.center).norm());
    out.push_back(c);
    return;
  }
  Eigen::Index axis;
  (hi - lo).maxCoeff(&axis);
  const std::size_t mid = begin + (end - begin) / 2;
  std::nth_element(order.begin() + static_cast<std::ptrdiff_t>(begin), order.begin() + static_cast<std::ptrdiff_t>(mid),
                   order.begin() + static_cast<std::ptrdiff_t>(end),
                   [&](std::size_t a, std::size_t b) { return corners[a][axis] < corners[b][axis]; });
  group(corners, order, begin, mid, out);
  group(corners, order, mid, end, out);
}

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
  if (params.empty()) throw std::invalid_argument("a link shape's parameters end with its effective mass");
  s.mass = params.back();
  const std::vector<double> dims(params.begin(), params.end() - 1);
  s.shape = make_shape(kind, dims, points);
  if (kind == CONVEX) {
    const auto &hull = static_cast<const coal::ConvexBase &>(*s.shape);
    for (const auto &v : *hull.points) s.corners.emplace_back(v[0], v[1], v[2]);
  } else if (kind == BOX) {
    const Eigen::Vector3d h = 0.5 * Eigen::Vector3d(dims[0], dims[1], dims[2]);
    for (int sx : {-1, 1})
      for (int sy : {-1, 1})
        for (int sz : {-1, 1}) s.corners.emplace_back(sx * h[0], sy * h[1], sz * h[2]);
  }
  if (!s.corners.empty()) {
    s.order.resize(s.corners.size());
    for (std::size_t i = 0; i < s.order.size(); ++i) s.order[i] = i;
    group(s.corners, s.order, 0, s.order.size(), s.clusters);
    for (const Cluster &c : s.clusters) s.reach = std::max(s.reach, c.center.norm() + c.radius);
    Eigen::Vector3d lo = s.corners[0], hi = lo;
    for (const auto &c : s.corners) {
      lo = lo.cwiseMin(c);
      hi = hi.cwiseMax(c);
    }
    s.box_center = 0.5 * (lo + hi);
    s.box_half = 0.5 * (hi - lo);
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
    o.normal_norm = o.normal.norm();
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

namespace {

// whether a sphere of radius r about c misses the object (a mesh: its bounding sphere), as contact._gaps > r: the
// distance from c to the object beyond r, compared squared (no square root)
bool misses(const Object &o, const Eigen::Vector3d &c, double r) {
  if (o.halfspace) return c.dot(o.normal) - o.offset > r;
  if (o.kind == BOX || o.kind == CAPSULE || o.kind == CYLINDER) {
    const Eigen::Vector3d local = o.R.transpose() * (c - o.t);
    if (o.kind == BOX) return (local - local.cwiseMax(-o.half).cwiseMin(o.half)).squaredNorm() > r * r;
    const Eigen::Vector3d axis(0.0, 0.0, std::min(std::max(local[2], -o.half[1]), o.half[1]));
    const double reach = r + o.half[0];
    return (local - axis).squaredNorm() > reach * reach;
  }
  const double reach = r + o.radius;
  return (c - o.center).squaredNorm() > reach * reach;
}

// one corner's penetration into a box (<= 0 outside: the depth below its nearest face, contact._corner_depths),
// its normal from the link into the box, and in inside[6] its depth below each face (+x +y +z -x -y -z)
inline double box_depth(const Object &o, const Eigen::Vector3d &world, double inside[6], Eigen::Vector3d &normal) {
  const Eigen::Vector3d local = o.R.transpose() * (world - o.t);
  for (int k = 0; k < 3; ++k) {
    inside[k] = o.half[k] - local[k];      // below the faces +x +y +z
    inside[k + 3] = o.half[k] + local[k];  // and -x -y -z
  }
  int face = 0;
  for (int f = 1; f < 6; ++f)
    if (inside[f] < inside[face]) face = f;
  normal = -(face < 3 ? 1.0 : -1.0) * o.R.col(face % 3);
  return inside[face];
}

// contact._corner_depths: each corner's penetration into a half-space or a box (<= 0 outside) and its
// normal from the link into the object; returns whether an axis of the box separates the shape from it
bool corner_depths(const Object &o, const std::vector<Eigen::Vector3d> &world, std::vector<double> &depth,
                   std::vector<Eigen::Vector3d> &normal) {
  depth.resize(world.size());
  normal.resize(world.size());
  if (o.halfspace) {
    for (std::size_t i = 0; i < world.size(); ++i) {
      depth[i] = o.offset - world[i].dot(o.normal);
      normal[i] = -o.normal;
    }
    return false;
  }
  double most[6];
  std::fill(most, most + 6, -INFINITY);
  for (std::size_t i = 0; i < world.size(); ++i) {
    double inside[6];
    depth[i] = box_depth(o, world[i], inside, normal[i]);
    for (int f = 0; f < 6; ++f) most[f] = std::max(most[f], inside[f]);
  }
  for (int f = 0; f < 6; ++f)
    if (most[f] <= 0.0) return true;  // the shape wholly beyond some face's plane
  return false;
}

// The corners of link shape s (at R, t in the base frame) inside a half-space or a box, in the order of
// s.corners, into scratch.at / along / deep; returns, when none is inside a box, whether an axis of the box
// separates the shape from it. The same points, depths and normals as corner_depths over every corner:
// a cheaper estimate of each depth in the object's own frame (one transform, no world point) rules out
// the whole shape by the box around its corners (wholly above the plane, or beyond one face of the box),
// then the clusters whose sphere misses the object, then the corners clearly outside it, each by more
// than the estimate's round-off; the rest are computed exactly as corner_depths does. The separation is
// proved from the same estimates where they leave no doubt, else decided by corner_depths itself.
bool touching_corners(const Object &o, const LinkShape &s, const Eigen::Matrix3d &R, const Eigen::Vector3d &t,
                      ContactScratch &scratch) {
  std::vector<Eigen::Vector3d> &world = scratch.world, &normals = scratch.normals;
  std::vector<double> &depths = scratch.depths;
  std::vector<std::size_t> &hits = scratch.hits;
  if (world.size() < s.corners.size()) {  // grown once to the largest shape, never shrunk (kept across calls)
    world.resize(s.corners.size());
    depths.resize(s.corners.size());
    normals.resize(s.corners.size());
  }
  hits.clear();
  // x of the shape's frame is at A x + b in the object's (a half-space: the base frame), and the
  // estimates differ from the exact depths by far less than `spare` [m]
  const Eigen::Matrix3d A = o.halfspace ? R : Eigen::Matrix3d(o.R.transpose() * R);
  const Eigen::Vector3d b = o.halfspace ? t : Eigen::Vector3d(o.R.transpose() * (t - o.t));
  const double spare = 1e-9 * (1.0 + t.cwiseAbs().maxCoeff() + s.reach +
                               (o.halfspace ? std::abs(o.offset) : o.t.cwiseAbs().maxCoeff() + o.half.maxCoeff()));
  const Eigen::Vector3d n_local = o.halfspace ? Eigen::Vector3d(R.transpose() * o.normal) : Eigen::Vector3d::Zero();
  const double top = o.halfspace ? o.offset - t.dot(o.normal) : 0.0;  // a half-space: x's depth is top - n_local . x
  // the whole shape first, by the box around its corners: wholly above the plane, or beyond a face of the box
  if (o.halfspace) {
    if (top - n_local.dot(s.box_center) + n_local.cwiseAbs().dot(s.box_half) + spare < 0.0) return false;
  } else {
    const Eigen::Vector3d lc = A * s.box_center + b, e = A.cwiseAbs() * s.box_half;
    for (int a = 0; a < 3; ++a)
      if (o.half[a] - (lc[a] - e[a]) + spare < 0.0 || o.half[a] + (lc[a] + e[a]) + spare < 0.0) return true;
  }
  double most[6];  // a box: per face, at least the most any corner is below its plane (+x +y +z -x -y -z)
  std::fill(most, most + 6, -INFINITY);
  for (const Cluster &cl : s.clusters) {
    if (o.halfspace) {
      if (top - cl.center.dot(n_local) + cl.radius * o.normal_norm + spare < 0.0) continue;  // every corner above the plane
    } else {
      const Eigen::Vector3d lc = A * cl.center + b;
      const Eigen::Vector3d gap = lc - lc.cwiseMax(-o.half).cwiseMin(o.half);
      const double reach = cl.radius + spare;
      if (gap.squaredNorm() > reach * reach) {  // every corner outside the box, each of its faces' depths bounded
        for (int k = 0; k < 3; ++k) {
          most[k] = std::max(most[k], o.half[k] - lc[k] + reach);
          most[k + 3] = std::max(most[k + 3], o.half[k] + lc[k] + reach);
        }
        continue;
      }
    }
    for (std::size_t k = cl.begin; k < cl.end; ++k) {
      const std::size_t i = s.order[k];
      const Eigen::Vector3d &c = s.corners[i];
      if (o.halfspace) {
        if (top - c.dot(n_local) + spare < 0.0) continue;  // clearly above the plane
        world[i] = R * c + t;
        const double d = o.offset - world[i].dot(o.normal);
        normals[i] = -o.normal;
        if (d > 0.0) {
          depths[i] = d;
          hits.push_back(i);
        }
        continue;
      }
      const Eigen::Vector3d lc = A * c + b;
      double low = INFINITY;
      for (int a = 0; a < 3; ++a) {
        const double above = o.half[a] - lc[a] + spare, below = o.half[a] + lc[a] + spare;
        most[a] = std::max(most[a], above);
        most[a + 3] = std::max(most[a + 3], below);
        low = std::min(low, std::min(above, below));
      }
      if (low < 0.0) continue;  // clearly beside the box
      world[i] = R * c + t;
      double inside[6];
      const double d = box_depth(o, world[i], inside, normals[i]);
      if (d > 0.0) {
        depths[i] = d;
        hits.push_back(i);
      }
    }
  }
  std::sort(hits.begin(), hits.end());
  for (const std::size_t i : hits) {
    scratch.at.push_back(world[i]);
    scratch.along.push_back(normals[i]);
    scratch.deep.push_back(depths[i]);
  }
  if (!hits.empty() || o.halfspace) return false;
  for (int f = 0; f < 6; ++f)
    if (most[f] < 0.0) return true;  // every corner beyond this face's plane
  world.resize(s.corners.size());  // the estimates cannot tell: every corner
  for (std::size_t i = 0; i < world.size(); ++i) world[i] = R * s.corners[i] + t;
  return corner_depths(o, world, depths, normals);
}

}  // namespace

const char *coal_version() { return COAL_VERSION; }

int object_count(const ContactSet &set) { return static_cast<int>(set.objects.size()); }
int link_shape_count(const ContactSet &set) { return static_cast<int>(set.links.size()); }

int contact_wrenches(const ContactSet &set, const std::vector<JointMotion> &joints, bool velocity, std::vector<Wrench> *wrench,
                     ObjectTotals *totals, ContactScratch &scratch) {
  const std::size_t m = set.objects.size();
  std::vector<double> &weight = scratch.weight;
  weight.assign(totals ? m : 0, 0.0);
  int touching = 0;
  for (std::size_t o = 0; o < m; ++o) {
    const Object &obj = set.objects[o];
    for (std::size_t g = 0; g < set.links.size(); ++g) {
      const LinkShape &s = set.links[g];
      const JointMotion &J = joints[static_cast<std::size_t>(s.joint)];
      const Eigen::Vector3d c = J.R * s.center + J.p;  // broad phase: bounding spheres
      if (misses(obj, c, s.radius)) continue;
      const Eigen::Matrix3d R = J.R * s.R;
      const Eigen::Vector3d t = J.R * s.t + J.p;
      std::vector<Eigen::Vector3d> &at = scratch.at, &along = scratch.along;
      std::vector<double> &deep = scratch.deep, &share = scratch.share;
      at.clear();
      along.clear();
      deep.clear();
      if (!s.corners.empty() && (obj.halfspace || obj.kind == BOX)) {  // the corners inside, exactly, without coal
        const bool separated = touching_corners(obj, s, R, t, scratch);
        if (deep.empty() && (separated || obj.halfspace)) continue;
      }
      if (deep.empty()) {  // a round shape, another object, or a box edge across the shape: coal's deepest point
        coal::CollisionResult result;
        coal::collide(s.shape.get(), coal::Transform3s(R, t), obj.shape.get(), obj.pose, set.request, result);
        if (!result.isCollision()) continue;
        const coal::Contact &hit = result.getContact(0);
        const double deepest = -hit.penetration_depth;
        if (!(deepest > 0.0)) continue;
        at.push_back(hit.nearest_points[0]);
        along.push_back(hit.normal);
        deep.push_back(deepest);
      }
      // the pair's law (contact.ContactModel._law): dhat = |delta|_p, shares w_i = (delta_i / dhat)^(p-1),
      // F = max(0, k dhat + d dhat') spread by the shares, and the regularised Coulomb friction of each share
      const std::size_t count = deep.size();
      double deepest = deep[0];
      for (std::size_t i = 1; i < count; ++i) deepest = std::max(deepest, deep[i]);
      double depth = deepest;
      share.assign(count, 1.0);
      if (count > 1) {
        // p = 32: x^32 by five squarings, x^31 = x^32 / x, total^(1/32) by five square roots (no pow: a third of the
        // contact law's time), to round-off of the Python law's powers
        static_assert(DEPTH_NORM == 32.0, "the squarings below are for p = 32");
        auto pow32 = [](double x) {
          x *= x;
          x *= x;
          x *= x;
          x *= x;
          return x * x;
        };
        double total = 0.0;
        for (std::size_t i = 0; i < count; ++i) total += pow32(deep[i] / deepest);
        const double root = std::sqrt(std::sqrt(std::sqrt(std::sqrt(std::sqrt(total)))));  // total^(1/32), total >= 1
        depth = deepest * root;
        for (std::size_t i = 0; i < count; ++i) {
          const double r = deep[i] / deepest / root;  // in (0, 1]
          share[i] = r > 0.0 ? pow32(r) / r : 0.0;     // r^31
        }
      }
      double spring, damp;
      if (obj.exponent > 0.0) {  // Hunt-Crossley: k dhat^e, d dhat^e dhat'
        const double power = std::pow(depth, obj.exponent);
        spring = obj.k * power;
        damp = obj.d * power;
      } else {
        spring = obj.k * depth;
        damp = obj.d;
      }
      double fn = spring, rate = 0.0, sum = 0.0;
      if (velocity) {
        for (std::size_t i = 0; i < count; ++i) {
          rate += share[i] * along[i].dot(J.v + J.w.cross(at[i]));
          sum += share[i];
        }
        fn = std::max(0.0, spring + damp * rate);
      }
      const double slip = std::hypot(set.slip, obj.mu * fn * sum * SLIP_TIME / s.mass);
      for (std::size_t i = 0; i < count; ++i) {
        const Eigen::Vector3d &n = along[i], &p = at[i];
        Eigen::Vector3d f = -(fn * share[i]) * n;
        if (velocity && obj.mu > 0.0 && fn > 0.0) {
          const Eigen::Vector3d vp = J.v + J.w.cross(p);
          const Eigen::Vector3d vt = vp - n.dot(vp) * n;
          const double sv = std::sqrt(vt.dot(vt)) / slip;
          const double gain = sv > 1e-12 ? std::tanh(sv) / sv : 1.0;
          f = f - (obj.mu * fn * share[i] * gain / slip) * vt;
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
          totals->depth[o] = std::max(totals->depth[o], deep[i]);
        }
      }
      if (totals)
        totals->energy += obj.exponent > 0.0 ? obj.k * std::pow(depth, obj.exponent + 1.0) / (obj.exponent + 1.0)
                                             : 0.5 * obj.k * depth * depth;
    }
  }
  if (totals)
    for (std::size_t o = 0; o < m; ++o)
      if (weight[o] > 0.0)
        for (int a = 0; a < 3; ++a) totals->point[3 * o + a] /= weight[o];
  return touching;
}

}  // namespace vsa
