// Building the kernel's kinematic tree (rigid_body.hpp, tree.hpp).
#include <stdexcept>

#include "tree.hpp"

namespace vsa {

void TreeModelDeleter::operator()(TreeModel *m) const { delete m; }
void TreeDataDeleter::operator()(TreeData *d) const { delete d; }

ModelPtr new_model() { return ModelPtr(new TreeModel); }

DataPtr new_data(const TreeModel &model) { return DataPtr(new TreeData(model)); }

namespace {

Placement placement_of(const Eigen::Matrix4d &H) {
  Placement M;
  M.R = H.topLeftCorner<3, 3>();
  M.p = H.topRightCorner<3, 1>();
  return M;
}

// a body's spatial inertia about its joint's origin (Pinocchio's Inertia::matrix): mass, centre of mass c and the
// rotational inertia I about c give [m 1, -m [c]; m [c], I - m [c]^2]
Mat6 spatial_inertia(double mass, const Vec3 &c, const Mat3 &I) {
  const Mat3 C = skew(c);
  Mat6 Y;
  Y.topLeftCorner<3, 3>() = mass * Mat3::Identity();
  Y.topRightCorner<3, 3>() = -mass * C;
  Y.bottomLeftCorner<3, 3>() = mass * C;
  Y.bottomRightCorner<3, 3>() = I - mass * C * C;
  return Y;
}

}  // namespace

int add_joint(TreeModel &model, int kind, const Eigen::Vector3d &axis, int parent, const Eigen::Matrix4d &placement,
              double mass, const Eigen::Vector3d &lever, const Eigen::Matrix3d &inertia, double armature,
              const std::string &name) {
  if (parent < 0 || parent >= model.njoints()) throw std::invalid_argument("no parent joint " + std::to_string(parent));
  if (kind < 0 || kind > 2) throw std::invalid_argument("joint kind must be 0 (revolute), 1 (continuous) or 2 (prismatic)");
  Joint j;
  j.kind = kind;
  j.parent = parent;
  j.axis = axis;
  for (int k = 0; k < 3; ++k)
    if (axis == Vec3::Unit(k)) j.aligned = k;
  j.placement = placement_of(placement);
  if (kind == 2)
    j.S.head<3>() = j.axis;
  else
    j.S.tail<3>() = j.axis;
  j.mass = mass;
  j.lever = lever;
  j.inertia = spatial_inertia(mass, lever, inertia);
  j.armature = armature;
  j.name = name;
  j.iq = model.nq;
  j.iv = model.nv;
  model.nq += kind == 1 ? 2 : 1;
  model.nv += 1;
  model.joints.push_back(j);
  return j.iq;
}

void set_gravity(TreeModel &model, const Eigen::Vector3d &g) { model.gravity = g; }

int config_size(const TreeModel &model) { return model.nq; }

int add_frame(TreeModel &model, const std::string &name, int joint, const Eigen::Matrix4d &placement) {
  if (joint < 0 || joint >= model.njoints())
    throw std::invalid_argument("frame '" + name + "': no joint " + std::to_string(joint) + " (joints are 0 to " +
                                std::to_string(model.njoints() - 1) + ", 0 the base)");
  const Placement M = placement_of(placement);
  for (std::size_t id = 1; id < model.frames.size(); ++id) {  // asked again (another controller, or the same one later)
    const auto &f = model.frames[id];
    if (f.name != name) continue;
    if (f.joint != joint || f.placement.R != M.R || f.placement.p != M.p)
      throw std::invalid_argument("frame '" + name + "' is already on joint " + std::to_string(f.joint) +
                                  " at another placement");
    return static_cast<int>(id);
  }
  model.frames.push_back(TreeFrame{name, joint, M});
  return static_cast<int>(model.frames.size()) - 1;
}

int frame_count(const TreeModel &model) { return static_cast<int>(model.frames.size()); }

int joint_count(const TreeModel &model) { return model.njoints(); }

}  // namespace vsa
