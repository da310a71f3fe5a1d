// Pinocchio's articulated-body algorithm and forward kinematics for the kernel's joint collection (pinocchio_bridge.hpp).
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

#include "joints.hpp"

namespace vsa {

namespace {

using Model = pin::ModelTpl<double, 0, JointCollection>;
using Data = pin::DataTpl<double, 0, JointCollection>;

// The first pass of Pinocchio's ABA (local convention, AbaLocalConventionForwardStep1, the convention pin.aba defaults
// to), with each body's 6x6 inertia copied from PinData's cache instead of rebuilt from the inertia every call.
struct AbaStep1 : pin::fusion::JointUnaryVisitorBase<AbaStep1> {
  typedef boost::fusion::vector<const Model &, Data &, const std::vector<Mat6> &, const Vec &, const Vec &> ArgsType;

  template <typename JointModel>
  static void algo(const pin::JointModelBase<JointModel> &jmodel, pin::JointDataBase<typename JointModel::JointDataDerived> &jdata,
                   const Model &model, Data &data, const std::vector<Mat6> &inertia, const Vec &q, const Vec &v) {
    const auto i = jmodel.id();
    jmodel.calc(jdata.derived(), q, v);
    const auto parent = model.parents[i];
    data.liMi[i] = model.jointPlacements[i] * jdata.M();
    data.v[i] = jdata.v();
    if (parent > 0) data.v[i] += data.liMi[i].actInv(data.v[parent]);
    data.a_gf[i] = jdata.c() + (data.v[i] ^ jdata.v());
    data.Yaba[i] = inertia[static_cast<std::size_t>(i)];
    data.h[i] = model.inertias[i] * data.v[i];
    data.f[i] = data.v[i].cross(data.h[i]);
  }
};

// Pinocchio's last pass (AbaLocalConventionForwardStep2) for q'' alone: the bodies' accelerations and forces, which
// it also fills in, are not needed here.
struct AbaStep3 : pin::fusion::JointUnaryVisitorBase<AbaStep3> {
  typedef boost::fusion::vector<const Model &, Data &> ArgsType;

  template <typename JointModel>
  static void algo(const pin::JointModelBase<JointModel> &jmodel, pin::JointDataBase<typename JointModel::JointDataDerived> &jdata,
                   const Model &model, Data &data) {
    const auto i = jmodel.id();
    data.a_gf[i] += data.liMi[i].actInv(data.a_gf[model.parents[i]]);
    jmodel.jointVelocitySelector(data.ddq).noalias() =
        jdata.Dinv() * jmodel.jointVelocitySelector(data.u) - jdata.UDinv().transpose() * data.a_gf[i].toVector();
    data.a_gf[i] += jdata.S() * jmodel.jointVelocitySelector(data.ddq);
  }
};

// Each body's 6x6 spatial inertia, made once per PinData
const std::vector<Mat6> &inertia_matrices(const PinModel &model, PinData &data) {
  const auto nj = static_cast<std::size_t>(model.m.njoints);
  if (data.inertia_matrix.size() != nj) {
    data.inertia_matrix.resize(nj);
    for (std::size_t i = 0; i < nj; ++i) data.inertia_matrix[i] = model.m.inertias[i].matrix();
  }
  return data.inertia_matrix;
}

}  // namespace

const Vec &aba(const PinModel &model, PinData &data, const Vec &qc, const Vec &v, const Vec &tau) {
  // pin.aba's q'' (pin::impl::abaLocalConvention) in the same operations, without the outputs it does not return
  const auto &m = model.m;
  auto &d = data.d;
  const auto nj = static_cast<std::size_t>(m.njoints);
  const auto &inertia = inertia_matrices(model, data);
  d.v[0].setZero();
  d.a_gf[0] = -m.gravity;
  d.f[0].setZero();
  d.u = tau;
  for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(nj); ++i)
    AbaStep1::run(m.joints[i], d.joints[i], AbaStep1::ArgsType(m, d, inertia, qc, v));
  using Pass2 = pin::impl::AbaLocalConventionBackwardStep<double, 0, JointCollection>;
  for (pin::JointIndex i = static_cast<pin::JointIndex>(nj) - 1; i > 0; --i)
    Pass2::run(m.joints[i], d.joints[i], Pass2::ArgsType(m, d));
  for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(nj); ++i)
    AbaStep3::run(m.joints[i], d.joints[i], AbaStep3::ArgsType(m, d));
  return d.ddq;
}


