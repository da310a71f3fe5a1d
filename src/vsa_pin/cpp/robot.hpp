// vsa_pin._kernel: the robot, its links (the kernel's tree, rigid_body.hpp), springs, motors, limits and contacts.
#pragma once
#include "common.hpp"
#include "springs.hpp"

// The robot: links (the kernel's tree), springs at the current sigma, motor inertia and damping.
class Robot {
 public:
  vsa::ModelPtr model = vsa::new_model();
  int nq = 0;                     // Pinocchio configuration size
  int n = 0;                      // elastic joints (Pinocchio's nv)
  std::vector<int> idx_q;         // per joint, its first index in Pinocchio's configuration
  std::vector<char> continuous;   // per joint: a (cos, sin) pair in Pinocchio
  bool any_continuous = false;
  std::vector<Spring> springs;
  // the motors (model/actuators.py): m >= n, each joint's motors consecutive; m == n for ordinary joints only
  int m = 0;                      // motors
  bool many = false;              // m > n: stiffness motors or motor pairs (the general VIA model)
  std::vector<int> first;         // per joint, its first motor (the one an ordinary spring reads)
  std::vector<int> ordinary;      // the joints with one motor
  std::vector<Strands> via;       // the joints with two motors (a stiffness motor or a pair), in joint order
  Vec inv_b, d_q, d_th;           // 1/B (0 for motors that are not driven) (m), D_q (n), D_theta (m)
  Vec tau_max, friction;          // |tau_m| limit [N m] (inf: none), motor Coulomb friction [N m] (m)
  Vec v_max;                      // the torque-speed line's zero-torque speed [rad/s] (inf: none) (m)
  bool speed_limited = false;     // some motor has a finite v_max
  Vec hold;                       // static friction, holding_torque [N m] (0: none) (m)
  bool holds = false;             // some motor has static friction: stick-slip at each step
  bool rubs = false;              // some motor has friction
  Vec m_lower, m_upper, m_stop_k, m_stop_d;  // the motors' ranges and their compliant stops (k = 0: none) (m)
  bool ranges = false;
  Vec lower, upper, stop_k, stop_d;  // position limits and the end stops' stiffness and damping (0: none)
  bool stops = false;
  vsa::ContactSetPtr contacts;    // the arm's collision shapes against the environment (contact.py), or none
  bool touches = false;           // some object and some link shape: contact forces enter the dynamics
  unsigned long version = 0;      // changes whenever the dynamics change (springs, motors, limits, gravity, contacts)

  static vsa::Points points_of(const py::handle &obj) {
    Array a = obj.cast<Array>();
    if (a.size() == 0) return vsa::Points(0, 3);
    if (a.ndim() != 2 || a.shape(1) != 3) throw std::invalid_argument("points need 3 columns");
    return Eigen::Map<const vsa::Points>(a.data(), a.shape(0), 3);
  }

  static std::vector<double> values_of(const py::handle &obj) {
    Array a = obj.cast<Array>();
    return std::vector<double>(a.data(), a.data() + a.size());
  }

  static Eigen::Matrix4d pose_of(const py::handle &obj) {
    Array a = obj.cast<Array>();
    if (a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4) throw std::invalid_argument("a pose must be a 4x4 matrix");
    return Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(a.data());
  }

  static Eigen::Vector3d vec3_of(const py::handle &obj) {
    Array a = obj.cast<Array>();
    return Eigen::Map<const Eigen::Vector3d>(in(a, 3, "a 3-vector"));
  }

  // links: (joint, placement 4x4, kind, params, points, center, radius) per shape; objects: (kind, params,
  // points, pose 4x4, center, radius, k, d, mu, Hunt-Crossley exponent or 0) per object, all in the base frame (contact.ContactModel.kernel_setting)
  void set_contacts(const py::list &links, const py::list &objects) {
    ++version;
    auto set = vsa::new_contact_set(SLIP_VELOCITY);
    for (const auto &item : links) {
      const py::tuple t = item.cast<py::tuple>();
      const int joint = t[0].cast<int>();
      if (joint < 0 || joint > n) throw std::out_of_range("no joint " + std::to_string(joint));
      vsa::add_link_shape(*set, joint, pose_of(t[1]), t[2].cast<int>(), values_of(t[3]), points_of(t[4]),
                          vec3_of(t[5]), t[6].cast<double>());
    }
    for (const auto &item : objects) {
      const py::tuple t = item.cast<py::tuple>();
      vsa::add_object(*set, t[0].cast<int>(), values_of(t[1]), points_of(t[2]), pose_of(t[3]), vec3_of(t[4]),
                      t[5].cast<double>(), t[6].cast<double>(), t[7].cast<double>(), t[8].cast<double>(), t[9].cast<double>());
    }
    touches = vsa::object_count(*set) > 0 && vsa::link_shape_count(*set) > 0;
    contacts = touches ? std::move(set) : nullptr;
  }

