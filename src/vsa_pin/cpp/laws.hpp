// vsa_pin._kernel: the controller laws the compiled closed loop runs (controllers/, backends.LoopLaw).
//
// A law turns what the controller read at one cycle into its command u [N m]. Each repeats,
// operation for operation, the `compute` of its Python controller (the reference); the tests
// compare whole logs of the two. A Python law calls back into the controller's own `compute`,
// so a user's controller runs in the same loop as the shipped ones.
#pragma once
#include "cartesian.hpp"
#include "link_damping.hpp"
#include "qbar.hpp"
#include "robot.hpp"

// What the controller reads at one cycle: the plant's state, or what its sensors read.
struct Measured {
  double t = 0.0;  // the run's time [s]
  const double *q = nullptr, *dq = nullptr, *th = nullptr, *dth = nullptr;
};

// One row per cycle of a stretch (a reference), or one row for all of them (a fixed setting).
class Rows {
 public:
  Rows() = default;
  Rows(const Array &a, int n, const char *what) {
    if (a.ndim() == 1) {
      in(a, n, what);
      rows = 1;
    } else if (a.ndim() == 2 && a.shape(1) == n) {
      rows = static_cast<int>(a.shape(0));
    } else {
      throw std::invalid_argument(std::string(what) + " needs " + std::to_string(n) + " values or rows of them");
    }
    data.assign(a.data(), a.data() + a.size());
    width = n;
  }
  // the row of cycle `cycle` of the stretch
  const double *at(int cycle) const { return data.data() + static_cast<std::ptrdiff_t>(rows == 1 ? 0 : cycle) * width; }
  int count() const { return rows; }

 private:
  std::vector<double> data;
  int rows = 0, width = 0;
};

inline Mat matrix_of(const Array &a, int n, const char *what) {
  if (a.ndim() != 2 || a.shape(0) != n || a.shape(1) != n)
    throw std::invalid_argument(std::string(what) + " must be a " + std::to_string(n) + "x" + std::to_string(n) + " matrix");
  return Eigen::Map<const Eigen::Matrix<double, -1, -1, Eigen::RowMajor>>(a.data(), n, n);
}

class Law {
 public:
  explicit Law(int n_, int m_ = -1) : n(n_), m(m_ < 0 ? n_ : m_) {}
  virtual ~Law() = default;
  // u [N m] for what the controller read at cycle `cycle` of the stretch; false where it cannot
  // be computed (a q-bar solve failed, or a Python law raised): the loop stops before that cycle
  virtual bool command(const Measured &m, int cycle, double *u) = 0;
  // q-bar [rad] of the last command, or nullptr for a law that does not compute one
  virtual const double *qbar() const { return nullptr; }
  // the rows of a reference this law needs (1: a fixed setting); the stretch may not be longer
  virtual int rows() const { return 1; }
  const int n;  // joints
  const int m;  // motors: the size of u
};

