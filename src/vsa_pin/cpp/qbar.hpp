// vsa_pin._kernel: the Newton solver of q-bar (61) and the link-side controller (66) around it.
#pragma once
#include "robot.hpp"
#include "small_cholesky.hpp"

// Newton's method on f_q(q) = g(q) - psi(theta - q) (61), keeping the last solution, its
// Cholesky factor of d2U/dq2 = dg/dq + K (62) and theta for warm starts and J_qbar (25).
class QbarSolver {
 public:
  explicit QbarSolver(std::shared_ptr<Robot> robot)
      : r(std::move(robot)), data(vsa::new_data(*r->model)), n(r->n), m(r->m), qc(r->nq), q(Vec::Zero(n)), q_new(n),
        theta(m), G(Mat::Zero(n, n)), A(n, n), g(n), tau(n), k(n), F(n), dq(n), phi(n), e(n), w(n), motor(m), c1(n), c2(n),
        abs_pos(n), llt(n) {}

  std::shared_ptr<Robot> r;
  vsa::DataPtr data;
  int n, m;  // joints, motors
  Vec qc, q, q_new, theta;
  Mat G, A;
  Vec g, tau, k, F, dq, phi, e, w;
  Vec motor;     // m > n: dU/dtheta at the last evaluation (m)
  Vec c1, c2;    // m > n: d2U/dq dtheta of each joint on its first and second motor at the last converged solve
  Vec abs_pos;   // m > n: |the position coordinates| of theta, for the round-off scale
  const Vec *grav = nullptr;  // g at the last evaluation (held in data)
  SmallCholesky llt;  // of G + K at q when have_factor
  bool have_factor = false;  // a converged solve left its factor (warm start, J_qbar)
  bool solved = false;       // q holds a solve's result
  int iterations = 0;
  double residual = NAN;
  double threshold = NAN;   // tol + rtol * scale at the last solve's end [N m]
  bool converged = false;   // residual <= threshold
  double scale = 0.0;       // max_j k_j (|theta_j| + |q_j|) + |tau_j| at the last evaluation [N m]

  // gravity, its derivative, spring torque and stiffness, residual at x; returns max|F|
  double evaluate(const Vec &x) {
    r->configuration(x.data(), qc);
    grav = &vsa::gravity_and_derivative(*r->model, *data, qc, G);
    if (r->many) return evaluate_many(x);
    phi = theta - x;
    r->spring_eval(phi.data(), tau.data(), k.data());
    F = *grav - tau;
    scale = 0.0;
    for (int j = 0; j < n; ++j)
      scale = std::max(scale, k[j] * (std::abs(theta[j]) + std::abs(x[j])) + std::abs(tau[j]));
    return F.cwiseAbs().maxCoeff();
  }

  // evaluate's springs with m > n motors: the general (61), g(q) + dU/dq(theta, q) = 0 (PythonQbarSolver._newton),
  // out of the hot path of one motor per joint
  [[gnu::noinline]] double evaluate_many(const Vec &x) {
    r->elastic(theta.data(), x.data(), tau.data(), motor.data(), k.data());
    F = *grav - tau;
    scale = 0.0;
    for (int j = 0; j < n; ++j) scale = std::max(scale, k[j] * (abs_pos[j] + std::abs(x[j])) + std::abs(tau[j]));
    return F.cwiseAbs().maxCoeff();
  }

  // the position coordinates' |.| of theta (m > n), for the round-off scale; the coupling at a converged qbar
  [[gnu::noinline]] void start_many() {
    r->positions(theta.data(), abs_pos.data());
    abs_pos = abs_pos.cwiseAbs();
  }
  [[gnu::noinline]] void finish_many() {
    r->elastic(theta.data(), q.data(), tau.data(), motor.data(), k.data(), c1.data(), c2.data());
  }

