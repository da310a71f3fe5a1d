// Link kinetic and gravity potential energy on the kernel's tree (rigid_body.hpp, tree.hpp).
#include "tree.hpp"

namespace vsa {

namespace {

double potential(const TreeModel &model, const TreeData &data) {
  // -sum m gamma . c over the bodies, their centres of mass c in the base frame (pin.computePotentialEnergy)
  double V = 0.0;
  for (int i = 1; i < model.njoints(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Joint &j = model.joints[k];
    const Vec3 c = data.oMi[k].p + data.oMi[k].R * j.lever;
    V -= j.mass * c.dot(model.gravity);
  }
  return V;
}

}  // namespace

double kinetic_energy(const TreeModel &model, TreeData &data, const Vec &qc, const Vec &v) {
  // 1/2 sum (v_i^T I_i v_i + armature q'_i^2) over the bodies: 1/2 q'^T M q' (as pin.computeKineticEnergy, which in
  // pin 4.1 leaves a skew revolute joint's armature out; vsa_pin's models carry no armature)
  place_joints(model, data, qc, true);
  joint_velocities(model, data, v);
  double T = 0.0;
  for (int i = 1; i < model.njoints(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Joint &j = model.joints[k];
    T += data.v[k].dot(j.inertia * data.v[k]);
    T += j.armature * v[j.iv] * v[j.iv];
  }
  return 0.5 * T;
}

double potential_energy(const TreeModel &model, TreeData &data, const Vec &qc) {
  place_joints(model, data, qc, true);
  return potential(model, data);
}

double potential_energy_after_kinetic(const TreeModel &model, TreeData &data) {
  return potential(model, data);  // on the placements kinetic_energy left
}

}  // namespace vsa
