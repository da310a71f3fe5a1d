// Pinocchio's articulated-body algorithm for the kernel's joint collection (pinocchio_bridge.hpp).
#include <pinocchio/algorithm/aba.hpp>

#include "joints.hpp"

namespace vsa {

const Vec &aba(const PinModel &model, PinData &data, const Vec &qc, const Vec &v, const Vec &tau) {
  // the convention pin.aba defaults to; calling it directly leaves the other one uncompiled
  return pin::impl::abaLocalConvention(model.m, data.d, qc, v, tau);
}

}  // namespace vsa