void kinematics(const PinModel &model, PinData &data, const Vec &qc, const Vec &v, std::vector<JointMotion> &out) {
  pin::forwardKinematics(model.m, data.d, qc, v);
  const auto nj = static_cast<std::size_t>(model.m.njoints);
  out.resize(nj);
  for (std::size_t i = 0; i < nj; ++i) {
    const auto &M = data.d.oMi[i];
    const auto vw = M.act(data.d.v[i]);  // the joint's spatial velocity in the base frame, at its origin
    out[i].R = M.rotation();
    out[i].p = M.translation();
    out[i].v = vw.linear();
    out[i].w = vw.angular();
  }
}

namespace {

// The first pass of Pinocchio's ABA (local convention, AbaLocalConventionForwardStep1) after
// forwardKinematics at (q, v): the joints' data, liMi and v are already those it would compute (the
// same operations), so only the rest of it is done here, with each joint's external wrench.
struct AbaAfterKinematicsStep1 : pin::fusion::JointUnaryVisitorBase<AbaAfterKinematicsStep1> {
  using Model = pin::ModelTpl<double, 0, JointCollection>;
  using Data = pin::DataTpl<double, 0, JointCollection>;
  typedef boost::fusion::vector<const Model &, Data &, const std::vector<Mat6> &, const std::vector<Eigen::Matrix<double, 6, 1>> &>
      ArgsType;

  template <typename JointModel>
  static void algo(const pin::JointModelBase<JointModel> &jmodel, pin::JointDataBase<typename JointModel::JointDataDerived> &jdata,
                   const Model &model, Data &data, const std::vector<Mat6> &inertia,
                   const std::vector<Eigen::Matrix<double, 6, 1>> &wrench) {
    const auto i = jmodel.id();
    data.a_gf[i] = jdata.c() + (data.v[i] ^ jdata.v());
    data.Yaba[i] = inertia[static_cast<std::size_t>(i)];
    data.h[i] = model.inertias[i] * data.v[i];
    data.f[i] = data.v[i].cross(data.h[i]);  // -f_ext
    const Eigen::Matrix<double, 6, 1> &w = wrench[static_cast<std::size_t>(i)];
    if (!w.isZero(0.0))  // the wrench into the joint's frame, as Pinocchio's fext
      data.f[i] -= data.oMi[i].actInv(pin::Force(Eigen::Vector3d(w.head<3>()), Eigen::Vector3d(w.tail<3>())));
  }
};

}  // namespace

const Vec &aba_with_wrenches(const PinModel &model, PinData &data, const Vec &qc, const Vec &v, const Vec &tau,
                             const std::vector<Eigen::Matrix<double, 6, 1>> &wrench) {
  // pin::impl::abaLocalConvention with fext (q'' alone, as aba), its forward kinematics taken from the kinematics call at (qc, v)
  (void)qc;
  (void)v;
  const auto &m = model.m;
  auto &d = data.d;
  d.v[0].setZero();
  d.a_gf[0] = -m.gravity;
  d.u = tau;
  const auto &inertia = inertia_matrices(model, data);
  using Pass1 = AbaAfterKinematicsStep1;
  for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(m.njoints); ++i)
    Pass1::run(m.joints[i], d.joints[i], Pass1::ArgsType(m, d, inertia, wrench));
  using Pass2 = pin::impl::AbaLocalConventionBackwardStep<double, 0, JointCollection>;
  for (pin::JointIndex i = static_cast<pin::JointIndex>(m.njoints) - 1; i > 0; --i)
    Pass2::run(m.joints[i], d.joints[i], Pass2::ArgsType(m, d));
  for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(m.njoints); ++i)
    AbaStep3::run(m.joints[i], d.joints[i], AbaStep3::ArgsType(m, d));
  return d.ddq;
}

int joint_count(const PinModel &model) { return model.m.njoints; }

}  // namespace vsa
