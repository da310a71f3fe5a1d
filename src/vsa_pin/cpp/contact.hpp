// Compliant contact between the arm's collision shapes and the environment, on coal (src/vsa_pin/contact.py).
//
// Kept apart from the rigid-body algorithms: this file and contact.cpp see only Eigen and coal, and the
// kinematics they need arrives as plain joint placements and velocities (JointMotion).
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "rigid_body.hpp"

namespace vsa {

struct ContactSet;  // link shapes and environment objects, in the robot's base frame
struct ContactSetDeleter {
  void operator()(ContactSet *c) const;
};
using ContactSetPtr = std::unique_ptr<ContactSet, ContactSetDeleter>;
using Points = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using Wrench = Eigen::Matrix<double, 6, 1>;  // (force, moment about the base origin) [N, N m]

// shape kinds: contact.SHAPE_CODES
enum ShapeKind { CONVEX = 0, BOX = 1, SPHERE = 2, CAPSULE = 3, CYLINDER = 4, HALFSPACE = 5 };

ContactSetPtr new_contact_set(double slip_velocity);
// a collision shape fixed to `joint` at `placement`; convex shapes are the hull of `points`; `params` are its
// dimensions followed by its smallest effective mass [kg] (contact.smallest_masses)
void add_link_shape(ContactSet &set, int joint, const Eigen::Matrix4d &placement, int kind, const std::vector<double> &params,
                    const Points &points, const Eigen::Vector3d &center, double radius);
// an object at `pose` (base frame), bounding sphere (center, radius), contact stiffness k, damping d, friction mu,
// and Hunt-Crossley's exponent (0: the linear law k delta + d delta')
void add_object(ContactSet &set, int kind, const std::vector<double> &params, const Points &points, const Eigen::Matrix4d &pose,
                const Eigen::Vector3d &center, double radius, double k, double d, double mu, double exponent);
int object_count(const ContactSet &set);
const char *coal_version();  // the coal the kernel was compiled against
int link_shape_count(const ContactSet &set);

// per object: total force on the arm (objects x 3), force-weighted point (objects x 3, NaN: none),
// deepest penetration (objects); and the contact energy, sum over touching pairs of 1/2 k dhat^2
struct ObjectTotals {
  double *force = nullptr, *point = nullptr, *depth = nullptr;
  double energy = 0.0;
};

// Every touching pair at the joints' placements and velocities: each one's wrench is added to
// wrench[joint] (when given), and to the totals (when given). `velocity` false: the springs
// k dhat alone (statics, energy). Returns the number of touching points.
// The work space of contact_wrenches, kept by its caller (an integrator, a batch of rows) so that
// the hot path allocates nothing; one per thread.
struct ContactScratch {
  std::vector<Eigen::Vector3d> world, normals;  // a shape's corners in the base frame (those looked at), their normals
  std::vector<double> depths, weight;           // the corners' depths; per object, the force weights of its point
  std::vector<Eigen::Vector3d> at, along;       // one pair's touching points and their normals
  std::vector<double> deep, share;              // their depths and their shares of the pair's load
  std::vector<std::size_t> hits;                // the corners inside, by index
};

int contact_wrenches(const ContactSet &set, const std::vector<JointMotion> &joints, bool velocity, std::vector<Wrench> *wrench,
                     ObjectTotals *totals, ContactScratch &scratch);

}  // namespace vsa