// (66): u = g(qbar) - J_qbar^T K_P (qbar - q_d) - K_D dtheta (controllers/link_side.py); with m > n motors the
// generalised (66), u = dU/dtheta(theta, qbar) - J_qbar^T K_P (qbar - q_d) - (ds/dtheta)^T K_S (s - s_d) - K_D dtheta,
// s_d one row per cycle or one for all, K_S (m - n values)
class LinkSideLaw : public Law {
 public:
  LinkSideLaw(QbarSolver &s, const Array &q_des, const Array &kp, const Array &kd, double tol_, double rtol_, int max_iter_,
              const py::object &s_des, const py::object &ks_)
      : Law(s.n, s.m), solver(s), qd(q_des, s.n, "q_des"), Kp(matrix_of(kp, s.n, "kp")), Kd(matrix_of(kd, s.m, "kd")),
        tol(tol_), rtol(rtol_), max_iter(max_iter_) {
    const int v = static_cast<int>(s.r->via.size());
    if (s.r->many) {
      if (s_des.is_none() || ks_.is_none()) throw std::invalid_argument("the generalised (66) needs s_des and ks");
      sd = Rows(s_des.cast<Array>(), v, "s_des");
      Array k = ks_.cast<Array>();
      ks.assign(in(k, v, "ks"), k.data() + v);
      if (sd.count() != 1 && qd.count() != 1 && sd.count() != qd.count())
        throw std::invalid_argument("s_des and q_des need as many rows");
    }
  }
  bool command(const Measured &ms, int cycle, double *u) override {
    if (m != n)
      return solver.link_side_many_core(ms.th, ms.dth, qd.at(cycle), Kp.data(), Kd.data(), sd.at(cycle), ks.data(), tol,
                                        rtol, max_iter, u);
    return solver.link_side_core(ms.th, ms.dth, qd.at(cycle), Kp.data(), Kd.data(), tol, rtol, max_iter, u);
  }
  const double *qbar() const override { return solver.q.data(); }
  int rows() const override { return std::max(qd.count(), m != n ? sd.count() : 1); }

 private:
  QbarSolver &solver;
  Rows qd, sd;
  std::vector<double> ks;
  Eigen::Matrix<double, -1, -1, Eigen::RowMajor> Kp, Kd;  // row by row, as link_side_core reads them
  double tol, rtol;
  int max_iter;
};

// (65): u = g(q_d) - K_P (theta - theta_d) - K_D dtheta, g(q_d) and theta_d given (controllers/motor_pd.py)
class MotorPDLaw : public Law {
 public:
  // m > n motors (m_): g_des the springs' motor torque at (theta_d, q_d), K_P the motor-space stiffness (m x m)
  MotorPDLaw(int n_, const Array &g_des, const Array &theta_des, const Array &kp, const Array &kd, int m_)
      : Law(n_, m_), g(g_des, m, "g_des"), thd(theta_des, m, "theta_des"), Kp(matrix_of(kp, m, "kp")),
        Kd(matrix_of(kd, m, "kd")), e(m) {
    if (g.count() != thd.count()) throw std::invalid_argument("g_des and theta_des need as many rows");
  }
  bool command(const Measured &ms, int cycle, double *u) override {
    const double *gd = g.at(cycle), *td = thd.at(cycle);
    for (int j = 0; j < m; ++j) e[j] = ms.th[j] - td[j];
    Eigen::Map<Vec>(u, m) = Eigen::Map<const Vec>(gd, m) - Kp * e - Kd * Eigen::Map<const Vec>(ms.dth, m);
    return true;
  }
  int rows() const override { return g.count(); }

 private:
  Rows g, thd;
  Mat Kp, Kd;
  Vec e;
};

// (67): u = g(q) - K_P (q - q_d) - K_D dtheta, g on the controller's model (controllers/link_pd.py)
class LinkPDLaw : public Law {
 public:
  LinkPDLaw(std::shared_ptr<Robot> robot, const Array &q_des, const Array &kp, const Array &kd)
      : Law(robot->n), r(std::move(robot)), data(vsa::new_data(*r->model)), qd(q_des, n, "q_des"),
        Kp(matrix_of(kp, n, "kp")), Kd(matrix_of(kd, n, "kd")), qc(r->nq), e(n) {}
  bool command(const Measured &m, int cycle, double *u) override {
    r->configuration(m.q, qc);
    const Vec &grav = vsa::gravity(*r->model, *data, qc);
    const double *qd_now = qd.at(cycle);
    for (int j = 0; j < n; ++j) e[j] = m.q[j] - qd_now[j];
    Eigen::Map<Vec>(u, n) = grav - Kp * e - Kd * Eigen::Map<const Vec>(m.dth, n);
    return true;
  }
  int rows() const override { return qd.count(); }

