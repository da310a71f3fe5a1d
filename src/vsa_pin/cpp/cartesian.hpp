// vsa_pin._kernel: the Cartesian spring of CartesianImpedanceController (controllers/cartesian.py) on q.
#pragma once
#include "robot.hpp"

// The Cartesian spring's potential and gradient (controllers/cartesian.py, its module doc):
//   V_x(q) = 1/2 e^T K_e e + 1/2 (q - q_n)^T P (q - q_n)                       [J]
//   grad V_x(q) = J_e^T K_e e + P (q - q_n)                                     [N m]
// with e = log6(x_d^-1 x(q)) [m, rad] (translation first, in the desired frame), J_e = Jlog6(x_d^-1 x) J_tool(q),
// J_tool the tool frame's Jacobian in its own frame (LOCAL), and P = Z Z^T K_n Z Z^T + K_q the posture
// matrix. The tool frame is one of the robot's model (Robot::add_frame); x(q) is in the base frame, as
// the Python model's. The same steps as CartesianImpedanceController.potential and .gradient; it keeps
// its own tree data and work space, so an evaluation allocates nothing.
class CartesianTask {
 public:
  CartesianTask(std::shared_ptr<Robot> robot, int frame, const Eigen::Matrix4d &x_des, const Mat &k_e, const Mat &posture,
                const Vec &q_n)
      : r(std::move(robot)), frame(frame), data(vsa::new_data(*r->model)), n(r->n), qc(r->nq), J(Mat::Zero(6, n)),
        J_e(6, n), dn(n), pdn(n) {
    if (frame < 0 || frame >= vsa::frame_count(*r->model))
      throw std::out_of_range("no frame " + std::to_string(frame) + " (the robot has " +
                              std::to_string(vsa::frame_count(*r->model)) + ", 0 the base's)");
    set(x_des, k_e, posture, q_n);
  }

  std::shared_ptr<Robot> r;
  int frame;
  vsa::DataPtr data;
  int n;
  vsa::Placement x_inv;  // x_d^-1
  vsa::Mat6 k_e;         // K_e [N/m, N m/rad], in the desired frame
  Mat posture;           // P [N m/rad]
  Vec q_n;               // [rad]
  Vec qc;
  Mat J, J_e;
  Vec dn, pdn;
  vsa::Vec6 e;

  // a new target or new gains (what task_setting() returns after set_pose, set_target or set_gains)
  void set(const Eigen::Matrix4d &x_des, const Mat &k_e_, const Mat &posture_, const Vec &q_n_) {
    if (k_e_.rows() != 6 || k_e_.cols() != 6) throw std::invalid_argument("k_e must be a 6x6 matrix");
    if (posture_.rows() != n || posture_.cols() != n || q_n_.size() != n)
      throw std::invalid_argument("posture needs " + std::to_string(n) + "x" + std::to_string(n) + " values and q_n " +
                                  std::to_string(n));
    const Eigen::Matrix3d R = x_des.topLeftCorner<3, 3>();
    x_inv.R = R.transpose();  // as pin.SE3.inverse
    x_inv.p = -(R.transpose() * x_des.topRightCorner<3, 1>());
    k_e = k_e_;
    posture = posture_;
    q_n = q_n_;
  }

  // x_d^-1 x as pin.SE3's product
  inline vsa::Placement relative(const vsa::Placement &x) const {
    vsa::Placement rel;
    rel.R.noalias() = x_inv.R * x.R;
    rel.p.noalias() = x_inv.R * x.p;
    rel.p += x_inv.p;
    return rel;
  }

  // e at q (joint angles, one per elastic joint) [m, rad]
  inline const vsa::Vec6 &error(const double *q) {
    r->configuration(q, qc);
    e = vsa::log6(relative(vsa::frame_placement(*r->model, *data, qc, frame)));
    return e;
  }

  // V_x(q) [J]
  double potential(const double *q) {
    error(q);
    dn = Eigen::Map<const Vec>(q, n) - q_n;
    pdn.noalias() = posture * dn;
    const vsa::Vec6 f = k_e * e;
    return 0.5 * e.dot(f) + 0.5 * dn.dot(pdn);
  }

  // grad V_x(q) into w (n values) [N m]; e and J_e hold the error and the task Jacobian at q after
  void gradient(const double *q, double *w) {
    r->configuration(q, qc);
    const vsa::Placement rel = relative(vsa::frame_jacobian(*r->model, *data, qc, frame, J));
    e = vsa::log6(rel);
    J_e.noalias() = vsa::jlog6(rel) * J;
    dn = Eigen::Map<const Vec>(q, n) - q_n;
    Eigen::Map<Vec> out(w, n);
    const vsa::Vec6 f = k_e * e;
    out.noalias() = J_e.transpose() * f;
    out.noalias() += posture * dn;
  }

  // --- for the tests: against CartesianImpedanceController
  Array gradient_py(const Array &q) {
    Array w = out(n);
    gradient(in(q, n, "q"), w.mutable_data());
    return w;
  }

  double potential_py(const Array &q) { return potential(in(q, n, "q")); }

  Array error_py(const Array &q) {
    error(in(q, n, "q"));
    Array a = out(6);
    Eigen::Map<vsa::Vec6>(a.mutable_data()) = e;
    return a;
  }

  // the tool pose x(q) as a 4x4 homogeneous matrix [m], in the base frame
  Array pose_py(const Array &q) {
    r->configuration(in(q, n, "q"), qc);
    return homogeneous(vsa::frame_placement(*r->model, *data, qc, frame));
  }

  // J_e (6 x n) at q
  Array jacobian_py(const Array &q) {
    Vec w(n);
    gradient(in(q, n, "q"), w.data());
    Array a({py::ssize_t(6), py::ssize_t(n)});
    Eigen::Map<Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::RowMajor>>(a.mutable_data(), 6, n) = J_e;
    return a;
  }

  // from NumPy: (robot, frame, x_des 4x4, k_e 6x6, posture n x n, q_n)
  static Mat matrix_of(const Array &a, Eigen::Index rows, Eigen::Index cols, const char *what) {
    if (a.ndim() != 2 || a.shape(0) != rows || a.shape(1) != cols)
      throw std::invalid_argument(std::string(what) + " must be a " + std::to_string(rows) + "x" + std::to_string(cols) +
                                  " matrix");
    return Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(a.data(), rows, cols);
  }

  static CartesianTask from_py(std::shared_ptr<Robot> robot, int frame, const Array &x_des, const Array &k_e,
                               const Array &posture, const Array &q_n) {
    const int n = robot->n;
    const Eigen::Matrix4d X = matrix_of(x_des, 4, 4, "x_des");
    const Mat K = matrix_of(k_e, 6, 6, "k_e"), P = matrix_of(posture, n, n, "posture");
    const Vec qn = Eigen::Map<const Vec>(in(q_n, n, "q_n"), n);
    return CartesianTask(std::move(robot), frame, X, K, P, qn);
  }

  void set_py(const Array &x_des, const Array &k_e_, const Array &posture_, const Array &q_n_) {
    set(matrix_of(x_des, 4, 4, "x_des"), matrix_of(k_e_, 6, 6, "k_e"), matrix_of(posture_, n, n, "posture"),
        Eigen::Map<const Vec>(in(q_n_, n, "q_n"), n));
  }
};
