// Gravity g(q) and dg/dq for the kernel's joint collection (pinocchio_bridge.hpp).
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include "joints.hpp"

namespace vsa {

const Vec &gravity(const PinModel &model, PinData &data, const Vec &qc) {
  return pin::computeGeneralizedGravity(model.m, data.d, qc);
}

const Vec &gravity_and_derivative(const PinModel &model, PinData &data, const Vec &qc, Mat &G) {
  G.setZero();
  pin::computeGeneralizedGravityDerivatives(model.m, data.d, qc, G);
  return data.d.g;
}

}  // namespace vsa