  // per row of X = (q, dq, theta, dtheta) and per object, base frame: total force on the arm, force-weighted
  // point (NaN: none), deepest penetration; and the contact energy (Backend.contact_rows)
  py::tuple contact_rows(const Array &X) const {
    const int nx = 2 * n + 2 * m;
    if (X.ndim() != 2 || X.shape(1) != nx) throw std::invalid_argument("x needs rows of " + std::to_string(nx) + " values");
    const auto m = X.shape(0);
    const py::ssize_t k = contacts ? vsa::object_count(*contacts) : 0;
    py::array_t<double> F({m, k, py::ssize_t(3)}), P({m, k, py::ssize_t(3)}), D({m, k});
    Array E(m);
    std::fill(F.mutable_data(), F.mutable_data() + F.size(), 0.0);
    std::fill(P.mutable_data(), P.mutable_data() + P.size(), NAN);
    std::fill(D.mutable_data(), D.mutable_data() + D.size(), 0.0);
    std::fill(E.mutable_data(), E.mutable_data() + E.size(), 0.0);
    if (!contacts) return py::make_tuple(F, P, D, E);
    auto data = vsa::new_data(*model);
    Vec qc(nq), v(n);
    std::vector<vsa::JointMotion> motion;
    vsa::ContactScratch scratch;
    for (py::ssize_t i = 0; i < m; ++i) {
      const double *row = X.data() + i * nx;
      configuration(row, qc);
      v = Eigen::Map<const Vec>(row + n, n);
      vsa::kinematics(*model, *data, qc, v, motion);
      vsa::ObjectTotals totals;
      totals.force = F.mutable_data() + i * k * 3;
      totals.point = P.mutable_data() + i * k * 3;
      totals.depth = D.mutable_data() + i * k;
      vsa::contact_wrenches(*contacts, motion, true, nullptr, &totals, scratch);
      E.mutable_data()[i] = totals.energy;
    }
    return py::make_tuple(F, P, D, E);
  }

  void add_joint(int kind, const Array &axis, int parent, const Array &placement, double mass,
                 const Array &lever, const Array &inertia, double armature, const std::string &name) {
    const double *ax = in(axis, 3, "axis");
    if (placement.ndim() != 2 || placement.shape(0) != 4 || placement.shape(1) != 4)
      throw std::invalid_argument("placement must be a 4x4 homogeneous matrix");
    if (inertia.ndim() != 2 || inertia.shape(0) != 3 || inertia.shape(1) != 3)
      throw std::invalid_argument("inertia must be a 3x3 matrix");
    Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>> H(placement.data());
    const double *c = in(lever, 3, "lever");
    Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> I(inertia.data());
    const int iq = vsa::add_joint(*model, kind, Eigen::Vector3d(ax[0], ax[1], ax[2]), parent, Eigen::Matrix4d(H), mass,
                                  Eigen::Vector3d(c[0], c[1], c[2]), Eigen::Matrix3d(I), armature, name);
    idx_q.push_back(iq);
    continuous.push_back(kind == 1);
    any_continuous = any_continuous || kind == 1;
    ++n;
    nq = vsa::config_size(*model);
    springs.resize(n);
    set_motor_count(n);
    first.push_back(n - 1);
    ordinary.push_back(n - 1);
    d_q = Vec::Zero(n);
    lower = Vec::Constant(n, -INFINITY);
    upper = Vec::Constant(n, INFINITY);
    stop_k = Vec::Zero(n);
    stop_d = Vec::Zero(n);
  }

  // an operational frame fixed to joint `joint` (Pinocchio's numbering: 0 the base, joint j of these arrays is
  // j + 1) at `placement` (4x4, in that joint's frame); its index, the same for the same name again (model.cpp)
  int add_frame(const std::string &name, int joint, const py::handle &placement) {
    return vsa::add_frame(*model, name, joint, pose_of(placement));
  }

