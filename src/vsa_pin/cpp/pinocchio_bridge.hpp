// The few Pinocchio algorithms the kernel calls, behind plain Eigen signatures.
//
// Each algorithm is compiled in a translation unit of its own (model.cpp, aba.cpp,
// gravity.cpp, energy.cpp, frames.cpp, jerk.cpp), for a joint collection holding only the joint types the kernel
// builds (joints.hpp): the compile then runs on every core, each compiler process stays
// small, and the bindings (_kernel.cpp) never parse Pinocchio's headers.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace vsa {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

// A rigid transform [m]: a point x of the inner frame is at R x + p in the outer one.
struct Placement {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
};

struct PinModel;  // a Pinocchio model of the kernel's joint collection (joints.hpp)
struct PinData;   // its data: the work space of one algorithm caller

struct PinModelDeleter {
  void operator()(PinModel *m) const;
};
struct PinDataDeleter {
  void operator()(PinData *d) const;
};
using ModelPtr = std::unique_ptr<PinModel, PinModelDeleter>;
using DataPtr = std::unique_ptr<PinData, PinDataDeleter>;

// model.cpp: building the model
ModelPtr new_model();  // no joints, zero gravity
DataPtr new_data(const PinModel &model);
// Appends a joint of `kind` (0 revolute, 1 continuous, 2 prismatic) about `axis` below joint
// `parent`, at `placement` (4x4 homogeneous, in the parent's frame), with its body's inertia
// (mass [kg], centre of mass `lever` [m], rotational inertia about it [kg m^2]) and the
// rotor armature [kg m^2]. Returns the joint's first index in Pinocchio's configuration.
int add_joint(PinModel &model, int kind, const Eigen::Vector3d &axis, int parent, const Eigen::Matrix4d &placement,
              double mass, const Eigen::Vector3d &lever, const Eigen::Matrix3d &inertia, double armature,
              const std::string &name);
void set_gravity(PinModel &model, const Eigen::Vector3d &g);
int config_size(const PinModel &model);  // Pinocchio's nq
// An operational frame fixed to joint `joint` (Pinocchio's numbering: 0 the base, 1 the first joint, so
// joint j of the kernel's arrays is j + 1) at `placement` (4x4 homogeneous, in that joint's frame), as
// the Python model's model.frames[i] (parentJoint, placement). Returns the frame's index; the same name
// again returns the same index (std::invalid_argument if its joint or placement differ). Data made
// before holds no room for it: frame algorithms need a Data made after.
int add_frame(PinModel &model, const std::string &name, int joint, const Eigen::Matrix4d &placement);
int frame_count(const PinModel &model);  // Pinocchio's nframes (the base's frame "universe" included)
const char *pinocchio_version();          // the Pinocchio the kernel was compiled against

// aba.cpp: q'' of M q'' + C q' + g = tau (Pinocchio's aba, local convention as its default)
const Vec &aba(const PinModel &model, PinData &data, const Vec &qc, const Vec &v, const Vec &tau);

// A joint frame in the base frame: rotation R, origin p, and its velocity as the linear velocity v of
// the body point at the base origin and the angular velocity w (so a point x moves at v + w x x).
struct JointMotion {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero(), w = Eigen::Vector3d::Zero();
};

// aba.cpp: every joint's JointMotion at (qc, v) (Pinocchio's forwardKinematics); out has njoints entries
void kinematics(const PinModel &model, PinData &data, const Vec &qc, const Vec &v, std::vector<JointMotion> &out);
// aba.cpp: aba with external wrenches on the joints, each (force, moment about the base origin) in the base frame,
// right after kinematics at the same (qc, v) on the same data: its forward kinematics are that call's (bit for bit
// what pin.aba computes; all-zero wrenches give pin.aba's q'')
const Vec &aba_with_wrenches(const PinModel &model, PinData &data, const Vec &qc, const Vec &v, const Vec &tau,
                             const std::vector<Eigen::Matrix<double, 6, 1>> &wrench);
int joint_count(const PinModel &model);  // Pinocchio's njoints (the root included)

// jerk.cpp: q''' of M q'' + C q' + g = tau along (qc, v, a = q''), where tau' [N m/s] is the rate of tau: the Newton-Euler
// jerk recursion for w = dRNEA/dq v + dRNEA/dv a, then M^-1 (tau' - w) by the articulated-body recursion (O(n), Pinocchio's
// derivative algorithms uninstantiated); overwrites data's kinematics, writes q''' into jerk
void link_jerk(const PinModel &model, PinData &data, const Vec &qc, const Vec &v, const Vec &a, const Vec &tau_dot,
               Vec &jerk);

// gravity.cpp: g(q) [N m], and g with dg/dq [N m/rad] into G (G is overwritten; returns g): Pinocchio's
// computeGeneralizedGravity, and g with dg/dq from the masses and centres of mass (gravity.cpp)
const Vec &gravity(const PinModel &model, PinData &data, const Vec &qc);
const Vec &gravity_and_derivative(const PinModel &model, PinData &data, const Vec &qc, Mat &G);

// energy.cpp: link kinetic energy 1/2 v^T M v and gravity potential [J]
double kinetic_energy(const PinModel &model, PinData &data, const Vec &qc, const Vec &v);
double potential_energy(const PinModel &model, PinData &data, const Vec &qc);
// energy.cpp: the gravity potential [J] at the configuration of the last kinetic_energy call on `data` (no second
// forward kinematics; the same value as potential_energy there)
double potential_energy_after_kinetic(const PinModel &model, PinData &data);

// frames.cpp: the placement of frame `frame` in the base frame at qc (forward kinematics; pin.framesForwardKinematics)
Placement frame_placement(const PinModel &model, PinData &data, const Vec &qc, int frame);
// frames.cpp: that placement, and into J (6 x nv, sized by the caller) the frame's Jacobian in its own frame
// (LOCAL: pin.computeJointJacobians, then pin.getFrameJacobian), linear rows first
Placement frame_jacobian(const PinModel &model, PinData &data, const Vec &qc, int frame, Mat &J);
// frames.cpp: SE(3)'s logarithm log6(M) [m, rad] (translation first) and its Jacobian Jlog6(M) (pin.log6, pin.Jlog6)
Vec6 log6(const Placement &M);
Mat6 jlog6(const Placement &M);

}  // namespace vsa