 private:
  std::shared_ptr<Robot> r;
  vsa::DataPtr data;
  Rows qd;
  Mat Kp, Kd;
  Vec qc, e;
};

// The Cartesian impedance (controllers/cartesian.py): (66) with grad V_x(qbar) in place of K_P (qbar - q_d),
// u = g(qbar) - J_qbar^T grad V_x(qbar) - K_D dtheta, J_qbar^T w = K (dg/dq + K)^-1 w (25)
class CartesianLaw : public Law {
 public:
  CartesianLaw(QbarSolver &s, CartesianTask &t, const Array &kd, double tol_, double rtol_, int max_iter_)
      : Law(s.n), solver(s), task(t), Kd(matrix_of(kd, s.n, "kd")), zero(Eigen::Matrix<double, -1, -1, Eigen::RowMajor>::Zero(n, n)),
        qd(Vec::Zero(n)), w(n), tol(tol_), rtol(rtol_), max_iter(max_iter_) {
    if (t.n != n) throw std::invalid_argument("the Cartesian task and the controller must have the same joints");
  }
  bool command(const Measured &m, int, double *u) override {
    if (!solver.link_side_core(m.th, m.dth, qd.data(), zero.data(), Kd.data(), tol, rtol, max_iter, u)) return false;
    task.gradient(solver.q.data(), w.data());
    if (!w.allFinite()) return false;
    solver.llt.solve_in_place(w.data());
    Eigen::Map<Vec>(u, n) -= solver.k.cwiseProduct(w);
    return true;
  }
  const double *qbar() const override { return solver.q.data(); }

 private:
  QbarSolver &solver;
  CartesianTask &task;
  Eigen::Matrix<double, -1, -1, Eigen::RowMajor> Kd, zero;
  Vec qd, w;
  double tol, rtol;
  int max_iter;
};

// Link-side damping around an inner law (controllers/link_damping.py): the inner law commands the virtual
// motor (eta, deta), and the real motor gets the torque that keeps theta where eta's definition puts it
class LinkDampingLaw : public Law {
 public:
  LinkDampingLaw(std::shared_ptr<Law> inner_, LinkDamping &core_)
      : Law(inner_->n), inner(std::move(inner_)), core(core_), eta(n), deta(n), u_inner(n) {
    if (core.joints() != n) throw std::invalid_argument("the damping and the inner controller must have the same joints");
  }
  bool command(const Measured &m, int cycle, double *u) override {
    if (!core.virtual_motor(m.q, m.dq, m.th, m.dth, eta.data(), deta.data())) return false;
    Measured virt = m;
    virt.th = eta.data();
    virt.dth = deta.data();
    if (!inner->command(virt, cycle, u_inner.data())) return false;
    core.motor_torque(u_inner.data(), u);
    return true;
  }
  const double *qbar() const override { return inner->qbar(); }
  int rows() const override { return inner->rows(); }

 private:
  std::shared_ptr<Law> inner;
  LinkDamping &core;
  Vec eta, deta, u_inner;
};

// A controller's own `compute`, in Python: command(cycle, t, q, dq, theta, dtheta) -> u, or None
// where it raised (the Python side keeps the error and raises it after the stretch).
class PythonLaw : public Law {
 public:
  PythonLaw(int n_, py::object fn, int m_) : Law(n_, m_), command_fn(std::move(fn)) {}
  bool command(const Measured &ms, int cycle, double *u) override {
    py::gil_scoped_acquire gil;
    auto arr = [&](const double *v, int size) {
      Array a = out(size);
      std::copy(v, v + size, a.mutable_data());
      return a;
    };
    py::object r = command_fn(cycle, ms.t, arr(ms.q, n), arr(ms.dq, n), arr(ms.th, m), arr(ms.dth, m));
    if (r.is_none()) return false;
    const Array a = r.cast<Array>();
    std::copy(in(a, m, "u"), a.data() + m, u);
    return true;
  }
  py::object command_fn;
};