  void set_gravity(const Array &g) {
    ++version;
    const double *v = in(g, 3, "gravity");
    vsa::set_gravity(*model, Eigen::Vector3d(v[0], v[1], v[2]));
  }

  // m motors' vectors at their defaults (no motor, no limit, no range)
  void set_motor_count(int m_) {
    m = m_;
    many = m > n;
    inv_b = Vec::Zero(m);
    d_th = Vec::Zero(m);
    tau_max = Vec::Constant(m, INFINITY);
    v_max = Vec::Constant(m, INFINITY);
    speed_limited = false;
    hold = Vec::Zero(m);
    holds = false;
    friction = Vec::Zero(m);
    rubs = false;
    m_lower = Vec::Constant(m, -INFINITY);
    m_upper = Vec::Constant(m, INFINITY);
    m_stop_k = Vec::Zero(m);
    m_stop_d = Vec::Zero(m);
    ranges = false;
  }

  // the motor layout (ActuatorLayout, ElasticModel), after the joints: per joint its kind (0 ordinary, 1 stiffness
  // motor, 2 pair) and, for a joint with two motors, its springs' k [N m] (the exponential torque scale, or the
  // tension stiffness [N m/rad^2]), rate a [1/rad] and whether they are tension-only; resets the motors' values
  void set_layout(const py::handle &kinds_, const Array &k_, const Array &a_, const py::handle &tension_) {
    ++version;
    const std::vector<double> kinds = values_of(kinds_), tension = values_of(tension_);
    if (static_cast<int>(kinds.size()) != n) throw std::invalid_argument("the layout needs one kind per joint");
    first.clear();
    ordinary.clear();
    via.clear();
    int motors = 0, r = 0;
    const auto count = static_cast<py::ssize_t>(std::count_if(kinds.begin(), kinds.end(), [](double v) { return v != 0.0; }));
    const double *kk = in(k_, count, "k"), *aa = in(a_, count, "a");
    if (static_cast<py::ssize_t>(tension.size()) != count) throw std::invalid_argument("tension needs one flag per two-motor joint");
    for (int j = 0; j < n; ++j) {
      first.push_back(motors);
      const int kind = static_cast<int>(kinds[j]);
      if (kind == 0) {
        ordinary.push_back(j);
        motors += 1;
        continue;
      }
      if (kind != 1 && kind != 2) throw std::invalid_argument("unknown motor kind " + std::to_string(kind));
      Strands s;
      s.joint = j;
      s.i1 = motors;
      s.k = kk[r];
      s.a = aa[r];
      s.tension = tension[r] != 0.0;
      s.pair = kind == 2;
      if (s.pair) {  // c_a = (1, 0), c_b = (0, 1)
        s.ca0 = 1.0, s.ca1 = 0.0, s.cb0 = 0.0, s.cb1 = 1.0;
      } else {       // c_a = (1, 1), c_b = (1, -1)
        s.ca0 = 1.0, s.ca1 = 1.0, s.cb0 = 1.0, s.cb1 = -1.0;
      }
      via.push_back(s);
      ++r;
      motors += 2;
    }
    set_motor_count(motors);
  }

  void set_motors(const Array &inv_b_, const Array &d_q_, const Array &d_th_) {
    ++version;
    inv_b = Eigen::Map<const Vec>(in(inv_b_, m, "inv_b"), m);
    d_q = Eigen::Map<const Vec>(in(d_q_, n, "link_damping"), n);
    d_th = Eigen::Map<const Vec>(in(d_th_, m, "motor_damping"), m);
  }

  void set_limits(const Array &tau_max_, const Array &friction_) {
    ++version;
    tau_max = Eigen::Map<const Vec>(in(tau_max_, m, "max_motor_torque"), m);
    friction = Eigen::Map<const Vec>(in(friction_, m, "motor_friction"), m);
    rubs = (friction.array() != 0.0).any();
  }

  // the motors' ranges [lo, hi] [rad] and their compliant stops k [N m/rad], d [N m s/rad] (model/stops.py)
  void set_motor_stops(const Array &lower_, const Array &upper_, const Array &k_, const Array &d_) {
    ++version;
    m_lower = Eigen::Map<const Vec>(in(lower_, m, "motor_lower"), m);
    m_upper = Eigen::Map<const Vec>(in(upper_, m, "motor_upper"), m);
    m_stop_k = Eigen::Map<const Vec>(in(k_, m, "motor_stop_stiffness"), m);
    m_stop_d = Eigen::Map<const Vec>(in(d_, m, "motor_stop_damping"), m);
    ranges = (m_stop_k.array() > 0.0).any();
  }

