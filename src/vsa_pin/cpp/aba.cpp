// Pinocchio's articulated-body algorithm and forward kinematics for the kernel's joint collection (pinocchio_bridge.hpp).
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

#include "joints.hpp"

namespace vsa {

const Vec &aba(const PinModel &model, PinData &data, const Vec &qc, const Vec &v, const Vec &tau) {
  // the convention pin.aba defaults to; calling it directly leaves the other one uncompiled
  return pin::impl::abaLocalConvention(model.m, data.d, qc, v, tau);
}

void kinematics(const PinModel &model, PinData &data, const Vec &qc, const Vec &v, std::vector<JointMotion> &out) {
  pin::forwardKinematics(model.m, data.d, qc, v);
  const auto nj = static_cast<std::size_t>(model.m.njoints);
  out.resize(nj);
  for (std::size_t i = 0; i < nj; ++i) {
    const auto &M = data.d.oMi[i];
    const auto vw = M.act(data.d.v[i]);  // the joint's spatial velocity in the base frame, at its origin
    out[i].R = M.rotation();
    out[i].p = M.translation();
    out[i].v = vw.linear();
    out[i].w = vw.angular();
  }
}

const Vec &aba_with_wrenches(const PinModel &model, PinData &data, const Vec &qc, const Vec &v, const Vec &tau,
                             const std::vector<Eigen::Matrix<double, 6, 1>> &wrench) {
  // each wrench into its joint's frame (as Pinocchio's fext): data.oMi is that of the kinematics call at qc
  PINOCCHIO_ALIGNED_STD_VECTOR(pin::Force) fext(static_cast<std::size_t>(model.m.njoints), pin::Force::Zero());
  for (std::size_t i = 1; i < fext.size(); ++i) {
    const auto &w = wrench[i];
    if (w.isZero(0.0)) continue;
    fext[i] = data.d.oMi[i].actInv(pin::Force(Eigen::Vector3d(w.head<3>()), Eigen::Vector3d(w.tail<3>())));
  }
  return pin::impl::abaLocalConvention(model.m, data.d, qc, v, tau, fext);
}

int joint_count(const PinModel &model) { return model.m.njoints; }

}  // namespace vsa
