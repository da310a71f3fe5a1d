// The kernel's joint collection: revolute, continuous and prismatic joints along x, y, z or
// any axis (the joint kinds vsa_pin.native builds), plus the mimic joint that Pinocchio's
// Model and Data require of every collection. Pinocchio's algorithms are instantiated for
// these 13 types only, not for the 25 of its default collection.
#pragma once

#include <pinocchio/multibody.hpp>

#include "pinocchio_bridge.hpp"

namespace vsa {

namespace pin = pinocchio;

// the collection's types, for K = Model or Data (one list for both variants)
#define VSA_PIN_JOINTS(K)                                                                                     \
  pin::Joint##K##RevoluteTpl<Scalar, Options, 0>, pin::Joint##K##RevoluteTpl<Scalar, Options, 1>,           \
      pin::Joint##K##RevoluteTpl<Scalar, Options, 2>, pin::Joint##K##RevoluteUnalignedTpl<Scalar, Options>, \
      pin::Joint##K##RevoluteUnboundedTpl<Scalar, Options, 0>,                                              \
      pin::Joint##K##RevoluteUnboundedTpl<Scalar, Options, 1>,                                              \
      pin::Joint##K##RevoluteUnboundedTpl<Scalar, Options, 2>,                                              \
      pin::Joint##K##RevoluteUnboundedUnalignedTpl<Scalar, Options>,                                        \
      pin::Joint##K##PrismaticTpl<Scalar, Options, 0>, pin::Joint##K##PrismaticTpl<Scalar, Options, 1>,     \
      pin::Joint##K##PrismaticTpl<Scalar, Options, 2>, pin::Joint##K##PrismaticUnalignedTpl<Scalar, Options>, \
      boost::recursive_wrapper<pin::Joint##K##MimicTpl<Scalar, Options, JointCollection>>

template <typename _Scalar, int _Options>
struct JointCollection {
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;
  typedef boost::variant<VSA_PIN_JOINTS(Model)> JointModelVariant;
  typedef boost::variant<VSA_PIN_JOINTS(Data)> JointDataVariant;
};

#undef VSA_PIN_JOINTS

struct PinModel {
  pin::ModelTpl<double, 0, JointCollection> m;
};

struct PinData {
  explicit PinData(const PinModel &model)
      : d(model.m), subtree_mass(model.m.njoints), first_moment(model.m.njoints), turned_gravity(model.m.njoints) {}
  pin::DataTpl<double, 0, JointCollection> d;
  // gravity.cpp's work space for dg/dq, per joint: the mass [kg] of the bodies it carries, their first moment
  // sum m c about the base origin [kg m], and gravity's vector crossed with the joint's axis [m/s^2]
  std::vector<double> subtree_mass;
  std::vector<Eigen::Vector3d> first_moment, turned_gravity;
  // aba.cpp's copy of each body's spatial inertia as a 6x6 matrix (the model's inertias do not change once built)
  std::vector<Eigen::Matrix<double, 6, 6>> inertia_matrix;
};

}  // namespace vsa
