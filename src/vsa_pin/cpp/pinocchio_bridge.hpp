// The few Pinocchio algorithms the kernel calls, behind plain Eigen signatures.
//
// Each algorithm is compiled in a translation unit of its own (model.cpp, aba.cpp,
// gravity.cpp, energy.cpp), for a joint collection holding only the joint types the kernel
// builds (joints.hpp): the compile then runs on every core, each compiler process stays
// small, and the bindings (_kernel.cpp) never parse Pinocchio's headers.
#pragma once

#include <memory>
#include <string>

#include <Eigen/Core>

namespace vsa {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;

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
const char *pinocchio_version();          // the Pinocchio the kernel was compiled against

// aba.cpp: q'' of M q'' + C q' + g = tau (Pinocchio's aba, local convention as its default)
const Vec &aba(const PinModel &model, PinData &data, const Vec &qc, const Vec &v, const Vec &tau);

// gravity.cpp: g(q) [N m], and g with dg/dq into G (G is overwritten; returns g)
const Vec &gravity(const PinModel &model, PinData &data, const Vec &qc);
const Vec &gravity_and_derivative(const PinModel &model, PinData &data, const Vec &qc, Mat &G);

// energy.cpp: link kinetic energy 1/2 v^T M v and gravity potential [J]
double kinetic_energy(const PinModel &model, PinData &data, const Vec &qc, const Vec &v);
double potential_energy(const PinModel &model, PinData &data, const Vec &qc);

}  // namespace vsa
