// The kernel's kinematic tree (rigid_body.hpp): its joints, bodies and frames, the work space of its
// algorithms, and the spatial algebra they share, in plain Eigen.
//
// Conventions are Pinocchio's, so that the kernel's arrays and frame numbers are the Python model's:
// a spatial motion or force is a 6-vector, linear part first ([m/s, rad/s] or [N, N m]); joint i's
// frame moves with its body, at liMi in its parent's frame and oMi in the base frame; joint 0 is
// the base (no degree of freedom), and frame 0 the base's frame "universe".
#pragma once

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "rigid_body.hpp"

namespace vsa {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// a joint of one degree of freedom and the body it carries
struct Joint {
  int kind = 0;     // 0 revolute, 1 continuous (cos, sin in the configuration), 2 prismatic
  int aligned = -1; // the axis is x, y or z of the joint's frame (0, 1, 2), else -1
  int parent = 0;   // the joint it hangs from (0: the base)
  int iq = 0, iv = 0;  // its first entry in the configuration and its entry in the velocity
  Vec3 axis = Vec3::UnitZ();
  Placement placement;  // the joint's frame at rest, in its parent's frame
  Vec6 S = Vec6::Zero();  // its motion subspace: (0, axis) turning, (axis, 0) sliding
  double mass = 0.0;      // [kg]
  Vec3 lever = Vec3::Zero();  // centre of mass [m], in the joint's frame
  Mat6 inertia = Mat6::Zero();  // spatial inertia about the joint's origin [kg, kg m, kg m^2]
  double armature = 0.0;        // [kg m^2] (or [kg] sliding), added to the joint's diagonal of M
  std::string name;
};

// an operational frame fixed to a joint
struct TreeFrame {
  std::string name;
  int joint = 0;
  Placement placement;  // in the joint's frame
};

struct TreeModel {
  std::vector<Joint> joints = std::vector<Joint>(1);  // joints[0]: the base
  std::vector<TreeFrame> frames = std::vector<TreeFrame>(1, TreeFrame{"universe", 0, Placement()});
  Vec3 gravity = Vec3::Zero();  // [m/s^2], in the base frame
  int nq = 0, nv = 0;
  int njoints() const { return static_cast<int>(joints.size()); }
};

// the work space of one algorithm caller, one entry per joint (entry 0: the base)
struct TreeData {
  explicit TreeData(const TreeModel &model)
      : liMi(model.joints.size()), oMi(model.joints.size()), v(model.joints.size()), a(model.joints.size()),
        f(model.joints.size()), U(model.joints.size()), Y(model.joints.size()), Dinv(model.joints.size()),
        u(model.nv), ddq(model.nv), g(model.nv), J(6, model.nv), subtree_mass(model.joints.size()),
        first_moment(model.joints.size()), turned_gravity(model.joints.size()) {}
  std::vector<Placement> liMi, oMi, oMf;  // joint frames in the parent's and the base frame; frames in the base frame
  std::vector<Vec6> v, a, f, U;  // body velocities and accelerations, forces, and Y S (in each joint's frame)
  std::vector<Mat6> Y;           // articulated inertias
  std::vector<double> Dinv;      // 1 / (S^T Y S + armature)
  Vec u, ddq, g;                 // ABA's joint forces and q'', and g(q)
  Mat J;                         // each joint's twist S in the base frame, at its origin (a column per joint)
  // gravity.cpp's dg/dq: per joint, the mass [kg] of the bodies it carries, their first moment sum m c about the
  // base origin [kg m], and gravity's vector crossed with the joint's axis [m/s^2]
  std::vector<double> subtree_mass;
  std::vector<Vec3> first_moment, turned_gravity;
};

// --- spatial algebra (Pinocchio's operations, in the same order) ---

inline Vec3 lin(const Vec6 &x) { return x.head<3>(); }
inline Vec3 ang(const Vec6 &x) { return x.tail<3>(); }
inline Vec6 stack(const Vec3 &l, const Vec3 &a) {
  Vec6 out;
  out << l, a;
  return out;
}

// A B: B's frame given in A's, A's in an outer one
inline Placement compose(const Placement &A, const Placement &B) {
  Placement out;
  out.R.noalias() = A.R * B.R;
  out.p.noalias() = A.R * B.p;
  out.p += A.p;
  return out;
}

// a motion of M's inner frame in the outer frame (SE3::act on a motion), and back (actInv)
inline Vec6 motion_act(const Placement &M, const Vec6 &m) {
  const Vec3 w = M.R * ang(m);
  const Vec3 v = M.R * lin(m) + M.p.cross(w);
  return stack(v, w);
}
inline Vec6 motion_act_inv(const Placement &M, const Vec6 &m) {
  const Vec3 w = ang(m);
  return stack(M.R.transpose() * (lin(m) - M.p.cross(w)), M.R.transpose() * w);
}
// a force of M's inner frame in the outer frame, and back
inline Vec6 force_act(const Placement &M, const Vec6 &f) {
  const Vec3 fl = M.R * lin(f);
  return stack(fl, M.R * ang(f) + M.p.cross(fl));
}
inline Vec6 force_act_inv(const Placement &M, const Vec6 &f) {
  const Vec3 fl = lin(f);
  return stack(M.R.transpose() * fl, M.R.transpose() * (ang(f) - M.p.cross(fl)));
}
// the motion cross products v x m and v x* f
inline Vec6 cross_motion(const Vec6 &v, const Vec6 &m) {
  return stack(ang(v).cross(lin(m)) + lin(v).cross(ang(m)), ang(v).cross(ang(m)));
}
inline Vec6 cross_force(const Vec6 &v, const Vec6 &f) {
  return stack(ang(v).cross(lin(f)), ang(v).cross(ang(f)) + lin(v).cross(lin(f)));
}

inline Mat3 skew(const Vec3 &p) {
  Mat3 P;
  P << 0.0, -p.z(), p.y(), p.z(), 0.0, -p.x(), -p.y(), p.x(), 0.0;
  return P;
}

// a spatial inertia (or articulated inertia) of M's inner frame in the outer frame: X* Y X*^T with the force
// transform X* = [R 0; [p] R R], by 3x3 blocks
inline Mat6 inertia_act(const Placement &M, const Mat6 &Y) {
  const Mat3 &R = M.R;
  const Mat3 A = R * Y.topLeftCorner<3, 3>() * R.transpose();
  const Mat3 B = R * Y.topRightCorner<3, 3>() * R.transpose();
  const Mat3 C = R * Y.bottomRightCorner<3, 3>() * R.transpose();
  const Mat3 P = skew(M.p);
  const Mat3 top_right = B - A * P;
  const Mat3 PB = P * B;
  Mat6 out;
  out.topLeftCorner<3, 3>() = A;
  out.topRightCorner<3, 3>() = top_right;
  out.bottomLeftCorner<3, 3>() = top_right.transpose();
  out.bottomRightCorner<3, 3>() = C + PB + PB.transpose() - P * A * P;
  return out;
}

// the joint's own transform at configuration qc (Pinocchio's JointModel*::calc)
inline Placement joint_transform(const Joint &j, const Vec &qc) {
  Placement M;
  if (j.kind == 2) {
    M.p = j.axis * qc[j.iq];
    return M;
  }
  double c, s;
  if (j.kind == 1) {
    c = qc[j.iq];
    s = qc[j.iq + 1];
  } else {
    s = std::sin(qc[j.iq]);
    c = std::cos(qc[j.iq]);
  }
  switch (j.aligned) {
    case 0: M.R << 1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c; break;
    case 1: M.R << c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c; break;
    case 2: M.R << c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0; break;
    default: {  // Rodrigues: c I + s [axis] + (1 - c) axis axis^T
      const Vec3 &a = j.axis;
      M.R.noalias() = (1.0 - c) * (a * a.transpose());
      M.R += s * skew(a);
      M.R.diagonal().array() += c;
    }
  }
  return M;
}

// liMi of every joint at qc (and oMi when `base` is set); the first step of every algorithm, which checks
// that the data was made for the tree as it is
inline void place_joints(const TreeModel &model, TreeData &data, const Vec &qc, bool base) {
  if (data.liMi.size() != model.joints.size() || data.u.size() != model.nv)
    throw std::logic_error("the tree's data was made before its last joints were added");
  for (int i = 1; i < model.njoints(); ++i) {
    const Joint &j = model.joints[static_cast<std::size_t>(i)];
    const auto k = static_cast<std::size_t>(i);
    if (j.kind == 2)
      data.liMi[k] = compose(j.placement, joint_transform(j, qc));
    else {  // a turning joint's transform has no translation
      data.liMi[k].R.noalias() = j.placement.R * joint_transform(j, qc).R;
      data.liMi[k].p = j.placement.p;
    }
    if (base)
      data.oMi[k] = j.parent > 0 ? compose(data.oMi[static_cast<std::size_t>(j.parent)], data.liMi[k]) : data.liMi[k];
  }
}

// every body's velocity at v, in its joint's frame (after place_joints: v_i = liMi^-1 v_parent + S q'_i)
inline void joint_velocities(const TreeModel &model, TreeData &data, const Vec &v) {
  data.v[0].setZero();
  for (int i = 1; i < model.njoints(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Joint &j = model.joints[k];
    const Vec6 vj = j.S * v[j.iv];
    data.v[k] = j.parent > 0 ? Vec6(motion_act_inv(data.liMi[k], data.v[static_cast<std::size_t>(j.parent)]) + vj) : vj;
  }
}

}  // namespace vsa