  // the range stop's torque on motor i at theta, dtheta (ActuatorLayout.stop_torque)
  inline double range_stop(int i, double th, double dth) const {
    const double k = m_stop_k[i];
    if (!(k > 0.0)) return 0.0;
    if (th > m_upper[i]) return -std::max(0.0, k * (th - m_upper[i]) + m_stop_d[i] * dth);
    if (th < m_lower[i]) return std::max(0.0, k * (m_lower[i] - th) - m_stop_d[i] * dth);
    return 0.0;
  }

  // the position coordinate of joint j at motor positions th [rad]: theta, the position motor, or the pair's mean
  inline double position(int j, const double *th) const {
    const int f = first[j];
    if (!many) return th[f];
    for (const Strands &s : via)
      if (s.joint == j && s.pair) return 0.5 * th[f] + 0.5 * th[f + 1];
    return th[f];
  }

  // the position coordinates of every joint into p (n)
  inline void positions(const double *th, double *p) const {
    if (!many) {
      std::copy(th, th + n, p);
      return;
    }
    for (int j : ordinary) p[j] = th[first[j]];
    for (const Strands &s : via) p[s.joint] = s.pair ? 0.5 * th[s.i1] + 0.5 * th[s.i1 + 1] : th[s.i1];
  }

  // the elastic model (ElasticModel.evaluate, joint_stiffness, coupling): at motor positions th (m) and links q (n),
  // link = -dU/dq (n), motor = dU/dtheta (m), kq = d2U/dq2 (n); c1, c2 (n, or null) the coupling d2U/dq dtheta of
  // each joint on its first and (two-motor joints) second motor
  inline void elastic(const double *th, const double *q, double *link, double *motor, double *kq, double *c1 = nullptr,
                      double *c2 = nullptr) const {
    for (int j : ordinary) {
      const int f = first[j];
      double tau, k;
      springs[j].eval(th[f] - q[j], tau, k);
      link[j] = tau;
      motor[f] = tau;
      kq[j] = k;
      if (c1) c1[j] = -k;
      if (c2) c2[j] = 0.0;
    }
    for (const Strands &s : via) {
      const int j = s.joint, f = s.i1;
      const double t1 = th[f], t2 = th[f + 1];
      const double pa = s.ca0 * t1 + s.ca1 * t2 - q[j], pb = s.cb0 * t1 + s.cb1 * t2 - q[j];
      double ta, ka, tb, kb, ua, ub;
      s.strand(pa, 1.0, ta, ka, ua);
      s.strand(pb, -1.0, tb, kb, ub);
      link[j] = ta + tb;
      motor[f] = ta * s.ca0 + tb * s.cb0;
      motor[f + 1] = ta * s.ca1 + tb * s.cb1;
      kq[j] = ka + kb;
      if (c1) c1[j] = -(ka * s.ca0 + kb * s.cb0);
      if (c2) c2[j] = -(ka * s.ca1 + kb * s.cb1);
    }
  }

  // U(theta, q) [J] of the two-motor joints (the ordinary springs' potential is not in the kernel)
  inline double via_potential(const double *th, const double *q) const {
    double u = 0.0;
    for (const Strands &s : via) {
      const int j = s.joint, f = s.i1;
      double ta, ka, tb, kb, ua, ub;
      s.strand(s.ca0 * th[f] + s.ca1 * th[f + 1] - q[j], 1.0, ta, ka, ua);
      s.strand(s.cb0 * th[f] + s.cb1 * th[f + 1] - q[j], -1.0, tb, kb, ub);
      u += ua + ub;
    }
    return u;
  }

  // the stiffness coordinates s (m - n): the stiffness motor's position, or the pair's half difference
  inline double stiffness_coordinate(const Strands &s, const double *th) const {
    return s.pair ? 0.5 * th[s.i1] - 0.5 * th[s.i1 + 1] : th[s.i1 + 1];
  }

  // each motor's static friction [N m] (Plant.stuck_motors: a motor at rest stays while the torque on it is at most this)
  void set_holding(const Array &hold_) {
    ++version;
    hold = Eigen::Map<const Vec>(in(hold_, m, "holding_torque"), m).cwiseMax(0.0);
    for (int i = 0; i < m; ++i)
      if (inv_b[i] == 0.0) hold[i] = 0.0;  // no motor there
    holds = (hold.array() > 0.0).any();
  }

