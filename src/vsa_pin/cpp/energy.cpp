// Link kinetic and gravity potential energy for the kernel's joint collection (pinocchio_bridge.hpp).
#include <pinocchio/algorithm/energy.hpp>

#include "joints.hpp"

namespace vsa {

double kinetic_energy(const PinModel &model, PinData &data, const Vec &qc, const Vec &v) {
  return pin::computeKineticEnergy(model.m, data.d, qc, v);
}

double potential_energy(const PinModel &model, PinData &data, const Vec &qc) {
  return pin::computePotentialEnergy(model.m, data.d, qc);
}

double potential_energy_after_kinetic(const PinModel &model, PinData &data) {
  return pin::computePotentialEnergy(model.m, data.d);  // on the placements kinetic_energy's forward kinematics left
}

}  // namespace vsa
