// vsa_pin._kernel: the compiled inner loops of vsa_pin, on the kernel's own rigid-body algorithms (rigid_body.hpp).
//
// The Python package is complete without it; with it, four hot paths run here, each in one
// call from Python, for one motor per joint and for m > n motors (stiffness motors and motor
// pairs: the motor layout and the elastic model U(theta, q) of model/actuators.py, robot.hpp):
//   * QbarSolver: the globalised Newton solve of (61), psi(theta - q, sigma) = g(q) (the general
//     (61), g(q) + dU/dq(theta, q) = 0, with m motors), with J_qbar (25) from the Cholesky factor,
//     and the link-side controller (66) around it (the generalised (66) with m motors);
//   * the closed loop: stretches of control cycles of any controller's law (laws.hpp: the
//     shipped controllers, and a user's own compute called back in Python), with sensors,
//     the torque loop (56), drive limits and the plant's steps;
//   * Integrator: RK4 sub-steps of the plant (53)-(55) (of the 2 n + 2 m state with m motors, their
//     range stops included), fixed or error-controlled (the embedded 3rd-order estimate through the
//     first-same-as-last stage);
//   * the spring laws psi, d psi / d phi of every built-in spring type.
// Each mirrors, operation for operation, the Python code it replaces (src/vsa_pin/equilibrium.py,
// src/vsa_pin/plant.py, src/vsa_pin/springs/), and the tests compare the two.
//
// The arm is rebuilt here from the joint data of the Python model (types, axes, placements,
// inertias, armature, gravity) as a tree of its own (tree.hpp), and the rigid-body algorithms
// Pinocchio runs for it (kinematics, ABA, gravity, energies, frame Jacobians, the link jerk) are
// written out for that tree behind rigid_body.hpp, one file each: no Pinocchio joint type or
// algorithm is instantiated and the module does not link against the Pinocchio library of the
// Python package (only frames.cpp reads Pinocchio's spatial headers, for log6 and Jlog6).

#include "common.hpp"
#include "cartesian.hpp"
#include "laws.hpp"
#include "qbar.hpp"
#include "robot.hpp"

// RK4 sub-steps of x = (q, dq, theta, dtheta) (n, n, m, m) under tau_m / B and tau_ext held (plant.py).
class Integrator {
 public:
  explicit Integrator(std::shared_ptr<Robot> robot)
      : r(std::move(robot)), data(vsa::new_data(*r->model)), n(r->n), m(r->m), nx(2 * n + 2 * m), qc(r->nq), tau(n), k(n),
        phi(n), link(n), v(n), motor_t(m), k1(nx), k2(nx), k3(nx), k4(nx), k5(nx), x(nx), xs(nx), xn(nx), cached_tm(m),
        cached_ext(n) {}

  std::shared_ptr<Robot> r;
  vsa::DataPtr data;
  int n, m, nx;  // joints, motors, state size 2 n + 2 m
  Vec qc, tau, k, phi, link, v;
  Vec motor_t;  // m > n: the springs' torque on each motor, dU/dtheta
  Vec k1, k2, k3, k4, k5, x, xs, xn;
  Vec cached_tm, cached_ext;
  std::vector<vsa::JointMotion> motion;  // contact: the joints' placements and velocities
  std::vector<vsa::Wrench> wrench;       // contact: the wrench on each joint
  vsa::ContactScratch scratch;           // contact: its work space
  bool cached = false, cached_has_ext = false;
  unsigned long cached_version = 0;  // the robot's version the cached stage was computed with
  const double *tm = nullptr, *ext = nullptr;
  std::vector<char> held;  // per motor: stuck over the step (stick-slip), its theta'' held at 0
  bool any_held = false;

  // The contact at a state, per object (contact_rows' columns): what run_loop logs at each cycle's start. It is taken
  // from the plant's own evaluation there (the sub-step's first stage, or the last accepted stage of the cycle
  // before), not evaluated again.
  struct Totals {
    std::vector<double> force, point, depth;
    double energy = 0.0;
    // cleared for k objects (no force, no point, no depth), and the view contact_wrenches adds to
    vsa::ObjectTotals open(std::size_t k) {
      force.assign(3 * k, 0.0);
      point.assign(3 * k, NAN);
      depth.assign(k, 0.0);
      vsa::ObjectTotals o;
      o.force = force.data();
      o.point = point.data();
      o.depth = depth.data();
      return o;
    }
  };
  bool capture = false;       // run_loop logs the contact: the stages at x and at each step's end record theirs
  Totals at_x, at_next, start;  // at x (when at_x_known), at the stage being tried, at the cycle's start x
  bool at_x_known = false;
  vsa::ObjectTotals *into = nullptr;  // where rhs adds the contact's totals (none: not recorded)

  // rhs at s, its contact recorded in t
  void rhs_into(const Vec &s, Vec &d, Totals &t) {
    vsa::ObjectTotals o = t.open(static_cast<std::size_t>(vsa::object_count(*r->contacts)));
    struct Off {
      vsa::ObjectTotals *&into;
      ~Off() { into = nullptr; }
    } off{into};  // however rhs ends
    into = &o;
    rhs(s, d);
    t.energy = o.energy;
  }

