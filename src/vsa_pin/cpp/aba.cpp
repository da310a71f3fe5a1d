// Forward kinematics and the articulated-body algorithm on the kernel's tree (rigid_body.hpp, tree.hpp).
//
// The ABA in each joint's frame, as pin.aba (Pinocchio's local convention, armature on the joint's diagonal, gravity
// as the base's acceleration -g): a first pass out from the base for the bodies' velocities and bias forces, a
// second in for the articulated inertias, a third out for q''.
#include "tree.hpp"

namespace vsa {

namespace {

// the rest of the first pass, after the placements and velocities: the bias terms a = v x S q', f = v x* I v
void bias(const TreeModel &model, TreeData &data, const Vec &v) {
  for (int i = 1; i < model.njoints(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Joint &j = model.joints[k];
    data.a[k] = cross_motion(data.v[k], j.S * v[j.iv]);
    data.Y[k] = j.inertia;
    data.f[k] = cross_force(data.v[k], j.inertia * data.v[k]);
  }
}

// the second and third passes: articulated inertias and forces in to the base, then q'' out from it
const Vec &solve(const TreeModel &model, TreeData &data, const Vec &tau) {
  data.u = tau;
  for (int i = model.njoints() - 1; i > 0; --i) {
    const auto k = static_cast<std::size_t>(i);
    const Joint &j = model.joints[k];
    data.U[k].noalias() = data.Y[k] * j.S;
    data.Dinv[k] = 1.0 / (j.S.dot(data.U[k]) + j.armature);
    data.u[j.iv] -= j.S.dot(data.f[k]);
    if (j.parent > 0) {
      const auto p = static_cast<std::size_t>(j.parent);
      const Vec6 UDinv = data.U[k] * data.Dinv[k];
      Mat6 Ia = data.Y[k];
      Ia.noalias() -= UDinv * data.U[k].transpose();
      Vec6 pa = data.f[k];
      pa.noalias() += Ia * data.a[k];
      pa += UDinv * data.u[j.iv];
      data.Y[p] += inertia_act(data.liMi[k], Ia);
      data.f[p] += force_act(data.liMi[k], pa);
    }
  }
  const Vec6 base = stack(-model.gravity, Vec3::Zero());
  for (int i = 1; i < model.njoints(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Joint &j = model.joints[k];
    data.a[k] += motion_act_inv(data.liMi[k], j.parent > 0 ? data.a[static_cast<std::size_t>(j.parent)] : base);
    const double ddq = data.Dinv[k] * (data.u[j.iv] - data.U[k].dot(data.a[k]));
    data.ddq[j.iv] = ddq;
    data.a[k] += j.S * ddq;
  }
  return data.ddq;
}

}  // namespace

const Vec &aba(const TreeModel &model, TreeData &data, const Vec &qc, const Vec &v, const Vec &tau) {
  place_joints(model, data, qc, false);
  joint_velocities(model, data, v);
  bias(model, data, v);
  return solve(model, data, tau);
}

void kinematics(const TreeModel &model, TreeData &data, const Vec &qc, const Vec &v, std::vector<JointMotion> &out) {
  place_joints(model, data, qc, true);
  joint_velocities(model, data, v);
  const auto nj = static_cast<std::size_t>(model.njoints());
  out.resize(nj);
  out[0] = JointMotion();
  for (std::size_t i = 1; i < nj; ++i) {
    const auto &M = data.oMi[i];
    const Vec6 vw = motion_act(M, data.v[i]);  // the joint's spatial velocity in the base frame, at its origin
    out[i].R = M.R;
    out[i].p = M.p;
    out[i].v = lin(vw);
    out[i].w = ang(vw);
  }
}

const Vec &aba_with_wrenches(const TreeModel &model, TreeData &data, const Vec &qc, const Vec &v, const Vec &tau,
                             const std::vector<Eigen::Matrix<double, 6, 1>> &wrench) {
  (void)qc;  // the placements and velocities are the kinematics call's at (qc, v)
  if (wrench.size() != model.joints.size()) throw std::invalid_argument("aba_with_wrenches needs a wrench per joint");
  bias(model, data, v);
  for (int i = 1; i < model.njoints(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Vec6 &w = wrench[k];
    if (!w.isZero(0.0)) data.f[k] -= force_act_inv(data.oMi[k], w);  // the wrench into the joint's frame
  }
  return solve(model, data, tau);
}

}  // namespace vsa
