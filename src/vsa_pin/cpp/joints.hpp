// The kernel's joint collection: revolute, continuous and prismatic joints along x, y, z or
// any axis (the joint kinds vsa_pin.native builds), plus the mimic joint that Pinocchio's
// Model and Data require of every collection. Pinocchio's algorithms are instantiated for
// these 13 types only, not for the 25 of its default collection.
#pragma once

#include <pinocchio/multibody.hpp>

#include "pinocchio_bridge.hpp"

namespace vsa {

namespace pin = pinocchio;

template <typename _Scalar, int _Options>
struct JointCollection {
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;
  typedef boost::variant<
      pin::JointModelRevoluteTpl<Scalar, Options, 0>, pin::JointModelRevoluteTpl<Scalar, Options, 1>,
      pin::JointModelRevoluteTpl<Scalar, Options, 2>, pin::JointModelRevoluteUnalignedTpl<Scalar, Options>,
      pin::JointModelRevoluteUnboundedTpl<Scalar, Options, 0>, pin::JointModelRevoluteUnboundedTpl<Scalar, Options, 1>,
      pin::JointModelRevoluteUnboundedTpl<Scalar, Options, 2>,
      pin::JointModelRevoluteUnboundedUnalignedTpl<Scalar, Options>, pin::JointModelPrismaticTpl<Scalar, Options, 0>,
      pin::JointModelPrismaticTpl<Scalar, Options, 1>, pin::JointModelPrismaticTpl<Scalar, Options, 2>,
      pin::JointModelPrismaticUnalignedTpl<Scalar, Options>,
      boost::recursive_wrapper<pin::JointModelMimicTpl<Scalar, Options, JointCollection>>>
      JointModelVariant;
  typedef boost::variant<
      pin::JointDataRevoluteTpl<Scalar, Options, 0>, pin::JointDataRevoluteTpl<Scalar, Options, 1>,
      pin::JointDataRevoluteTpl<Scalar, Options, 2>, pin::JointDataRevoluteUnalignedTpl<Scalar, Options>,
      pin::JointDataRevoluteUnboundedTpl<Scalar, Options, 0>, pin::JointDataRevoluteUnboundedTpl<Scalar, Options, 1>,
      pin::JointDataRevoluteUnboundedTpl<Scalar, Options, 2>,
      pin::JointDataRevoluteUnboundedUnalignedTpl<Scalar, Options>, pin::JointDataPrismaticTpl<Scalar, Options, 0>,
      pin::JointDataPrismaticTpl<Scalar, Options, 1>, pin::JointDataPrismaticTpl<Scalar, Options, 2>,
      pin::JointDataPrismaticUnalignedTpl<Scalar, Options>,
      boost::recursive_wrapper<pin::JointDataMimicTpl<Scalar, Options, JointCollection>>>
      JointDataVariant;
};

struct PinModel {
  pin::ModelTpl<double, 0, JointCollection> m;
};

struct PinData {
  explicit PinData(const PinModel &model) : d(model.m) {}
  pin::DataTpl<double, 0, JointCollection> d;
};

}  // namespace vsa
