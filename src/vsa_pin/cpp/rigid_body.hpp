// The rigid-body algorithms the kernel calls, behind plain Eigen signatures.
//
// The kernel's arm is a tree of one-degree-of-freedom joints (revolute, continuous, prismatic about
// any axis: the joint kinds vsa_pin.native builds), and its algorithms are the recursions
// Pinocchio runs for them, written out for that tree in plain Eigen (tree.hpp): forward kinematics,
// the articulated-body algorithm, gravity, energies, frame Jacobians and the link jerk. They give
// Pinocchio's values to round-off (the tests compare them with pin.aba, pin.computeGeneralizedGravity,
// pin.computeKineticEnergy, pin.getFrameJacobian and pin.computeABADerivatives), and compile in
// seconds: no translation unit instantiates Pinocchio's joint variant, and only frames.cpp reads
// a Pinocchio header (its spatial algebra, for log6 and Jlog6). One file per algorithm.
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

struct TreeModel;  // the arm's joints, bodies and frames (tree.hpp)
struct TreeData;   // its data: the work space of one algorithm caller

struct TreeModelDeleter {
  void operator()(TreeModel *m) const;
};
struct TreeDataDeleter {
  void operator()(TreeData *d) const;
};
using ModelPtr = std::unique_ptr<TreeModel, TreeModelDeleter>;
using DataPtr = std::unique_ptr<TreeData, TreeDataDeleter>;

// model.cpp: building the tree
ModelPtr new_model();  // no joints, zero gravity
DataPtr new_data(const TreeModel &model);
// Appends a joint of `kind` (0 revolute, 1 continuous, 2 prismatic) about `axis` below joint
// `parent`, at `placement` (4x4 homogeneous, in the parent's frame), with its body's inertia
// (mass [kg], centre of mass `lever` [m], rotational inertia about it [kg m^2]) and the
// rotor armature [kg m^2]. Returns the joint's first index in Pinocchio's configuration (a continuous
// joint takes two entries, cos and sin, as in Pinocchio; the joints are numbered as Pinocchio numbers them).
int add_joint(TreeModel &model, int kind, const Eigen::Vector3d &axis, int parent, const Eigen::Matrix4d &placement,
              double mass, const Eigen::Vector3d &lever, const Eigen::Matrix3d &inertia, double armature,
              const std::string &name);
void set_gravity(TreeModel &model, const Eigen::Vector3d &g);
int config_size(const TreeModel &model);  // Pinocchio's nq
// An operational frame fixed to joint `joint` (Pinocchio's numbering: 0 the base, 1 the first joint, so
// joint j of the kernel's arrays is j + 1) at `placement` (4x4 homogeneous, in that joint's frame), as
// the Python model's model.frames[i] (parentJoint, placement). Returns the frame's index; the same name
// again returns the same index (std::invalid_argument if its joint or placement differ).
int add_frame(TreeModel &model, const std::string &name, int joint, const Eigen::Matrix4d &placement);
int frame_count(const TreeModel &model);  // Pinocchio's nframes (the base's frame "universe" included)
const char *pinocchio_version();          // the Pinocchio whose headers the kernel was compiled with (frames.cpp)

// aba.cpp: q'' of M q'' + C q' + g = tau (the articulated-body algorithm in each joint's frame, as pin.aba)
const Vec &aba(const TreeModel &model, TreeData &data, const Vec &qc, const Vec &v, const Vec &tau);

// A joint frame in the base frame: rotation R, origin p, and its velocity as the linear velocity v of
// the body point at the base origin and the angular velocity w (so a point x moves at v + w x x).
struct JointMotion {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero(), w = Eigen::Vector3d::Zero();
};

// aba.cpp: every joint's JointMotion at (qc, v) (Pinocchio's forwardKinematics); out has njoints entries
void kinematics(const TreeModel &model, TreeData &data, const Vec &qc, const Vec &v, std::vector<JointMotion> &out);
// aba.cpp: aba with external wrenches on the joints, each (force, moment about the base origin) in the base frame,
// right after kinematics at the same (qc, v) on the same data: its forward kinematics are that call's (all-zero
// wrenches give aba's q'', bit for bit)
const Vec &aba_with_wrenches(const TreeModel &model, TreeData &data, const Vec &qc, const Vec &v, const Vec &tau,
                             const std::vector<Eigen::Matrix<double, 6, 1>> &wrench);
int joint_count(const TreeModel &model);  // Pinocchio's njoints (the root included)

// jerk.cpp: q''' of M q'' + C q' + g = tau along (qc, v, a = q''), where tau' [N m/s] is the rate of tau: the Newton-Euler
// jerk recursion for w = dRNEA/dq v + dRNEA/dv a, then M^-1 (tau' - w) by the articulated-body recursion (O(n), no
// derivative matrix); overwrites data's kinematics, writes q''' into jerk
void link_jerk(const TreeModel &model, TreeData &data, const Vec &qc, const Vec &v, const Vec &a, const Vec &tau_dot,
               Vec &jerk);

// gravity.cpp: g(q) [N m] (Newton-Euler at rest, as pin.computeGeneralizedGravity), and g with dg/dq [N m/rad]
// into G (G is overwritten; returns g) from the masses and centres of mass
const Vec &gravity(const TreeModel &model, TreeData &data, const Vec &qc);
const Vec &gravity_and_derivative(const TreeModel &model, TreeData &data, const Vec &qc, Mat &G);

// energy.cpp: link kinetic energy 1/2 v^T M v and gravity potential [J]
double kinetic_energy(const TreeModel &model, TreeData &data, const Vec &qc, const Vec &v);
double potential_energy(const TreeModel &model, TreeData &data, const Vec &qc);
// energy.cpp: the gravity potential [J] at the configuration of the last kinetic_energy call on `data` (no second
// forward kinematics; the same value as potential_energy there)
double potential_energy_after_kinetic(const TreeModel &model, TreeData &data);

// frames.cpp: the placement of frame `frame` in the base frame at qc (as pin.framesForwardKinematics)
Placement frame_placement(const TreeModel &model, TreeData &data, const Vec &qc, int frame);
// frames.cpp: that placement, and into J (6 x nv, sized by the caller) the frame's Jacobian in its own frame
// (LOCAL, as pin.computeJointJacobians then pin.getFrameJacobian), linear rows first
Placement frame_jacobian(const TreeModel &model, TreeData &data, const Vec &qc, int frame, Mat &J);
// frames.cpp: SE(3)'s logarithm log6(M) [m, rad] (translation first) and its Jacobian Jlog6(M) (pin.log6, pin.Jlog6)
Vec6 log6(const Placement &M);
Mat6 jlog6(const Placement &M);

}  // namespace vsa
