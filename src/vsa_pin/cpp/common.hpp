// vsa_pin._kernel: what every part of the kernel shares (NumPy arrays in and out, constants).
#pragma once

#include <algorithm>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "contact.hpp"
#include "rigid_body.hpp"

namespace py = pybind11;

using vsa::Mat;
using vsa::Vec;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

namespace {

constexpr double MAX_STEP = 0.5;  // [rad] largest Newton step on any joint (backends/python.py)
constexpr double FRICTION_VELOCITY = 0.01;  // [rad/s] motor friction f tanh(dtheta / v), v at least this (backends/python.py)
constexpr double FRICTION_TIME = 1e-3;      // [s] and f / (v B) at most 1 / this: v = hypot(FRICTION_VELOCITY, f this / B)
constexpr double SLIP_VELOCITY = 1e-3;      // [m/s] contact friction's v_s (contact.py)

// why run_loop stopped; exported as LOOP_STATUS, the names and values of backends.LoopStatus
enum LoopStatus { DONE = 0, NON_FINITE = 1, DEFLECTION_LIMIT = 2, LAW_FAILED = 3, STEP_BUDGET = 4 };

inline const double *in(const Array &a, Eigen::Index n, const char *what) {
  if (a.ndim() != 1 || a.shape(0) != n)
    throw std::invalid_argument(std::string(what) + " needs " + std::to_string(n) + " values");
  return a.data();
}

// the data of an optional argument of n values (nullptr for None); `keep` holds the array
inline const double *optional_in(const py::object &obj, Array &keep, Eigen::Index n, const char *what) {
  if (obj.is_none()) return nullptr;
  keep = obj.cast<Array>();
  return in(keep, n, what);
}

inline Array out(Eigen::Index n) { return Array(static_cast<py::ssize_t>(n)); }

// a new NumPy array holding v
inline Array copy_of(const Vec &v) {
  Array a = out(v.size());
  Eigen::Map<Vec>(a.mutable_data(), v.size()) = v;
  return a;
}

// a new 4x4 NumPy array holding the homogeneous matrix of M
inline Array homogeneous(const vsa::Placement &M) {
  Array a({py::ssize_t(4), py::ssize_t(4)});
  Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>> H(a.mutable_data());
  H.setIdentity();
  H.topLeftCorner<3, 3>() = M.R;
  H.topRightCorner<3, 1>() = M.p;
  return a;
}

}  // namespace