  // the contact at s alone, into t (no stage: x's own stage is one the plant reuses)
  void contact_at(const Vec &s, Totals &t) {
    vsa::ObjectTotals o = t.open(static_cast<std::size_t>(vsa::object_count(*r->contacts)));
    r->configuration(s.data(), qc);
    v = s.segment(n, n);
    vsa::kinematics(*r->model, *data, qc, v, motion);
    vsa::contact_wrenches(*r->contacts, motion, true, nullptr, &o, scratch);
    t.energy = o.energy;
  }

  // xdot at s: the plant's right-hand side (53)-(55)
  void rhs(const Vec &s, Vec &d) {
    if (r->many) {
      rhs_many(s, d);
      return;
    }
    const double *q = s.data(), *dq = q + n, *th = q + 2 * n, *dth = q + 3 * n;
    for (int j = 0; j < n; ++j) phi[j] = th[j] - q[j];
    r->spring_eval(phi.data(), tau.data(), k.data());
    for (int j = 0; j < n; ++j) link[j] = tau[j] - r->d_q[j] * dq[j] + (ext ? ext[j] : 0.0);
    if (r->stops)
      for (int j = 0; j < n; ++j) link[j] += r->end_stop(j, q[j], dq[j]);
    r->configuration(q, qc);
    v = s.segment(n, n);
    if (r->touches) {  // the environment pushes on the links: wrenches on their joints
      vsa::kinematics(*r->model, *data, qc, v, motion);
      wrench.assign(motion.size(), vsa::Wrench::Zero());
      vsa::contact_wrenches(*r->contacts, motion, true, &wrench, into, scratch);
      const Vec &ddq = vsa::aba_with_wrenches(*r->model, *data, qc, v, link, wrench);  // on the kinematics just done
      finish(s, d, ddq, dth);
      return;
    }
    const Vec &ddq = vsa::aba(*r->model, *data, qc, v, link);
    finish(s, d, ddq, dth);
  }

  // xdot with m > n motors (PythonIntegrator._make_rhs): x = (q, dq, theta, dtheta) of 2 n + 2 m,
  // M q'' + C q' + g = -dU/dq + tau_ext - D_q q' (+ end stops, contact), B theta'' = tau_m - dU/dtheta - D_theta theta'
  // - friction + range stops
  [[gnu::noinline]] void rhs_many(const Vec &s, Vec &d) {
    const double *q = s.data(), *dq = q + n, *th = q + 2 * n, *dth = th + m;
    r->elastic(th, q, tau.data(), motor_t.data(), k.data());
    for (int j = 0; j < n; ++j) link[j] = tau[j] - r->d_q[j] * dq[j] + (ext ? ext[j] : 0.0);
    if (r->stops)
      for (int j = 0; j < n; ++j) link[j] += r->end_stop(j, q[j], dq[j]);
    r->configuration(q, qc);
    v = s.segment(n, n);
    if (r->touches) {
      vsa::kinematics(*r->model, *data, qc, v, motion);
      wrench.assign(motion.size(), vsa::Wrench::Zero());
      vsa::contact_wrenches(*r->contacts, motion, true, &wrench, into, scratch);
      d.segment(n, n) = vsa::aba_with_wrenches(*r->model, *data, qc, v, link, wrench);
    } else {
      d.segment(n, n) = vsa::aba(*r->model, *data, qc, v, link);
    }
    d.segment(0, n) = s.segment(n, n);
    d.segment(2 * n, m) = s.segment(2 * n + m, m);
    for (int i = 0; i < m; ++i) {
      double motor = motor_t[i] + r->d_th[i] * dth[i];
      if (r->rubs)
        motor += r->friction[i] * std::tanh(dth[i] / std::hypot(FRICTION_VELOCITY, r->friction[i] * FRICTION_TIME * r->inv_b[i]));
      if (r->ranges) motor -= r->range_stop(i, th[i], dth[i]);
      d[2 * n + m + i] = tm[i] - motor * r->inv_b[i];
    }
    if (any_held)
      for (int i = 0; i < m; ++i)
        if (held[i]) d[2 * n + m + i] = 0.0;  // stuck: the static friction balances the rest
  }

  // the rest of xdot once q'' is known
  void finish(const Vec &s, Vec &d, const Vec &ddq, const double *dth) {
    d.segment(0, n) = s.segment(n, n);
    d.segment(n, n) = ddq;
    d.segment(2 * n, n) = s.segment(3 * n, n);
    for (int j = 0; j < n; ++j) {
      double motor = tau[j] + r->d_th[j] * dth[j];
      if (r->rubs)  // regularised Coulomb, its slope at rest at most B / FRICTION_TIME (backends.python.friction_velocity)
        motor += r->friction[j] * std::tanh(dth[j] / std::hypot(FRICTION_VELOCITY, r->friction[j] * FRICTION_TIME * r->inv_b[j]));
      d[3 * n + j] = tm[j] - motor * r->inv_b[j];
    }
    if (any_held)
      for (int j = 0; j < n; ++j)
        if (held[j]) d[3 * n + j] = 0.0;  // stuck: the static friction balances the rest
  }