  void set_speed_limits(const Array &v_max_) {
    ++version;
    v_max = Eigen::Map<const Vec>(in(v_max_, m, "max_motor_speed"), m);
    speed_limited = v_max.array().isFinite().any();
  }

  // the drives' torque-speed line (dynamics/plant.py, drive_bounds): driving, |tau| <= tau_max (1 - |dth| / v_max),
  // nothing past v_max; braking, |tau| <= tau_max. tm already within +-tau_max; dth the motor speeds [rad/s]
  inline void drive_line(const double *dth, Vec &tm) const {
    for (int j = 0; j < tm.size(); ++j) {
      const double ratio = dth[j] / v_max[j];
      const double lo = -tau_max[j] * std::min(std::max(1.0 + ratio, 0.0), 1.0);
      const double hi = tau_max[j] * std::min(std::max(1.0 - ratio, 0.0), 1.0);
      tm[j] = std::min(std::max(tm[j], lo), hi);
    }
  }

  void set_end_stops(const Array &lower_, const Array &upper_, const Array &k_, const Array &d_) {
    ++version;
    lower = Eigen::Map<const Vec>(in(lower_, n, "lower"), n);
    upper = Eigen::Map<const Vec>(in(upper_, n, "upper"), n);
    stop_k = Eigen::Map<const Vec>(in(k_, n, "end_stop_stiffness"), n);
    stop_d = Eigen::Map<const Vec>(in(d_, n, "end_stop_damping"), n);
    stops = (stop_k.array() != 0.0).any();
  }

  // the end stops' torque on link j at q, dq (robot.end_stop_torque)
  inline double end_stop(int j, double q, double dq) const {
    if (stop_k[j] == 0.0) return 0.0;
    if (q > upper[j]) return -std::max(0.0, stop_k[j] * (q - upper[j]) + stop_d[j] * dq);
    if (q < lower[j]) return std::max(0.0, stop_k[j] * (lower[j] - q) - stop_d[j] * dq);
    return 0.0;
  }

  // params: linear [k]; progressive [k_min, k_max, phi_s]; antagonistic [2k cosh(a sigma), a];
  // passive []; table [w, breaks (w), coefficients (4 w, piece by piece, ascending powers)]
  void set_spring(int j, int kind, const Array &params) {
    ++version;
    if (j < 0 || j >= n) throw std::out_of_range("no joint " + std::to_string(j));
    const double *p = params.data();
    const auto m = params.size();
    Spring s;
    s.kind = kind;
    auto need = [&](py::ssize_t k) {
      if (m != k) throw std::invalid_argument("spring kind " + std::to_string(kind) + " takes " + std::to_string(k) + " parameters");
    };
    switch (kind) {
      case LINEAR: need(1); s.a = p[0]; break;
      case PROGRESSIVE: need(3); s.a = p[0]; s.b = p[1]; s.c = p[2]; break;
      case ANTAGONISTIC: need(2); s.a = p[0]; s.b = p[1]; break;
      case PASSIVE: need(0); break;
      case TABLE: {
        if (m < 1) throw std::invalid_argument("a table spring needs its width");
        const auto w = static_cast<py::ssize_t>(p[0]);
        need(1 + 5 * w);
        s.breaks.assign(p + 1, p + 1 + w);
        s.coef.assign(p + 1 + w, p + 1 + 5 * w);
        break;
      }
      default: throw std::invalid_argument("unknown spring kind " + std::to_string(kind));
    }
    springs[j] = s;
  }

  // Pinocchio configuration of joint angles q (continuous joints as cos, sin)
  inline void configuration(const double *q, Vec &qc) const {
    if (!any_continuous) {
      qc = Eigen::Map<const Vec>(q, n);
      return;
    }
    for (int j = 0; j < n; ++j) {
      if (continuous[j]) {
        qc[idx_q[j]] = std::cos(q[j]);
        qc[idx_q[j] + 1] = std::sin(q[j]);
      } else {
        qc[idx_q[j]] = q[j];
      }
    }
  }

  inline void spring_eval(const double *phi, double *tau, double *k) const {
    for (int j = 0; j < n; ++j) springs[j].eval(phi[j], tau[j], k[j]);
  }