  // Solve from the start already in q; the same steps as PythonQbarSolver._newton. It stops
  // at max|f_q| <= tol + rtol * scale: rtol covers the round-off of stiff springs, k |theta| eps.
  void newton(double tol, double rtol, int n_max) {
    if (r->many) start_many();
    double res = evaluate(q);
    int it = 0;
    while (res > tol + rtol * scale && it < n_max && res < INFINITY) {
      if (llt.compute(G, k)) {
        llt.solve(F, dq);
      } else {  // not positive definite here: (7) fails at q
        A = G;
        A.diagonal() += k;
        Eigen::FullPivLU<Mat> lu(A);
        if (!lu.isInvertible()) break;
        dq = lu.solve(F);
      }
      if (res > 1.0) {  // far from qbar: bound the step
        const double big = dq.cwiseAbs().maxCoeff();
        if (big > MAX_STEP) dq *= MAX_STEP / big;
      }
      double t = 1.0, res_new;
      while (true) {  // backtracking on max|f_q| (Armijo)
        q_new = q - t * dq;
        res_new = evaluate(q_new);
        if (res_new <= (1.0 - 1e-4 * t) * res || t < 1e-6) break;
        t *= 0.5;
      }
      ++it;
      q.swap(q_new);
      res = res_new;
    }
    g = *grav;
    iterations = it;
    residual = res;
    threshold = tol + rtol * scale;
    converged = res <= threshold;
    solved = true;
    have_factor = false;
    if (converged) have_factor = llt.compute(G, k);
    if (converged && r->many) finish_many();
  }

  // q <- the first-order prediction qbar + J_qbar (theta_new - theta) if a factor is kept
  void predict_into_q(const double *theta_new) {
    if (!have_factor) return;
    if (r->many) {
      predict_many(theta_new);
      return;
    }
    for (int j = 0; j < n; ++j) w[j] = k[j] * (theta_new[j] - theta[j]);
    llt.solve_in_place(w.data());
    q += w;
  }

  // predict_into_q with m > n motors: J_qbar dtheta = -H^-1 d2U/dq dtheta dtheta
  [[gnu::noinline]] void predict_many(const double *theta_new) {
    {
      for (int j : r->ordinary) {
        const int f = r->first[j];
        w[j] = -(c1[j] * (theta_new[f] - theta[f]));
      }
      for (const Strands &s : r->via) {
        const int f = s.i1;
        w[s.joint] = -(c1[s.joint] * (theta_new[f] - theta[f]) + c2[s.joint] * (theta_new[f + 1] - theta[f + 1]));
      }
      llt.solve_in_place(w.data());
      q += w;
    }
  }

  // solve(theta, q0, tol, rtol, max_iter): Newton from q0; returns (iterations, residual)
  py::tuple solve(const Array &theta_, const Array &q0, double tol, double rtol, int max_iter) {
    const double *th = in(theta_, m, "theta");
    q = Eigen::Map<const Vec>(in(q0, n, "q0"), n);
    theta = Eigen::Map<const Vec>(th, m);
    newton(tol, rtol, max_iter);
    return py::make_tuple(iterations, residual);
  }

  // (66): u = g(qbar) - J_qbar^T K_P (qbar - q_d) - K_D dtheta, qbar warm-started from the
  // kept solution; K_P, K_D as n x n matrices. Returns (u, iterations, residual).
  py::tuple link_side(const Array &theta_, const Array &dtheta_, const Array &q_des, const Array &kp,
                      const Array &kd, double tol, double rtol, int max_iter) {
    Array u = out(n);
    link_side_core(in(theta_, n, "theta"), in(dtheta_, n, "dtheta"), in(q_des, n, "q_des"), gain(kp, "kp"),
                   gain(kd, "kd"), tol, rtol, max_iter, u.mutable_data());
    return py::make_tuple(u, iterations, residual);
  }

  const double *gain(const Array &K, const char *what, int size = -1) const {
    if (size < 0) size = n;
    if (K.ndim() != 2 || K.shape(0) != size || K.shape(1) != size)
      throw std::invalid_argument(std::string(what) + " must be a " + std::to_string(size) + "x" + std::to_string(size) + " matrix");
    return K.data();
  }

  // the generalised (66) with m > n motors: (u, iterations, residual), K_D m x m, s_d and K_S (diagonal) m - n values
  py::tuple link_side_many(const Array &theta_, const Array &dtheta_, const Array &q_des, const Array &kp, const Array &kd,
                           const Array &s_des, const Array &ks, double tol, double rtol, int max_iter) {
    Array u = out(m);
    const auto v = static_cast<Eigen::Index>(r->via.size());
    link_side_many_core(in(theta_, m, "theta"), in(dtheta_, m, "dtheta"), in(q_des, n, "q_des"), gain(kp, "kp"),
                        gain(kd, "kd", m), in(s_des, v, "s_des"), in(ks, v, "ks"), tol, rtol, max_iter, u.mutable_data());
    return py::make_tuple(u, iterations, residual);
  }

  // row i of a row-major size x size matrix times v, summed in order
  static inline double row_dot(const double *a, int i, int size, const double *v) {
    const double *ai = a + static_cast<std::ptrdiff_t>(i) * size;
    double s = 0.0;
    for (int j = 0; j < size; ++j) s += ai[j] * v[j];
    return s;
  }