  void bind(const Array &tm_b, const py::object &tau_ext, Array &ext_arr) {
    tm = in(tm_b, m, "tau_m");
    ext = optional_in(tau_ext, ext_arr, n, "tau_ext");
  }

  Array x_out() const { return copy_of(x); }

  // xdot at x_ under tau_m / B and tau_ext (for Plant.dynamics and the tests)
  Array rhs_py(const Array &x_, const Array &tm_b, py::object tau_ext) {
    Array ext_arr;
    bind(tm_b, tau_ext, ext_arr);
    xs = Eigen::Map<const Vec>(in(x_, nx, "x"), nx);
    rhs(xs, k5);
    cached = false;  // k5 held the next sub-step's k1
    return copy_of(k5);
  }

  // `substeps` equal RK4 sub-steps of size h; returns the new state
  Array fixed(const Array &x_, const Array &tm_b, py::object tau_ext, double h, int substeps) {
    Array ext_arr;
    bind(tm_b, tau_ext, ext_arr);
    x = Eigen::Map<const Vec>(in(x_, nx, "x"), nx);
    fixed_core(h, substeps);
    return x_out();
  }

  // `substeps` equal RK4 sub-steps of size h on x, with the inputs bound
  void fixed_core(double h, int substeps) {
    const double h2 = 0.5 * h, h6 = h / 6.0;
    for (int i = 0; i < substeps; ++i) {
      if (capture && i == 0) rhs_into(x, k1, start);
      else rhs(x, k1);
      xs = x + h2 * k1;
      rhs(xs, k2);
      xs = x + h2 * k2;
      rhs(xs, k3);
      xs = x + h * k3;
      rhs(xs, k4);
      x += h6 * (k1 + 2.0 * (k2 + k3) + k4);
    }
    cached = false;
  }

  // Error-controlled RK4 over dt from sub-step size h; reuses k1 of the last call when the
  // inputs are the same (first-same-as-last). After `budget` sub-steps (accepted and rejected;
  // 0: none) it stops short. Returns (x, h, accepted, rejected, the part of dt left undone).
  py::tuple adaptive(const Array &x_, const Array &tm_b, py::object tau_ext, double dt, double h_,
                     double atol, double rtol, int budget) {
    Array ext_arr;
    bind(tm_b, tau_ext, ext_arr);
    x = Eigen::Map<const Vec>(in(x_, nx, "x"), nx);
    int accepted = 0, rejected = 0;
    double left = 0.0;
    const double h_ctl = adaptive_core(dt, h_, atol, rtol, accepted, rejected, budget, left);
    return py::make_tuple(x_out(), h_ctl, accepted, rejected, left);
  }

