// The link jerk q''' of M q'' + C q' + g = tau along a motion (q, q', q''), on the kernel's tree
// (rigid_body.hpp, tree.hpp): two O(n) recursions, no derivative matrix.
//
// Differentiating M(q) q'' + c(q, q') = tau in time gives M q''' = tau' - w with
// w = dRNEA/dq q' + dRNEA/dq' q'' (the rate of the RNEA torque at fixed q''). w is the time
// derivative of the Newton-Euler passes (Buondonno & De Luca, the jerk recursion), in each joint's
// frame, with the joint transform's rate d/dt (parent_M_child) = parent_M_child [S q']^:
//   forward, per joint i below parent p (X = parent_M_child, S its motion subspace, a^g the
//   acceleration with the base at -gravity):
//     v_i   = X^-1 v_p + S q'_i
//     a_i   = X^-1 a_p + S q''_i + v_i x S q'_i             (= dv_i/dt)
//     a^g_i = X^-1 a^g_p + S q''_i + v_i x S q'_i
//     da^g_i = X^-1 da^g_p - S q'_i x X^-1 a^g_p + a_i x S q'_i + v_i x S q''_i   (q''' held at 0)
//     f_i  = I_i a^g_i + v_i x* I_i v_i
//     df_i = I_i da^g_i + a_i x* I_i v_i + v_i x* I_i a_i
//   backward: w_i = S^T df_i, then f_p += X f_i and df_p += X (df_i + S q'_i x* f_i).
// Then q''' = M^-1 (tau' - w) by the articulated-body recursion at zero velocity and gravity
// (armature included, as in Pinocchio's ABA).
#include "tree.hpp"

namespace vsa {

namespace {

// the work space of one link_jerk call, kept per thread between calls of the same size
struct JerkScratch {
  std::vector<Vec6> v, a, ag, dag, f, df, pa, u6;
  std::vector<Mat6> ia;
  std::vector<double> d, u;

  void resize(std::size_t nj) {
    if (v.size() == nj) return;
    for (auto *x : {&v, &a, &ag, &dag, &f, &df, &pa, &u6}) x->resize(nj);
    ia.resize(nj);
    d.resize(nj);
    u.resize(nj);
  }
};

}  // namespace

void link_jerk(const TreeModel &model, TreeData &data, const Vec &qc, const Vec &v, const Vec &a, const Vec &tau_dot,
               Vec &jerk) {
  const auto nj = static_cast<std::size_t>(model.njoints());
  thread_local JerkScratch w;
  w.resize(nj);
  place_joints(model, data, qc, false);  // the joint transforms parent_M_child at qc (data.liMi)

  w.v[0].setZero();
  w.a[0].setZero();
  w.ag[0] = stack(-model.gravity, Vec3::Zero());
  w.dag[0].setZero();
  for (std::size_t i = 1; i < nj; ++i) {
    const Joint &j = model.joints[i];
    const auto p = static_cast<std::size_t>(j.parent);
    const auto &X = data.liMi[i];
    const Vec6 sv = j.S * v[j.iv], sa = j.S * a[j.iv];
    w.v[i] = motion_act_inv(X, w.v[p]) + sv;
    const Vec6 vxs = cross_motion(w.v[i], sv);
    w.a[i] = motion_act_inv(X, w.a[p]) + sa + vxs;
    const Vec6 ag_p = motion_act_inv(X, w.ag[p]);
    w.ag[i] = ag_p + sa + vxs;
    w.dag[i] = motion_act_inv(X, w.dag[p]) - cross_motion(sv, ag_p) + cross_motion(w.a[i], sv) + cross_motion(w.v[i], sa);
    const Mat6 &I = j.inertia;
    const Vec6 h = I * w.v[i], dh = I * w.a[i];
    w.f[i] = I * w.ag[i] + cross_force(w.v[i], h);
    w.df[i] = I * w.dag[i] + cross_force(w.a[i], h) + cross_force(w.v[i], dh);
  }
  jerk = tau_dot;
  for (std::size_t i = nj - 1; i > 0; --i) {  // w, taken off tau' as it comes
    const Joint &j = model.joints[i];
    const auto &X = data.liMi[i];
    jerk[j.iv] -= j.S.dot(w.df[i]);
    if (j.parent > 0) {
      const auto p = static_cast<std::size_t>(j.parent);
      const Vec6 sv = j.S * v[j.iv];
      w.df[p] += force_act(X, w.df[i] + cross_force(sv, w.f[i]));
      w.f[p] += force_act(X, w.f[i]);
    }
  }

  // q''' = M^-1 (tau' - w): articulated inertias and forces at zero velocity, then the accelerations
  for (std::size_t i = 1; i < nj; ++i) {
    w.ia[i] = model.joints[i].inertia;
    w.pa[i].setZero();
  }
  for (std::size_t i = nj - 1; i > 0; --i) {
    const Joint &j = model.joints[i];
    w.u6[i].noalias() = w.ia[i] * j.S;
    w.d[i] = j.S.dot(w.u6[i]) + j.armature;
    w.u[i] = jerk[j.iv] - j.S.dot(w.pa[i]);
    if (j.parent > 0) {
      const auto p = static_cast<std::size_t>(j.parent);
      Mat6 ia = w.ia[i];
      ia.noalias() -= w.u6[i] * (w.u6[i].transpose() / w.d[i]);
      w.ia[p] += inertia_act(data.liMi[i], ia);
      w.pa[p] += force_act(data.liMi[i], w.pa[i] + w.u6[i] * (w.u[i] / w.d[i]));
    }
  }
  w.a[0].setZero();
  for (std::size_t i = 1; i < nj; ++i) {
    const Joint &j = model.joints[i];
    const Vec6 ap = motion_act_inv(data.liMi[i], w.a[static_cast<std::size_t>(j.parent)]);
    jerk[j.iv] = (w.u[i] - w.u6[i].dot(ap)) / w.d[i];
    w.a[i] = ap + j.S * jerk[j.iv];
  }
}

}  // namespace vsa
