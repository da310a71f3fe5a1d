// Gravity g(q) and dg/dq for the kernel's joint collection (pinocchio_bridge.hpp).
#include <stdexcept>

#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include "joints.hpp"

namespace vsa {

const Vec &gravity(const PinModel &model, PinData &data, const Vec &qc) {
  return pin::computeGeneralizedGravity(model.m, data.d, qc);
}

// g = dV/dq and dg/dq = d2V/dq2 of the gravity potential V = -sum_k m_k gamma . c_k from the bodies' masses
// and centres of mass alone (their rotational inertia does not enter). Joint i moves the bodies it carries
// along its twist (v_i, w_i) in the base frame (a point x at v_i + w_i x x), so with M_i and C_i = sum m_k c_k
// over those bodies, f_i = M_i v_i + w_i x C_i:
//   g_i = -gamma . f_i,   dg_i/dq_j = -(gamma x w_j) . f_i  for j = i or j carrying i,
// since turning about joint j turns f_i with it (and a slide along it leaves f_i as it is); dg/dq is
// symmetric, and zero between joints on different branches. The same g and dg/dq as Pinocchio's
// computeGeneralizedGravityDerivatives, to round-off, without its spatial inertias.
const Vec &gravity_and_derivative(const PinModel &model, PinData &data, const Vec &qc, Mat &G) {
  const auto &m = model.m;
  auto &d = data.d;
  if (m.nv != m.njoints - 1)  // every joint of the kernel's collection has one degree of freedom (joints.hpp)
    throw std::logic_error("gravity_and_derivative needs one degree of freedom per joint");
  pin::computeJointJacobians(m, d, qc);  // oMi, and in J each joint's twist in the base frame
  const int nj = m.njoints;
  for (int i = 1; i < nj; ++i) {
    const auto &Y = m.inertias[i];
    data.subtree_mass[i] = Y.mass();
    data.first_moment[i] = Y.mass() * d.oMi[i].act(Y.lever());
  }
  for (int i = nj - 1; i > 1; --i) {
    const auto p = m.parents[i];
    if (p > 0) {
      data.subtree_mass[p] += data.subtree_mass[i];
      data.first_moment[p] += data.first_moment[i];
    }
  }
  const Eigen::Vector3d gamma = m.gravity.linear();
  G.setZero();
  for (int i = 1; i < nj; ++i) {
    const int vi = m.idx_vs[i];
    const Eigen::Vector3d v = d.J.col(vi).head<3>(), w = d.J.col(vi).tail<3>();
    const Eigen::Vector3d f = data.subtree_mass[i] * v + w.cross(data.first_moment[i]);
    d.g[vi] = -gamma.dot(f);
    data.turned_gravity[i] = gamma.cross(w);
    for (auto j = static_cast<pin::JointIndex>(i); j > 0; j = m.parents[j]) {
      const int vj = m.idx_vs[j];
      const double h = -data.turned_gravity[j].dot(f);
      G(vi, vj) = h;
      G(vj, vi) = h;
    }
  }
  return d.g;
}

}  // namespace vsa