  // the sub-steps of `adaptive` on x, with the inputs bound; returns the next sub-step size and,
  // in left_out, the part of dt the budget left undone (0 when complete or non-finite)
  double adaptive_core(double dt, double h_ctl, double atol, double rtol, int &accepted, int &rejected, int budget,
                       double &left_out) {
    Eigen::Map<const Vec> tmv(tm, m);
    const bool reuse = cached && cached_version == r->version && (ext != nullptr) == cached_has_ext &&
                       (ext == nullptr || Eigen::Map<const Vec>(ext, n) == cached_ext);
    if (!reuse) {
      if (capture) rhs_into(x, k1, at_x);
      else rhs(x, k1);
      at_x_known = capture;
    } else if (!(tmv == cached_tm)) {  // the last stage at this x: tau_m / B enters the motor rows alone, and linearly
      for (int j = 0; j < m; ++j) k1[2 * n + m + j] += tm[j] - cached_tm[j];
    }
    if (capture) {
      if (!at_x_known) contact_at(x, at_x);  // a stage reused from a step that recorded none
      at_x_known = true;
      start = at_x;
    }
    double left = dt;
    bool finite = true;
    left_out = 0.0;
    while (left > 0.0) {
      if (budget > 0 && accepted + rejected >= budget) {  // the sub-step collapsed: stop where it got to
        left_out = left;
        cached = false;
        return h_ctl;
      }
      const double m = std::ceil(left / h_ctl - 1e-9);
      const double h = left / m;
      xs = x + (0.5 * h) * k1;
      rhs(xs, k2);
      xs = x + (0.5 * h) * k2;
      rhs(xs, k3);
      xs = x + h * k3;
      rhs(xs, k4);
      xn = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4);
      if (capture) rhs_into(xn, k5, at_next);
      else rhs(xn, k5);
      double err = 0.0;
      for (int i = 0; i < nx; ++i) {
        const double v = std::abs(k4[i] - k5[i]) / (atol + rtol * std::abs(xn[i]));
        if (std::isnan(v)) {
          err = NAN;
          break;
        }
        if (v > err) err = v;
      }
      err *= h / 6.0;
      if (!std::isfinite(err)) {
        x = xn;
        finite = false;
        break;
      }
      h_ctl = h * std::min(5.0, std::max(0.2, 0.9 * std::pow(0.5 / std::max(err, 1e-12), 0.25)));
      if (err <= 1.0) {
        x.swap(xn);
        k1.swap(k5);
        if (capture) std::swap(at_x, at_next);
        at_x_known = capture;
        left -= h;
        ++accepted;
        if (m == 1.0) break;
      } else {
        ++rejected;
      }
    }
    cached = finite;
    cached_version = r->version;
    if (finite) {
      cached_tm = tmv;
      cached_has_ext = ext != nullptr;
      if (ext) cached_ext = Eigen::Map<const Vec>(ext, n);
    }
    return h_ctl;
  }

  void forget() { cached = false; }

  // the motors marked stay at rest from now on (their theta'' is 0); a new mask drops the cached stage
  void set_held(const std::vector<char> &mask) {
    if (mask == held) return;
    held = mask;
    any_held = std::find(held.begin(), held.end(), char(1)) != held.end();
    cached = false;
  }

  void hold_py(const py::array_t<bool, py::array::c_style | py::array::forcecast> &mask) {
    if (mask.ndim() != 1 || mask.shape(0) != m) throw std::invalid_argument("held needs one entry per motor");
    std::vector<char> next(static_cast<std::size_t>(m));
    for (int i = 0; i < m; ++i) next[static_cast<std::size_t>(i)] = mask.data()[i] ? 1 : 0;
    set_held(next);
  }

  py::array_t<bool> held_py() const {
    py::array_t<bool> out(m);
    for (int i = 0; i < m; ++i) out.mutable_data()[i] = !held.empty() && held[static_cast<std::size_t>(i)];
    return out;
  }

  // stick-slip at the start of a step of `dt` under the applied tau_m (Plant.stuck_motors): a motor with static
  // friction F sticks when it would come to rest within the step, B |theta'| <= (F_c + D |theta'| - sign(theta') tau) dt,
  // with tau = tau_m - dU/dtheta (+ its range stop) and |tau| <= F; a stuck motor's speed goes to 0 (into the friction)
  // and the integrator holds it over the step
  void stick(double dt, const Vec &tmv) {
    const double *dth = x.data() + 2 * n + m, *th = x.data() + 2 * n;
    const double *demand = motor_torque_at(x);
    std::vector<char> next(static_cast<std::size_t>(m), 0);
    bool zeroed = false;
    for (int i = 0; i < m; ++i) {
      const double f = r->hold[i];
      if (!(f > 0.0)) continue;
      double net = tmv[i] - demand[i];
      if (r->many && r->ranges) net += r->range_stop(i, th[i], 0.0);
      const double v = dth[i], sign = (v > 0.0) - (v < 0.0);
      const double slowing = r->friction[i] + r->d_th[i] * std::abs(v) - sign * net;
      if (std::abs(v) <= slowing * dt * r->inv_b[i] && std::abs(net) <= f) {
        next[static_cast<std::size_t>(i)] = 1;
        if (dth[i] != 0.0) {
          x[2 * n + m + i] = 0.0;
          zeroed = true;
        }
      }
    }
    if (zeroed) cached = false;
    set_held(next);
  }

  // Up to `cycles` control periods of a controller's law (laws.hpp) on the plant, each: log the
  // state into X[row], compute u from what the controller reads (the plant's state, or its sensors
  // at `sensors`), the torque loop (56) around it when `ratio` = B B_theta^-1 is given, log u,
  // tau_m and (for a law that computes it) qbar, then integrate one period with tau_m held (fixed:
  // `substeps` of h; adaptive: from sub-step size h) and tau_ext held over the whole stretch. Cycle
  // `done` runs at t0 + done * period [s]. A cycle that would change which springs are past
  // `limit`, end in a non-finite state or run out of the sub-step budget is logged but not stepped,
  // and one whose law fails (LAW_FAILED) is logged no further than x, so that the caller redoes or
  // reports it on its own path. Returns (cycles done, x, h, accepted, rejected, the LoopStatus it
  // stopped with).
  // What the controller reads at log row `row` (sensors.py): Q(x[row - d] + bias + noise), velocities
  // exact or filtered differences of the read positions; writes the true tau and the reading to their logs
  struct Reading {
    const double *sd = nullptr, *step = nullptr, *bias = nullptr;  // (5, w), w = max(n, m): q, dq, theta, dtheta, tau
    const double *normals = nullptr;                               // (cycles, 5, w) standard normals, or none
    int delay = 0;
    bool difference = false;
    double alpha = 0.0, period = 0.0;
    double *tau_log = nullptr, *meas = nullptr;  // (rows, m) true tau on the motors, (rows, 5, w) readings
    Array keep[6];
  };

  static const double *block(const py::handle &obj, Array &keep, py::ssize_t rows, int n, const char *what) {
    keep = obj.cast<Array>();
    if (keep.ndim() != 2 || keep.shape(0) != rows || keep.shape(1) != n || !(keep.flags() & py::array::c_style))
      throw std::invalid_argument(std::string(what) + " needs " + std::to_string(rows) + " rows of " + std::to_string(n));
    return keep.data();
  }

  Reading reading_of(const py::object &sensors, int cycles, py::ssize_t rows_needed) {
    Reading s;
    if (sensors.is_none()) return s;
    const py::tuple t = sensors.cast<py::tuple>();
    if (t.size() != 9) throw std::invalid_argument("sensors needs (noise, step, bias, delay, difference, alpha, normals, tau_log, meas_log)");
    const int w = m;  // m >= n
    s.sd = block(t[0], s.keep[0], 5, w, "sensor noise");
    s.step = block(t[1], s.keep[1], 5, w, "sensor step");
    s.bias = block(t[2], s.keep[2], 5, w, "sensor bias");
    s.delay = t[3].cast<int>();
    s.difference = t[4].cast<bool>();
    s.alpha = t[5].cast<double>();
    if (!t[6].is_none()) {
      s.keep[3] = t[6].cast<Array>();
      if (s.keep[3].ndim() != 3 || s.keep[3].shape(0) < cycles || s.keep[3].shape(1) != 5 || s.keep[3].shape(2) != w ||
          !(s.keep[3].flags() & py::array::c_style))
        throw std::invalid_argument("sensor normals need (cycles, 5, max(n, m))");
      s.normals = s.keep[3].data();
    }
    py::array_t<double> tl = t[7].cast<py::array_t<double>>(), ml = t[8].cast<py::array_t<double>>();
    if (tl.ndim() != 2 || tl.shape(0) < rows_needed || tl.shape(1) != m || !(tl.flags() & py::array::c_style) ||
        ml.ndim() != 3 || ml.shape(0) < rows_needed || ml.shape(1) != 5 || ml.shape(2) != w || !(ml.flags() & py::array::c_style))
      throw std::invalid_argument("sensor logs too short");
    s.tau_log = tl.mutable_data();
    s.meas = ml.mutable_data();
    s.keep[4] = tl;
    s.keep[5] = ml;
    return s;
  }

  // the reading at `row`, the done-th cycle of this call (x is the true state there)
  // the springs' torque on each motor at x into tau_m (n with one motor per joint: tau; m: motor_t)
  const double *motor_torque_at(const Vec &s) {
    if (r->many) {
      r->elastic(s.data() + 2 * n, s.data(), tau.data(), motor_t.data(), k.data());
      return motor_t.data();
    }
    for (int j = 0; j < n; ++j) phi[j] = s[2 * n + j] - s[j];
    r->spring_eval(phi.data(), tau.data(), k.data());
    return tau.data();
  }

  void read(Reading &s, py::ssize_t row, int done, const py::array_t<double> &X) {
    const int w = m;  // each signal's row holds max(n, m) = m entries, its first widths[k] used
    const double *now = motor_torque_at(x);
    std::copy(now, now + m, s.tau_log + row * m);
    const py::ssize_t src = std::max<py::ssize_t>(row - s.delay, 0);
    const double *xs_ = X.data(src, 0), *ts = s.tau_log + src * m;
    const double *nrm = s.normals ? s.normals + static_cast<std::ptrdiff_t>(done) * 5 * w : nullptr;
    double *mm = s.meas + row * 5 * w;
    const double *prev = row > 0 ? mm - 5 * w : nullptr;
    auto put = [&](int sig, const double *truth, int size) {
      for (int j = 0; j < size; ++j) {
        const int i = sig * w + j;
        double v = truth[j] + s.bias[i];
        if (nrm) v = v + s.sd[i] * nrm[i];
        if (s.step[i] > 0.0) v = std::nearbyint(v / s.step[i]) * s.step[i];  // half to even, as NumPy
        mm[i] = v;
      }
    };
    put(0, xs_, n);          // q
    put(2, xs_ + 2 * n, m);  // theta
    put(4, ts, m);           // tau
    if (s.difference) {
      for (int pos : {0, 2}) {
        const int size = pos == 0 ? n : m;
        for (int j = 0; j < size; ++j) {
          const int ip = pos * w + j, iv = (pos + 1) * w + j;
          if (!prev) mm[iv] = 0.0;
          else mm[iv] = s.alpha * prev[iv] + (1.0 - s.alpha) * ((mm[ip] - prev[ip]) / s.period);
        }
      }
    } else {
      put(1, xs_ + n, n);
      put(3, xs_ + 2 * n + m, m);
    }
  }

  // run_loop's contact log (Recorder's chunk rows): per row and object, the force on the arm [N], its point [m] and the
  // deepest penetration [m], the contact energy [J], and whether the row is filled (the rows of cycles it stepped)
  struct ContactLog {
    double *force = nullptr, *point = nullptr, *depth = nullptr, *energy = nullptr;
    bool *filled = nullptr;
    std::size_t k = 0;
    py::object keep;

    void put(py::ssize_t row, const Totals &t) {
      std::copy(t.force.begin(), t.force.end(), force + row * 3 * k);
      std::copy(t.point.begin(), t.point.end(), point + row * 3 * k);
      std::copy(t.depth.begin(), t.depth.end(), depth + row * k);
      energy[row] = t.energy;
      filled[row] = true;
    }
  };

  ContactLog contact_log_of(const py::object &log, py::ssize_t rows) {
    ContactLog c;
    if (log.is_none() || !r->touches) return c;
    const py::tuple t = log.cast<py::tuple>();
    if (t.size() != 5) throw std::invalid_argument("contact_log needs (force, point, depth, energy, filled)");
    c.k = static_cast<std::size_t>(vsa::object_count(*r->contacts));
    const auto k = static_cast<py::ssize_t>(c.k);
    auto f = t[0].cast<py::array_t<double>>(), p = t[1].cast<py::array_t<double>>(), d = t[2].cast<py::array_t<double>>(),
         e = t[3].cast<py::array_t<double>>();
    auto filled = t[4].cast<py::array_t<bool>>();
    auto same = [&](const py::handle &a, int i) { return a.ptr() == py::handle(t[i]).ptr(); };
    if (!same(f, 0) || !same(p, 1) || !same(d, 2) || !same(e, 3) || !same(filled, 4))  // a cast that copied would lose the rows
      throw std::invalid_argument("contact log arrays must be C-ordered float64 (and bool for filled)");
    auto rows_of = [&](const py::array &a, py::ssize_t width) {
      return (a.flags() & py::array::c_style) && a.shape(0) >= rows && a.size() == a.shape(0) * width;
    };
    if (!rows_of(f, 3 * k) || !rows_of(p, 3 * k) || !rows_of(d, k) || !rows_of(e, 1) || !rows_of(filled, 1) || e.ndim() != 1 ||
        filled.ndim() != 1)
      throw std::invalid_argument("contact log arrays need " + std::to_string(rows) + " rows of " + std::to_string(k) + " objects");
    c.force = f.mutable_data();
    c.point = p.mutable_data();
    c.depth = d.mutable_data();
    c.energy = e.mutable_data();
    c.filled = filled.mutable_data();
    c.keep = t;
    return c;
  }

  py::tuple run_loop(Law &law, const Array &x0, int cycles, double period, double t0, py::object tau_ext, py::object ratio_,
                     bool adaptive_, double h, int substeps, double atol, double rtol, int budget, const Array &limit_,
                     py::array_t<bool> over_, py::array_t<double> X, py::array_t<double> U, py::array_t<double> TM,
                     py::array_t<double> QB, py::ssize_t row0, py::object sensors, py::object contact_log) {
    // the controller's robot is its model (nominal), this one the plant (true): the same joints
    if (law.n != n || law.m != m) throw std::invalid_argument("the controller and the plant must have the same joints and motors");
    if (law.rows() != 1 && law.rows() < cycles)
      throw std::invalid_argument("the controller's reference needs one row per cycle of the stretch");
    const double *limit = in(limit_, n, "limit");
    const bool *over = over_.data();
    Array ratio_arr, ext_arr;
    const double *ratio = optional_in(ratio_, ratio_arr, m, "ratio");
    ext = optional_in(tau_ext, ext_arr, n, "tau_ext");
    for (auto *a : {&X, &U, &TM, &QB})
      if (a->ndim() != 2 || !(a->flags() & py::array::c_style) || a->shape(0) < row0 + cycles)
        throw std::invalid_argument("log arrays too short");
    Reading reading = reading_of(sensors, cycles, row0 + cycles);
    ContactLog contact = contact_log_of(contact_log, row0 + cycles);
    if (reading.tau_log) reading.period = period;
    x = Eigen::Map<const Vec>(in(x0, nx, "x"), nx);
    Vec u(m), tmv(m), tm_b(m), x_prev(nx), pos(n);
    const int w = m;  // the readings' row width, max(n, m)
    tm = tm_b.data();
    int accepted = 0, rejected = 0, status = DONE, done = 0;
    capture = contact.filled != nullptr;
    struct Off {
      bool &flag;
      ~Off() { flag = false; }
    } capture_off{capture};  // however the loop ends
    {
    // the loop touches no Python object (the arrays' data only): other threads run meanwhile,
    // such as a Dask worker's event loop, or a user's own threads
    py::gil_scoped_release unlocked;
    for (; done < cycles; ++done) {
      const py::ssize_t row = row0 + done;
      std::copy(x.data(), x.data() + nx, X.mutable_data(row, 0));
      Measured ms;
      ms.t = t0 + done * period;
      ms.q = x.data();
      ms.dq = x.data() + n;
      ms.th = x.data() + 2 * n;
      ms.dth = x.data() + 2 * n + m;
      const double *tau_read = nullptr;
      if (reading.tau_log) {  // the controller reads the sensors, not the plant
        read(reading, row, done, X);
        const double *meas = reading.meas + row * 5 * w;
        ms.q = meas;
        ms.dq = meas + w;
        ms.th = meas + 2 * w;
        ms.dth = meas + 3 * w;
        tau_read = meas + 4 * w;
      }
      if (!law.command(ms, done, u.data())) {
        status = LAW_FAILED;
        break;
      }
      if (ratio) {  // (56): tau_m = B B_theta^-1 u + (I - B B_theta^-1) tau, tau as read
        if (!tau_read) tau_read = motor_torque_at(x);
        for (int j = 0; j < m; ++j) tmv[j] = ratio[j] * u[j] + (1.0 - ratio[j]) * tau_read[j];
      } else {
        tmv = u;
      }
      tmv = tmv.cwiseMax(-r->tau_max).cwiseMin(r->tau_max);  // the drive saturates
      if (r->speed_limited) r->drive_line(x.data() + 2 * n + m, tmv);  // on its torque-speed line, at the cycle's start
      std::copy(u.data(), u.data() + m, U.mutable_data(row, 0));
      std::copy(tmv.data(), tmv.data() + m, TM.mutable_data(row, 0));
      if (const double *qb = law.qbar()) std::copy(qb, qb + n, QB.mutable_data(row, 0));
      tm_b = tmv.cwiseProduct(r->inv_b);
      x_prev = x;
      if (r->holds) stick(period, tmv);
      const double h_prev = h;
      int acc = 0, rej = 0;
      double left = 0.0;
      if (adaptive_) h = adaptive_core(period, h, atol, rtol, acc, rej, budget, left);
      else fixed_core(h, substeps);
      bool stop = !std::isfinite(x.squaredNorm());
      if (stop) status = NON_FINITE;
      if (!stop && left > 0.0) {
        stop = true;
        status = STEP_BUDGET;
      }
      if (r->many) r->positions(x.data() + 2 * n, pos.data());  // the position coordinate's deflection
      for (int j = 0; j < n && !stop; ++j) {
        if ((std::abs((r->many ? pos[j] : x[2 * n + j]) - x[j]) > limit[j]) != over[j]) {
          stop = true;
          status = DEFLECTION_LIMIT;
        }
      }
      if (stop) {  // undo: the caller redoes this cycle's step and reports what happened
        x = x_prev;
        h = h_prev;
        cached = false;
        ++done;
        break;
      }
      accepted += adaptive_ ? acc : substeps;
      rejected += rej;
      if (capture) contact.put(row, start);
    }
    }
    return py::make_tuple(done, x_out(), h, accepted, rejected, status);
  }
};

