// Gravity g(q) and dg/dq on the kernel's tree (rigid_body.hpp, tree.hpp).
#include "tree.hpp"

namespace vsa {

const Vec &gravity(const TreeModel &model, TreeData &data, const Vec &qc) {
  // Newton-Euler at rest (pin.computeGeneralizedGravity): the base accelerates at -g, each body's force I a goes in
  // to the base, and g_i = S_i^T f_i
  place_joints(model, data, qc, false);
  const Vec6 base = stack(-model.gravity, Vec3::Zero());
  for (int i = 1; i < model.njoints(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Joint &j = model.joints[k];
    data.a[k] = motion_act_inv(data.liMi[k], j.parent > 0 ? data.a[static_cast<std::size_t>(j.parent)] : base);
    data.f[k].noalias() = j.inertia * data.a[k];
  }
  for (int i = model.njoints() - 1; i > 0; --i) {
    const auto k = static_cast<std::size_t>(i);
    const Joint &j = model.joints[k];
    data.g[j.iv] = j.S.dot(data.f[k]);
    if (j.parent > 0) data.f[static_cast<std::size_t>(j.parent)] += force_act(data.liMi[k], data.f[k]);
  }
  return data.g;
}

// g = dV/dq and dg/dq = d2V/dq2 of the gravity potential V = -sum_k m_k gamma . c_k from the bodies' masses
// and centres of mass alone (their rotational inertia does not enter). Joint i moves the bodies it carries
// along its twist (v_i, w_i) in the base frame (a point x at v_i + w_i x x), so with M_i and C_i = sum m_k c_k
// over those bodies, f_i = M_i v_i + w_i x C_i:
//   g_i = -gamma . f_i,   dg_i/dq_j = -(gamma x w_j) . f_i  for j = i or j carrying i,
// since turning about joint j turns f_i with it (and a slide along it leaves f_i as it is); dg/dq is
// symmetric, and zero between joints on different branches. The same g and dg/dq as Pinocchio's
// computeGeneralizedGravityDerivatives, to round-off, without its spatial inertias.
const Vec &gravity_and_derivative(const TreeModel &model, TreeData &data, const Vec &qc, Mat &G) {
  place_joints(model, data, qc, true);
  const int nj = model.njoints();
  for (int i = 1; i < nj; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Joint &j = model.joints[k];
    data.J.col(j.iv) = motion_act(data.oMi[k], j.S);  // the joint's twist in the base frame
    data.subtree_mass[k] = j.mass;
    data.first_moment[k] = j.mass * (data.oMi[k].R * j.lever + data.oMi[k].p);
  }
  for (int i = nj - 1; i > 1; --i) {
    const auto p = static_cast<std::size_t>(model.joints[static_cast<std::size_t>(i)].parent);
    if (p > 0) {
      data.subtree_mass[p] += data.subtree_mass[static_cast<std::size_t>(i)];
      data.first_moment[p] += data.first_moment[static_cast<std::size_t>(i)];
    }
  }
  const Vec3 gamma = model.gravity;
  G.setZero();
  for (int i = 1; i < nj; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const int vi = model.joints[k].iv;
    const Vec3 v = data.J.col(vi).head<3>(), w = data.J.col(vi).tail<3>();
    const Vec3 f = data.subtree_mass[k] * v + w.cross(data.first_moment[k]);
    data.g[vi] = -gamma.dot(f);
    data.turned_gravity[k] = gamma.cross(w);
    for (int j = i; j > 0; j = model.joints[static_cast<std::size_t>(j)].parent) {
      const int vj = model.joints[static_cast<std::size_t>(j)].iv;
      const double h = -data.turned_gravity[static_cast<std::size_t>(j)].dot(f);
      G(vi, vj) = h;
      G(vj, vi) = h;
    }
  }
  return data.g;
}

}  // namespace vsa
