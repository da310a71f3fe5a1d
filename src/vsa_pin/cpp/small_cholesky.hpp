// vsa_pin._kernel: the Cholesky factor of d2U/dq2 = dg/dq + K (62) that the q-bar solver keeps, for an arm's few joints.
//
// The same algorithm as Eigen's LLT on a matrix this small (its unblocked, column by column
// factor of the lower triangle, and two triangular solves), written out on a buffer held from
// one solve to the next: no copy of dg/dq + K, no norm of it, no temporaries in a solve. It
// reads the lower triangle of dg/dq with K added to the diagonal as it goes.
#pragma once
#include <cmath>
#include <vector>

#include "common.hpp"

class SmallCholesky {
 public:
  explicit SmallCholesky(int n_) : n(n_), L(static_cast<std::size_t>(n_) * n_, 0.0) {}

  // L L^T = G + diag(k), G read below its diagonal; false (and no factor) where it is not positive definite
  bool compute(const Mat &G, const Vec &k) {
    ok = false;
    for (int c = 0; c < n; ++c) {
      double *lc = row(c);
      double x = G(c, c) + k[c];
      for (int j = 0; j < c; ++j) x -= lc[j] * lc[j];
      if (x <= 0.0) return false;  // as Eigen's LLT: a NaN passes and is kept
      x = std::sqrt(x);
      lc[c] = x;
      for (int i = c + 1; i < n; ++i) {
        double *li = row(i);
        double s = G(i, c);
        for (int j = 0; j < c; ++j) s -= li[j] * lc[j];
        li[c] = s / x;
      }
    }
    ok = true;
    return true;
  }

  // v <- (L L^T)^-1 v
  void solve_in_place(double *v) const {
    for (int i = 0; i < n; ++i) {  // L y = v
      const double *li = row(i);
      double s = v[i];
      for (int j = 0; j < i; ++j) s -= li[j] * v[j];
      v[i] = s / li[i];
    }
    for (int i = n - 1; i >= 0; --i) {  // L^T x = y
      double s = v[i];
      for (int j = i + 1; j < n; ++j) s -= row(j)[i] * v[j];
      v[i] = s / row(i)[i];
    }
  }

  // x <- (L L^T)^-1 b
  void solve(const Vec &b, Vec &x) const {
    x = b;
    solve_in_place(x.data());
  }

  bool factored() const { return ok; }

  // the upper factor U = L^T (A = U^T U) into the column-major n x n buffer u
  void upper(double *u) const {
    for (int c = 0; c < n; ++c)
      for (int r = 0; r < n; ++r) u[r + c * n] = r <= c ? row(c)[r] : 0.0;
  }

 private:
  double *row(int i) { return L.data() + static_cast<std::ptrdiff_t>(i) * n; }
  const double *row(int i) const { return L.data() + static_cast<std::ptrdiff_t>(i) * n; }

  int n;
  std::vector<double> L;  // the lower factor, row by row
  bool ok = false;
};