PYBIND11_MODULE(_kernel, m) {
  m.doc() = "vsa_pin's compiled inner loops (q-bar Newton solve, every controller's closed loop, RK4 plant steps)";
  m.attr("PINOCCHIO_VERSION") = vsa::pinocchio_version();
  m.attr("COAL_VERSION") = vsa::coal_version();
  py::dict status;
  status["DONE"] = static_cast<int>(DONE);
  status["NON_FINITE"] = static_cast<int>(NON_FINITE);
  status["DEFLECTION_LIMIT"] = static_cast<int>(DEFLECTION_LIMIT);
  status["LAW_FAILED"] = static_cast<int>(LAW_FAILED);
  status["STEP_BUDGET"] = static_cast<int>(STEP_BUDGET);
  m.attr("LOOP_STATUS") = status;
  py::class_<Robot, std::shared_ptr<Robot>>(m, "Robot")
      .def(py::init<>())
      .def("add_joint", &Robot::add_joint, py::arg("kind"), py::arg("axis"), py::arg("parent"),
           py::arg("placement"), py::arg("mass"), py::arg("lever"), py::arg("inertia"), py::arg("armature"),
           py::arg("name"))
      .def("set_gravity", &Robot::set_gravity)
      .def("set_motors", &Robot::set_motors)
      .def("set_limits", &Robot::set_limits)
      .def("set_speed_limits", &Robot::set_speed_limits)
      .def("set_holding", &Robot::set_holding)
      .def("set_end_stops", &Robot::set_end_stops)
      .def("set_layout", &Robot::set_layout, py::arg("kinds"), py::arg("k"), py::arg("a"), py::arg("tension"))
      .def("set_motor_stops", &Robot::set_motor_stops)
      .def("elastic", &Robot::elastic_py)
      .def("set_spring", &Robot::set_spring)
      .def("springs", &Robot::springs_py)
      .def("gravity", &Robot::gravity_py)
      .def("aba", &Robot::aba_py)
      .def("curvature", &Robot::curvature_py)
      .def("link_jerk", &Robot::link_jerk_py, py::arg("q"), py::arg("dq"), py::arg("tau"), py::arg("tau_dot"))
      .def("link_energies", &Robot::link_energies)
      .def("gravity_derivative", &Robot::gravity_derivative_py)
      .def("kinematics", &Robot::kinematics_py, py::arg("q"), py::arg("dq"))
      .def("aba_with_wrenches", &Robot::aba_with_wrenches_py, py::arg("q"), py::arg("dq"), py::arg("tau"), py::arg("wrenches"))
      .def("frame_jacobian", &Robot::frame_jacobian_py, py::arg("frame"), py::arg("q"))
      .def("set_contacts", &Robot::set_contacts)
      .def("contact_rows", &Robot::contact_rows)
      .def("add_frame", &Robot::add_frame, py::arg("name"), py::arg("joint"), py::arg("placement"))
      .def_property_readonly("nq", [](const Robot &r) { return r.n; })
      .def_property_readonly("nm", [](const Robot &r) { return r.m; });
  py::class_<QbarSolver>(m, "QbarSolver")
      .def(py::init<std::shared_ptr<Robot>>())
      .def("solve", &QbarSolver::solve)
      .def("link_side", &QbarSolver::link_side)
      .def("link_side_many", &QbarSolver::link_side_many)
      .def("forget", &QbarSolver::forget)
      .def_property_readonly("q", [](const QbarSolver &s) { return copy_of(s.q); })
      .def_property_readonly("gravity", [](const QbarSolver &s) { return copy_of(s.g); })
      .def_property_readonly("theta", [](const QbarSolver &s) { return copy_of(s.theta); })
      .def_property_readonly("stiffness", [](const QbarSolver &s) { return copy_of(s.k); })
      .def_property_readonly("factor", &QbarSolver::factor_py)
      .def_readonly("iterations", &QbarSolver::iterations)
      .def_readonly("residual", &QbarSolver::residual)
      .def_readonly("threshold", &QbarSolver::threshold)
      .def_readonly("converged", &QbarSolver::converged)
      .def_readonly("scale", &QbarSolver::scale)
      .def_readonly("solved", &QbarSolver::solved)
      .def_readonly("has_factor", &QbarSolver::have_factor)
      .def_property_readonly("coupling", &QbarSolver::coupling_py);
  py::class_<Integrator>(m, "Integrator")
      .def(py::init<std::shared_ptr<Robot>>())
      .def("rhs", &Integrator::rhs_py)
      .def("fixed", &Integrator::fixed)
      .def("adaptive", &Integrator::adaptive)
      .def("forget", &Integrator::forget)
      .def("hold", &Integrator::hold_py)
      .def("held", &Integrator::held_py)
      .def("run_loop", &Integrator::run_loop, py::arg("law"), py::arg("x0"), py::arg("cycles"), py::arg("period"),
           py::arg("t0"), py::arg("tau_ext"), py::arg("ratio"), py::arg("adaptive"), py::arg("h"), py::arg("substeps"),
           py::arg("atol"), py::arg("rtol"), py::arg("budget"), py::arg("limit"), py::arg("over"), py::arg("x_log"),
           py::arg("u_log"), py::arg("tau_m_log"), py::arg("qbar_log"), py::arg("row"), py::arg("sensors") = py::none(),
           py::arg("contact_log") = py::none());
  py::class_<Law, std::shared_ptr<Law>>(m, "Law").def_property_readonly("rows", &Law::rows);
  py::class_<LinkSideLaw, Law, std::shared_ptr<LinkSideLaw>>(m, "LinkSideLaw")
      .def(py::init<QbarSolver &, const Array &, const Array &, const Array &, double, double, int, const py::object &,
                    const py::object &>(),
           py::arg("solver"), py::arg("q_des"), py::arg("kp"), py::arg("kd"), py::arg("tol"), py::arg("rtol"), py::arg("max_iter"),
           py::arg("s_des") = py::none(), py::arg("ks") = py::none(), py::keep_alive<1, 2>());
  py::class_<MotorPDLaw, Law, std::shared_ptr<MotorPDLaw>>(m, "MotorPDLaw")
      .def(py::init<int, const Array &, const Array &, const Array &, const Array &, int>(), py::arg("n"), py::arg("g_des"),
           py::arg("theta_des"), py::arg("kp"), py::arg("kd"), py::arg("m") = -1);
  py::class_<LinkPDLaw, Law, std::shared_ptr<LinkPDLaw>>(m, "LinkPDLaw")
      .def(py::init<std::shared_ptr<Robot>, const Array &, const Array &, const Array &>(), py::arg("robot"), py::arg("q_des"),
           py::arg("kp"), py::arg("kd"));
  py::class_<CartesianLaw, Law, std::shared_ptr<CartesianLaw>>(m, "CartesianLaw")
      .def(py::init<QbarSolver &, CartesianTask &, const Array &, double, double, int>(), py::arg("solver"), py::arg("task"),
           py::arg("kd"), py::arg("tol"), py::arg("rtol"), py::arg("max_iter"), py::keep_alive<1, 2>(), py::keep_alive<1, 3>());
  py::class_<LinkDampingLaw, Law, std::shared_ptr<LinkDampingLaw>>(m, "LinkDampingLaw")
      .def(py::init<std::shared_ptr<Law>, LinkDamping &>(), py::arg("inner"), py::arg("core"), py::keep_alive<1, 3>());
  py::class_<PythonLaw, Law, std::shared_ptr<PythonLaw>>(m, "PythonLaw")
      .def(py::init<int, py::object, int>(), py::arg("n"), py::arg("command"), py::arg("m") = -1);
  py::class_<CartesianTask>(m, "CartesianTask")
      .def(py::init(&CartesianTask::from_py), py::arg("robot"), py::arg("frame"), py::arg("x_des"), py::arg("k_e"),
           py::arg("posture"), py::arg("q_n"))
      .def("set", &CartesianTask::set_py, py::arg("x_des"), py::arg("k_e"), py::arg("posture"), py::arg("q_n"))
      .def("gradient", &CartesianTask::gradient_py)
      .def("potential", &CartesianTask::potential_py)
      .def("error", &CartesianTask::error_py)
      .def("pose", &CartesianTask::pose_py)
      .def("jacobian", &CartesianTask::jacobian_py)
      .def_readonly("frame", &CartesianTask::frame);
  py::class_<LinkDamping>(m, "LinkDamping")
      .def(py::init(&LinkDamping::from_py), py::arg("robot"), py::arg("damping"), py::arg("inv_b_eta"))
      .def("virtual_motor", &LinkDamping::virtual_motor_py)
      .def("motor_torque", &LinkDamping::motor_torque_py);
}