  // spring_eval, and the curvatures kk = d^2 psi / d phi^2 [N m/rad^2]
  inline void spring_eval2(const double *phi, double *tau, double *k, double *kk) const {
    for (int j = 0; j < n; ++j) springs[j].eval2(phi[j], tau[j], k[j], kk[j]);
  }

  // --- for the tests: the rebuilt model against Pinocchio's own Python model
  py::tuple springs_py(const Array &phi) const {
    const double *p = in(phi, n, "phi");
    Array tau = out(n), k = out(n);
    spring_eval(p, tau.mutable_data(), k.mutable_data());
    return py::make_tuple(tau, k);
  }

  Array curvature_py(const Array &phi) const {
    const double *p = in(phi, n, "phi");
    Vec tau(n), k(n);
    Array kk = out(n);
    spring_eval2(p, tau.data(), k.data(), kk.mutable_data());
    return kk;
  }

  // (link, motor, K, coupling (n x m), U of the two-motor joints) at theta (m), q (n): ElasticModel's terms
  py::tuple elastic_py(const Array &theta, const Array &q) const {
    const double *th = in(theta, m, "theta"), *qq = in(q, n, "q");
    Array link = out(n), motor = out(m), kq = out(n);
    Vec c1(n), c2(n);
    elastic(th, qq, link.mutable_data(), motor.mutable_data(), kq.mutable_data(), c1.data(), c2.data());
    py::array_t<double> C({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(m)});
    std::fill(C.mutable_data(), C.mutable_data() + C.size(), 0.0);
    for (int j : ordinary) C.mutable_data()[j * m + first[j]] = c1[j];
    for (const Strands &s : via) {
      C.mutable_data()[s.joint * m + s.i1] = c1[s.joint];
      C.mutable_data()[s.joint * m + s.i1 + 1] = c2[s.joint];
    }
    return py::make_tuple(link, motor, kq, C, via_potential(th, qq));
  }

  // Pinocchio's configuration of the joint angles q (n values, checked), for the test bindings below
  Vec configuration_of(const Array &q) const {
    Vec qc(nq);
    configuration(in(q, n, "q"), qc);
    return qc;
  }

  Array gravity_py(const Array &q) const {
    auto data = vsa::new_data(*model);
    const Vec qc = configuration_of(q);
    return copy_of(vsa::gravity(*model, *data, qc));
  }

  // --- for the tests: the rigid-body algorithms (rigid_body.hpp) one by one, against Pinocchio's

  // (g [N m], dg/dq [N m/rad]) at q (vsa::gravity_and_derivative, the q-bar solver's)
  py::tuple gravity_derivative_py(const Array &q) const {
    auto data = vsa::new_data(*model);
    const Vec qc = configuration_of(q);
    Mat G(n, n);
    const Vec g = vsa::gravity_and_derivative(*model, *data, qc, G);
    py::array_t<double> out_G({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(n)});
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(out_G.mutable_data(), n, n) = G;
    return py::make_tuple(copy_of(g), out_G);
  }

  // every joint's (R, p, v, w) at (q, dq) (vsa::kinematics): njoints x 3 x 3, and njoints x 3 thrice
  py::tuple kinematics_py(const Array &q, const Array &dq) const {
    auto data = vsa::new_data(*model);
    const Vec qc = configuration_of(q);
    const Vec v = Eigen::Map<const Vec>(in(dq, n, "dq"), n);
    std::vector<vsa::JointMotion> motion;
    vsa::kinematics(*model, *data, qc, v, motion);
    const auto nj = static_cast<py::ssize_t>(motion.size());
    py::array_t<double> R({nj, py::ssize_t(3), py::ssize_t(3)}), p({nj, py::ssize_t(3)}), lin({nj, py::ssize_t(3)}),
        ang({nj, py::ssize_t(3)});
    for (py::ssize_t i = 0; i < nj; ++i) {
      const auto &M = motion[static_cast<std::size_t>(i)];
      Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(R.mutable_data() + 9 * i) = M.R;
      Eigen::Map<Eigen::Vector3d>(p.mutable_data() + 3 * i) = M.p;
      Eigen::Map<Eigen::Vector3d>(lin.mutable_data() + 3 * i) = M.v;
      Eigen::Map<Eigen::Vector3d>(ang.mutable_data() + 3 * i) = M.w;
    }
    return py::make_tuple(R, p, lin, ang);
  }

