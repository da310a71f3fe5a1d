// Frame kinematics and the frame Jacobian on the kernel's tree, and SE(3)'s log (rigid_body.hpp, tree.hpp).
//
// log6 and Jlog6 are Pinocchio's own (its spatial algebra, header-only and light: no joint types, no algorithm).
#include <stdexcept>

#include <pinocchio/spatial.hpp>

#include "tree.hpp"

namespace vsa {

namespace {

std::size_t index_of(const TreeModel &model, TreeData &data, int frame) {
  if (frame < 0 || frame >= frame_count(model)) throw std::out_of_range("no frame " + std::to_string(frame));
  if (data.oMf.size() != model.frames.size()) data.oMf.resize(model.frames.size());  // frames added since the data
  return static_cast<std::size_t>(frame);
}

const Placement &place_frame(const TreeModel &model, TreeData &data, std::size_t id) {
  const auto &f = model.frames[id];
  data.oMf[id] = f.joint > 0 ? compose(data.oMi[static_cast<std::size_t>(f.joint)], f.placement) : f.placement;
  return data.oMf[id];
}

}  // namespace

Placement frame_placement(const TreeModel &model, TreeData &data, const Vec &qc, int frame) {
  const auto id = index_of(model, data, frame);
  place_joints(model, data, qc, true);
  return place_frame(model, data, id);
}

Placement frame_jacobian(const TreeModel &model, TreeData &data, const Vec &qc, int frame, Mat &J) {
  const auto id = index_of(model, data, frame);
  place_joints(model, data, qc, true);
  const Placement &M = place_frame(model, data, id);
  J.setZero();  // the columns of the joints that carry the frame, each joint's twist S seen in the frame (LOCAL)
  for (int i = model.frames[id].joint; i > 0; i = model.joints[static_cast<std::size_t>(i)].parent) {
    const auto k = static_cast<std::size_t>(i);
    const Joint &j = model.joints[k];
    J.col(j.iv) = motion_act_inv(M, motion_act(data.oMi[k], j.S));
  }
  return M;
}

Vec6 log6(const Placement &M) { return pinocchio::log6(pinocchio::SE3(M.R, M.p)).toVector(); }

Mat6 jlog6(const Placement &M) {
  Mat6 J;
  pinocchio::Jlog6(pinocchio::SE3(M.R, M.p), J);
  return J;
}

const char *pinocchio_version() { return PINOCCHIO_VERSION; }

}  // namespace vsa