  // e = qbar - q_d and w = H^-1 K_P e [rad], H = dg/dq + d2U/dq2 the factored Jacobian of (61) at qbar (K_P row-major)
  inline void pull(const double *qd, const double *kp) {
    for (int j = 0; j < n; ++j) e[j] = q[j] - qd[j];
    for (int i = 0; i < n; ++i) w[i] = row_dot(kp, i, n, e.data());  // w = K_P e
    llt.solve_in_place(w.data());
  }

  // u = dU/dtheta(theta, qbar) - J_qbar^T K_P (qbar - q_d) - (ds/dtheta)^T K_S (s - s_d) - K_D dtheta into u (m);
  // -J_qbar^T K_P e = (d2U/dq dtheta)^T H^-1 K_P e, H = dg/dq + d2U/dq2 (LinkSideController, PythonQbarSolver)
  [[gnu::noinline]] bool link_side_many_core(const double *th, const double *dth, const double *qd, const double *kp, const double *kd,
                           const double *sd, const double *ks, double tol, double rtol, int max_iter, double *u) {
    if (solved) {
      predict_into_q(th);
    } else {
      r->positions(th, q.data());
    }
    theta = Eigen::Map<const Vec>(th, m);
    newton(tol, rtol, max_iter);
    Eigen::Map<Vec> uu(u, m);
    if (!converged || !have_factor) {
      uu.setConstant(NAN);
      return false;
    }
    pull(qd, kp);  // w = H^-1 K_P e
    // motor (dU/dtheta at qbar) was left by the solve's last evaluation, at qbar
    for (int i = 0; i < m; ++i) uu[i] = motor[i];
    for (int j : r->ordinary) uu[r->first[j]] += c1[j] * w[j];
    for (std::size_t c = 0; c < r->via.size(); ++c) {
      const Strands &s = r->via[c];
      uu[s.i1] += c1[s.joint] * w[s.joint];
      uu[s.i1 + 1] += c2[s.joint] * w[s.joint];
    }
    for (int i = 0; i < m; ++i) uu[i] -= row_dot(kd, i, m, dth);  // K_D dtheta
    for (std::size_t c = 0; c < r->via.size(); ++c) {  // the stiffness spring (ds/dtheta)^T K_S (s - s_d)
      const Strands &s = r->via[c];
      const double f = ks[c] * (r->stiffness_coordinate(s, th) - sd[c]);
      if (s.pair) {
        uu[s.i1] -= 0.5 * f;
        uu[s.i1 + 1] -= -0.5 * f;
      } else {
        uu[s.i1 + 1] -= 1.0 * f;
      }
    }
    return true;
  }

  // (66) into u; false (u = NaN) when the solve did not converge or left no factor
  bool link_side_core(const double *th, const double *dth, const double *qd, const double *kp, const double *kd,
                      double tol, double rtol, int max_iter, double *u) {
    if (solved) predict_into_q(th);
    else q = Eigen::Map<const Vec>(th, n);
    theta = Eigen::Map<const Vec>(th, n);
    newton(tol, rtol, max_iter);
    Eigen::Map<Vec> uu(u, n);
    if (!converged || !have_factor) {
      uu.setConstant(NAN);
      return false;
    }
    pull(qd, kp);  // J_qbar^T K_P e = K w = K (dg/dq + K)^-1 K_P e (25)
    for (int i = 0; i < n; ++i) uu[i] = g[i] - k[i] * w[i] - row_dot(kd, i, n, dth);
    return true;
  }

  void forget() { solved = have_factor = false; }

  // d2U/dq dtheta (n x m) at the last converged solve with m > n motors (None otherwise), as PythonQbarSolver's
  py::object coupling_py() const {
    if (!r->many || !have_factor) return py::none();
    py::array_t<double> C({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(m)});
    std::fill(C.mutable_data(), C.mutable_data() + C.size(), 0.0);
    for (int j : r->ordinary) C.mutable_data()[j * m + r->first[j]] = c1[j];
    for (const Strands &s : r->via) {
      C.mutable_data()[s.joint * m + s.i1] = c1[s.joint];
      C.mutable_data()[s.joint * m + s.i1 + 1] = c2[s.joint];
    }
    return C;
  }

  // the upper Cholesky factor U (A = U^T U), column-major as LAPACK's dpotrf leaves it
  py::object factor_py() const {
    if (!have_factor) return py::none();
    py::array_t<double, py::array::f_style> U({n, n});
    llt.upper(U.mutable_data());
    return U;
  }
};
