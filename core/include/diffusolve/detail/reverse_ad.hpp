// Internal: a small tape-based reverse-mode AD scalar whose values are first-order Jets, for exact
// Hessians by forward-over-reverse. One forward pass records every operation with its local
// partial derivatives (as Jets: they carry the derivative along C seeded directions); one reverse
// sweep of the adjoints then yields the gradient (adjoint values) and C columns of the Hessian
// of the recorded scalar (adjoint derivative parts). Cost per sweep: a few times one first-order
// Jet pass, instead of C times for nested forward Jets.
//
// The tape is thread-local; a Var is only meaningful until the next Tape::clear() on its thread.
#pragma once

#include <ceres/jet.h>

#include <cmath>
#include <vector>

namespace ds::ad {

template <int C>
struct Tape {
  using J = ceres::Jet<double, C>;
  struct Node {
    int a = -1, b = -1;  // parent nodes (-1: none / constant)
    J da, db;            // d(node)/d(parent)
  };
  std::vector<Node> nodes;
  std::vector<J> adjoint;  // adjoints()'s result, reused from sweep to sweep
  static Tape& get() {
    thread_local Tape tape;
    return tape;
  }
  void clear() { nodes.clear(); }
  int push(int a, const J& da, int b, const J& db) {
    nodes.push_back(Node{a, b, da, db});
    return static_cast<int>(nodes.size()) - 1;
  }
};

/// Reverse-mode variable over first-order Jet values.
template <int C>
struct Var {
  using J = ceres::Jet<double, C>;
  J val;
  int idx = -1;  // -1: a constant (not on the tape)

  Var() = default;
  explicit Var(double v) : val(v) {}
  Var(const J& v, int i) : val(v), idx(i) {}

  /// An independent variable (a tape leaf) with value v.
  static Var input(const J& v) { return Var(v, Tape<C>::get().push(-1, J(), -1, J())); }

  Var& operator+=(const Var& o) { return *this = *this + o; }
  Var& operator-=(const Var& o) { return *this = *this - o; }
  Var& operator*=(const Var& o) { return *this = *this * o; }
  Var& operator/=(const Var& o) { return *this = *this / o; }
  Var& operator+=(double o) { return *this = *this + o; }
  Var& operator-=(double o) { return *this = *this - o; }
  Var& operator*=(double o) { return *this = *this * o; }
  Var& operator/=(double o) { return *this = *this / o; }

  // Binary and unary building blocks.
  static Var unary(const Var& x, const J& value, const J& d) {
    if (x.idx < 0) return Var(value, -1);
    return Var(value, Tape<C>::get().push(x.idx, d, -1, J()));
  }
  static Var binary(const Var& x, const Var& y, const J& value, const J& dx, const J& dy) {
    if (x.idx < 0 && y.idx < 0) return Var(value, -1);
    if (y.idx < 0) return unary(x, value, dx);
    if (x.idx < 0) return unary(y, value, dy);
    return Var(value, Tape<C>::get().push(x.idx, dx, y.idx, dy));
  }

  friend Var operator+(const Var& x, const Var& y) {
    return binary(x, y, x.val + y.val, J(1.0), J(1.0));
  }
  friend Var operator-(const Var& x, const Var& y) {
    return binary(x, y, x.val - y.val, J(1.0), J(-1.0));
  }
  friend Var operator*(const Var& x, const Var& y) {
    return binary(x, y, x.val * y.val, y.val, x.val);
  }
  friend Var operator/(const Var& x, const Var& y) {
    const J inv = J(1.0) / y.val;
    const J q = x.val * inv;
    return binary(x, y, q, inv, -q * inv);
  }
  friend Var operator-(const Var& x) { return unary(x, -x.val, J(-1.0)); }
  friend Var operator+(const Var& x) { return x; }
  friend Var operator+(const Var& x, double s) { return unary(x, x.val + s, J(1.0)); }
  friend Var operator+(double s, const Var& x) { return unary(x, x.val + s, J(1.0)); }
  friend Var operator-(const Var& x, double s) { return unary(x, x.val - s, J(1.0)); }
  friend Var operator-(double s, const Var& x) { return unary(x, s - x.val, J(-1.0)); }
  friend Var operator*(const Var& x, double s) { return unary(x, x.val * s, J(s)); }
  friend Var operator*(double s, const Var& x) { return unary(x, x.val * s, J(s)); }
  friend Var operator/(const Var& x, double s) { return unary(x, x.val / s, J(1.0 / s)); }
  friend Var operator/(double s, const Var& x) {
    const J inv = J(1.0) / x.val;
    return unary(x, s * inv, -s * inv * inv);
  }