  // q'' with a wrench (force, moment about the base origin, in the base frame) on each joint: njoints x 6
  // (vsa::aba_with_wrenches after vsa::kinematics, as the plant's right-hand side in contact)
  Array aba_with_wrenches_py(const Array &q, const Array &dq, const Array &tau, const Array &wrenches) const {
    auto data = vsa::new_data(*model);
    const Vec qc = configuration_of(q);
    const Vec v = Eigen::Map<const Vec>(in(dq, n, "dq"), n), t = Eigen::Map<const Vec>(in(tau, n, "tau"), n);
    const int nj = vsa::joint_count(*model);
    if (wrenches.ndim() != 2 || wrenches.shape(0) != nj || wrenches.shape(1) != 6)
      throw std::invalid_argument("wrenches need " + std::to_string(nj) + " rows of 6 values");
    std::vector<vsa::Wrench> w(static_cast<std::size_t>(nj));
    for (int i = 0; i < nj; ++i) w[static_cast<std::size_t>(i)] = Eigen::Map<const vsa::Wrench>(wrenches.data() + 6 * i);
    std::vector<vsa::JointMotion> motion;
    vsa::kinematics(*model, *data, qc, v, motion);
    return copy_of(vsa::aba_with_wrenches(*model, *data, qc, v, t, w));
  }

  // (the 4x4 pose in the base frame, the 6 x n Jacobian in the frame's own axes) of frame `frame` at q
  py::tuple frame_jacobian_py(int frame, const Array &q) const {
    auto data = vsa::new_data(*model);
    const Vec qc = configuration_of(q);
    Mat J(6, n);
    const vsa::Placement x = vsa::frame_jacobian(*model, *data, qc, frame, J);
    py::array_t<double> out_J({py::ssize_t(6), static_cast<py::ssize_t>(n)});
    Eigen::Map<Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::RowMajor>>(out_J.mutable_data(), 6, n) = J;
    return py::make_tuple(homogeneous(x), out_J);
  }

  // link kinetic energy 1/2 dq^T M(q) dq and gravity potential V_g(q) [J] per row of Q, DQ (one forward kinematics a row)
  py::tuple link_energies(const Array &Q, const Array &DQ) const {
    if (Q.ndim() != 2 || Q.shape(1) != n || DQ.ndim() != 2 || DQ.shape(0) != Q.shape(0) || DQ.shape(1) != n)
      throw std::invalid_argument("q and dq need one row of " + std::to_string(n) + " values per sample");
    const auto m = Q.shape(0);
    auto data = vsa::new_data(*model);
    Vec qc(nq), v_i(n);
    Array T(m), V(m);
    double *t = T.mutable_data(), *v = V.mutable_data();
    for (py::ssize_t i = 0; i < m; ++i) {
      configuration(Q.data() + i * n, qc);
      v_i = Eigen::Map<const Vec>(DQ.data() + i * n, n);
      t[i] = vsa::kinetic_energy(*model, *data, qc, v_i);
      v[i] = vsa::potential_energy_after_kinetic(*model, *data);
    }
    return py::make_tuple(T, V);
  }

  Array aba_py(const Array &q, const Array &dq, const Array &tau) const {
    auto data = vsa::new_data(*model);
    const Vec qc = configuration_of(q);
    const Vec v = Eigen::Map<const Vec>(in(dq, n, "dq"), n), t = Eigen::Map<const Vec>(in(tau, n, "tau"), n);
    return copy_of(vsa::aba(*model, *data, qc, v, t));
  }

  // (q'', q''') of M q'' + C q' + g = tau, for tau' [N m/s] the rate of tau (vsa::link_jerk)
  py::tuple link_jerk_py(const Array &q, const Array &dq, const Array &tau, const Array &tau_dot) const {
    auto data = vsa::new_data(*model);
    Vec qc(nq), jerk(n);
    configuration(in(q, n, "q"), qc);
    const Vec v = Eigen::Map<const Vec>(in(dq, n, "dq"), n), t = Eigen::Map<const Vec>(in(tau, n, "tau"), n);
    const Vec t_dot = Eigen::Map<const Vec>(in(tau_dot, n, "tau_dot"), n);
    const Vec a = vsa::aba(*model, *data, qc, v, t);
    vsa::link_jerk(*model, *data, qc, v, a, t_dot, jerk);
    return py::make_tuple(copy_of(a), copy_of(jerk));
  }
};
