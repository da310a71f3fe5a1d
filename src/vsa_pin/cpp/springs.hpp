// vsa_pin._kernel: the spring laws psi, d psi / d phi and d^2 psi / d phi^2 of every built-in spring type (springs/).
#pragma once
#include "common.hpp"

namespace {

enum SpringKind { LINEAR = 0, PROGRESSIVE = 1, ANTAGONISTIC = 2, PASSIVE = 3, TABLE = 4 };

struct Spring {
  int kind = PASSIVE;
  double a = 0.0, b = 0.0, c = 0.0;  // linear: k; progressive: k_min, k_max, phi_s; antagonistic: 2k cosh(a sigma), a
  std::vector<double> breaks;        // table: deflections of the pieces' starts (breaks[0] = 0)
  std::vector<double> coef;          // table: 4 ascending coefficients per piece

  // tau = psi(phi) [N m] and k = d psi / d phi [N m/rad]
  inline void eval(double phi, double &tau, double &k) const {
    double kk;
    evaluate<false>(phi, tau, k, kk);
  }

  // eval, and kk = d^2 psi / d phi^2 [N m/rad^2] (springs/: SpringGroup.curvature)
  inline void eval2(double phi, double &tau, double &k, double &kk) const { evaluate<true>(phi, tau, k, kk); }

  // psi, psi' and (with Curvature) psi''; without it kk is left alone, and nothing is spent on it
  template <bool Curvature>
  inline void evaluate(double phi, double &tau, double &k, double &kk) const {
    switch (kind) {
      case LINEAR:
        tau = a * phi;
        k = a;
        if constexpr (Curvature) kk = 0.0;
        return;
      case PROGRESSIVE: {
        const double t = std::tanh(phi / c);
        const double dkt = (b - a) * t;
        tau = b * phi - c * dkt;
        k = a + dkt * t;
        if constexpr (Curvature) kk = 2.0 * dkt * (1.0 - t * t) / c;
        return;
      }
      case ANTAGONISTIC: {
        const double x = b * phi;
        tau = a * std::sinh(x);
        k = a * b * std::cosh(x);
        if constexpr (Curvature) kk = a * b * b * std::sinh(x);
        return;
      }
      case TABLE: {
        const double ax = phi < 0.0 ? -phi : phi;
        std::size_t i = std::upper_bound(breaks.begin(), breaks.end(), ax) - breaks.begin();
        i = i == 0 ? 0 : i - 1;
        const double s = ax - breaks[i];
        const double *cc = &coef[4 * i];
        const double sign = phi < 0.0 ? -1.0 : 1.0;  // psi is odd: psi'' too
        tau = sign * (cc[0] + s * (cc[1] + s * (cc[2] + s * cc[3])));
        k = cc[1] + s * (2.0 * cc[2] + s * 3.0 * cc[3]);
        if constexpr (Curvature) kk = sign * (2.0 * cc[2] + 6.0 * cc[3] * s);
        return;
      }
      default:
        tau = 0.0;
        k = 0.0;
        if constexpr (Curvature) kk = 0.0;
    }
  }
};

// The two springs ("strands") of a joint with two motors (model/actuators.py): phi_s = c_s . theta_j - q_j,
// the exponential psi = k sinh(a phi), or the tendon that only pulls (springs/tension.py: sign +1 the agonist)
struct Strands {
  int joint = 0, i1 = 0;  // the joint and its first motor
  double k = 0.0, a = 1.0;
  bool tension = false, pair = false;
  double ca0 = 1.0, ca1 = 0.0, cb0 = 0.0, cb1 = 1.0;

  // one strand's torque [N m], stiffness [N m/rad] and potential [J] at phi [rad]
  inline void strand(double phi, double sign, double &tau, double &stiff, double &pot) const {
    if (tension) {
      const double x = std::max(sign * phi, 0.0);
      tau = sign * k * x * x;
      stiff = 2.0 * k * x;
      pot = k * x * x * x / 3.0;
      return;
    }
    const double x = a * phi;
    tau = k * std::sinh(x);
    stiff = k * a * std::cosh(x);
    pot = k / a * (std::cosh(x) - 1.0);
  }
};

}  // namespace