  // Elementary functions, found by argument-dependent lookup from task templates.
  friend Var sin(const Var& x) {
    using std::cos;
    using std::sin;
    return unary(x, sin(x.val), cos(x.val));
  }
  friend Var cos(const Var& x) {
    using std::cos;
    using std::sin;
    return unary(x, cos(x.val), -sin(x.val));
  }
  friend Var tan(const Var& x) {
    using std::tan;
    const J t = tan(x.val);
    return unary(x, t, J(1.0) + t * t);
  }
  friend Var exp(const Var& x) {
    using std::exp;
    const J e = exp(x.val);
    return unary(x, e, e);
  }
  friend Var log(const Var& x) {
    using std::log;
    return unary(x, log(x.val), J(1.0) / x.val);
  }
  friend Var sqrt(const Var& x) {
    using std::sqrt;
    const J r = sqrt(x.val);
    return unary(x, r, J(0.5) / r);
  }
  friend Var tanh(const Var& x) {
    using std::tanh;
    const J t = tanh(x.val);
    return unary(x, t, J(1.0) - t * t);
  }
  friend Var sinh(const Var& x) {
    using std::cosh;
    using std::sinh;
    return unary(x, sinh(x.val), cosh(x.val));
  }
  friend Var cosh(const Var& x) {
    using std::cosh;
    using std::sinh;
    return unary(x, cosh(x.val), sinh(x.val));
  }
  friend Var atan(const Var& x) {
    using std::atan;
    return unary(x, atan(x.val), J(1.0) / (J(1.0) + x.val * x.val));
  }
  friend Var asin(const Var& x) {
    using std::asin;
    using std::sqrt;
    return unary(x, asin(x.val), J(1.0) / sqrt(J(1.0) - x.val * x.val));
  }
  friend Var acos(const Var& x) {
    using std::acos;
    using std::sqrt;
    return unary(x, acos(x.val), J(-1.0) / sqrt(J(1.0) - x.val * x.val));
  }
  friend Var abs(const Var& x) {
    // Derivative sign(x) (0 at 0); a value branch is fine inside the AD type itself.
    return unary(x, x.val.a < 0 ? -x.val : x.val,
                 J(x.val.a < 0 ? -1.0 : (x.val.a > 0 ? 1.0 : 0.0)));
  }
  friend Var pow(const Var& x, double p) {
    using std::pow;
    return unary(x, pow(x.val, p), p * pow(x.val, p - 1.0));
  }
  friend Var pow(const Var& x, const Var& p) {
    using std::log;
    using std::pow;
    const J v = pow(x.val, p.val);
    return binary(x, p, v, p.val * pow(x.val, p.val - J(1.0)), v * log(x.val));
  }
  friend Var atan2(const Var& y, const Var& x) {
    using std::atan2;
    const J r2 = x.val * x.val + y.val * y.val;
    return binary(y, x, atan2(y.val, x.val), x.val / r2, -y.val / r2);
  }
  friend Var hypot(const Var& x, const Var& y) {
    using std::sqrt;
    const J h = sqrt(x.val * x.val + y.val * y.val);
    return binary(x, y, h, x.val / h, y.val / h);
  }
};

/// Reverse sweep from node `out` with seed adjoint 1: the adjoints of every tape node. The result
/// lives in the thread's tape and stays valid until the next sweep on this thread: it is reused,
/// not allocated, since a fresh multi-megabyte buffer per sweep costs a page fault per 4 KiB
/// touched (and an mmap/munmap pair under AddressSanitizer, which made quadrotor's Hessian ~20x
/// slower there).
template <int C>
const std::vector<ceres::Jet<double, C>>& adjoints(int out) {
  using J = ceres::Jet<double, C>;
  auto& tape = Tape<C>::get();
  auto& adj = tape.adjoint;
  adj.assign(tape.nodes.size(), J(0.0));
  if (out < 0) return adj;
  adj[out] = J(1.0);
  for (int i = out; i >= 0; --i) {
    const auto& n = tape.nodes[i];
    if (n.a < 0) continue;
    const J& w = adj[i];
    if (w.a == 0.0 && w.v.isZero()) continue;
    adj[n.a] += w * n.da;
    if (n.b >= 0) adj[n.b] += w * n.db;
  }
  return adj;
}

}  // namespace ds::ad
