// Internal: two scalar types for the sparse derivative path of ds::AutoDiffTask.
//
//   ds::sparse::Dep      a value plus the sorted set of variables it depends on (structural
//                        probe: the Jacobian pattern is the dependency set of every output; each
//                        non-linear operation records the pairs of variables it couples, which
//                        gives the Hessian pattern). Cost: O(size of the sets) per operation, no
//                        dense accumulator anywhere.
//   ds::sparse::Jet2<W>  a second-order forward Taylor scalar over W seeded directions: value,
//                        gradient (W) and symmetric Hessian (W x W, packed). Seeded with the column
//                        colours of a Jacobian pattern (every row's variables in distinct
//                        colours), one evaluation of the constraints gives every row's own
//                        Hessian exactly.
//
// Both follow the task-template contract of autodiff_task.hpp: straight-line code over T, math
// functions found by argument-dependent lookup.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <iterator>
#include <unordered_set>
#include <utility>
#include <vector>

namespace ds::sparse {

/// Records, during a structural probe, which pairs of dependency sets a non-linear operation
/// couples (its second derivative is non-zero on A x B). Thread-local; inactive unless a probe
/// installs one (Recorder::Scope).
struct Recorder {
  struct Clique {
    std::vector<int> a, b;
    bool operator==(const Clique& o) const { return a == o.a && b == o.b; }
  };
  struct Hash {
    std::size_t operator()(const Clique& c) const {
      std::uint64_t h = 1469598103934665603ULL;
      for (int v : c.a) h = (h ^ static_cast<std::uint64_t>(v)) * 1099511628211ULL;
      h = (h ^ 0xffULL) * 1099511628211ULL;
      for (int v : c.b) h = (h ^ static_cast<std::uint64_t>(v)) * 1099511628211ULL;
      return static_cast<std::size_t>(h);
    }
  };
  std::unordered_set<Clique, Hash> cliques;

  static Recorder*& active() {
    thread_local Recorder* r = nullptr;
    return r;
  }
  /// Installs `r` as the active recorder for the lifetime of the scope.
  struct Scope {
    Recorder* previous;
    explicit Scope(Recorder* r) : previous(active()) { active() = r; }
    ~Scope() { active() = previous; }
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;
  };
  static void couple(const std::vector<int>& a, const std::vector<int>& b) {
    Recorder* r = active();
    if (r == nullptr || a.empty() || b.empty()) return;
    Clique c;
    const std::vector<int>& lo = a < b ? a : b;
    const std::vector<int>& hi = a < b ? b : a;
    for (int i : lo) c.a.push_back(i);
    for (int i : hi) c.b.push_back(i);
    r->cliques.insert(std::move(c));
  }
  /// The lower-triangle (row >= col) pairs of all recorded cliques over n variables, sorted
  /// row-major and unique: per variable, the sorted union of its partners (no n x n storage).
  std::vector<std::pair<int, int>> lower_pairs(int n) const {
    std::vector<std::vector<int>> partners(static_cast<std::size_t>(n));
    std::vector<int> merged;
    const auto add = [&](int v, const std::vector<int>& others) {
      std::vector<int>& p = partners[static_cast<std::size_t>(v)];
      merged.clear();
      std::set_union(p.begin(), p.end(), others.begin(), others.end(), std::back_inserter(merged));
      p.swap(merged);
    };
    for (const Clique& c : cliques) {
      for (int i : c.a) add(i, c.b);
      if (c.a != c.b)
        for (int j : c.b) add(j, c.a);
    }
    std::vector<std::pair<int, int>> out;
    for (int r = 0; r < n; ++r)
      for (int c : partners[static_cast<std::size_t>(r)]) {
        if (c > r) break;
        out.emplace_back(r, c);
      }
    return out;
  }
};

/// Value plus sorted dependency set (see the file comment).
struct Dep {
  double a = 0.0;
  std::vector<int> d;

  Dep() = default;
  explicit Dep(double v) : a(v) {}
  Dep(const Dep& o) : a(o.a), d(copy(o.d)) {}
  Dep(Dep&&) noexcept = default;
  Dep& operator=(const Dep& o) {
    a = o.a;
    d = copy(o.d);
    return *this;
  }
  Dep& operator=(Dep&&) noexcept = default;
  ~Dep() = default;
  Dep(double v, std::vector<int> deps) : a(v), d(std::move(deps)) {}
  /// Independent variable i with value v.
  static Dep variable(double v, int i) { return Dep(v, std::vector<int>{i}); }

  // Element-wise copies and merges (GCC 12 reports a false -Wnonnull on the memmove of an
  // inlined std::vector copy here).
  static std::vector<int> copy(const std::vector<int>& v) {
    std::vector<int> out;
    out.reserve(v.size());
    for (int i : v) out.push_back(i);
    return out;
  }
  static std::vector<int> merge(const std::vector<int>& x, const std::vector<int>& y) {
    std::vector<int> out;
    out.reserve(x.size() + y.size());
    std::set_union(x.begin(), x.end(), y.begin(), y.end(), std::back_inserter(out));
    return out;
  }
  // A linear operation: the union of the sets, no coupling.
  static Dep linear(double v, const Dep& x, const Dep& y) { return Dep(v, merge(x.d, y.d)); }
  // A non-linear unary operation: couples x's set with itself.
  static Dep nonlinear(double v, const Dep& x) {
    Recorder::couple(x.d, x.d);
    return Dep(v, copy(x.d));
  }
  // A non-linear binary operation: couples everything in both sets.
  static Dep nonlinear(double v, const Dep& x, const Dep& y) {
    std::vector<int> u = merge(x.d, y.d);
    Recorder::couple(u, u);
    return Dep(v, std::move(u));
  }

  Dep& operator+=(const Dep& o) { return *this = *this + o; }
  Dep& operator-=(const Dep& o) { return *this = *this - o; }
  Dep& operator*=(const Dep& o) { return *this = *this * o; }
  Dep& operator/=(const Dep& o) { return *this = *this / o; }
  Dep& operator+=(double o) { return *this = *this + o; }
  Dep& operator-=(double o) { return *this = *this - o; }
  Dep& operator*=(double o) { return *this = *this * o; }
  Dep& operator/=(double o) { return *this = *this / o; }

  friend Dep operator+(const Dep& x, const Dep& y) { return linear(x.a + y.a, x, y); }
  friend Dep operator-(const Dep& x, const Dep& y) { return linear(x.a - y.a, x, y); }
  friend Dep operator*(const Dep& x, const Dep& y) {
    // d2(xy) = dx dy^T + dy dx^T: couples x's set with y's (not each with itself).
    Recorder::couple(x.d, y.d);
    return Dep(x.a * y.a, merge(x.d, y.d));
  }
  friend Dep operator/(const Dep& x, const Dep& y) {
    Recorder::couple(x.d, y.d);
    Recorder::couple(y.d, y.d);
    return Dep(x.a / y.a, merge(x.d, y.d));
  }
  friend Dep operator-(const Dep& x) { return Dep(-x.a, copy(x.d)); }
  friend Dep operator+(const Dep& x) { return Dep(x.a, copy(x.d)); }
  friend Dep operator+(const Dep& x, double s) { return Dep(x.a + s, copy(x.d)); }
  friend Dep operator+(double s, const Dep& x) { return Dep(x.a + s, copy(x.d)); }
  friend Dep operator-(const Dep& x, double s) { return Dep(x.a - s, copy(x.d)); }
  friend Dep operator-(double s, const Dep& x) { return Dep(s - x.a, copy(x.d)); }
  friend Dep operator*(const Dep& x, double s) { return Dep(x.a * s, copy(x.d)); }
  friend Dep operator*(double s, const Dep& x) { return Dep(x.a * s, copy(x.d)); }
  friend Dep operator/(const Dep& x, double s) { return Dep(x.a / s, copy(x.d)); }
  friend Dep operator/(double s, const Dep& x) { return nonlinear(s / x.a, x); }

  friend Dep sin(const Dep& x) { return nonlinear(std::sin(x.a), x); }
  friend Dep cos(const Dep& x) { return nonlinear(std::cos(x.a), x); }
  friend Dep tan(const Dep& x) { return nonlinear(std::tan(x.a), x); }
  friend Dep exp(const Dep& x) { return nonlinear(std::exp(x.a), x); }
  friend Dep log(const Dep& x) { return nonlinear(std::log(x.a), x); }
  friend Dep sqrt(const Dep& x) { return nonlinear(std::sqrt(x.a), x); }
  friend Dep cbrt(const Dep& x) { return nonlinear(std::cbrt(x.a), x); }
  friend Dep tanh(const Dep& x) { return nonlinear(std::tanh(x.a), x); }
  friend Dep sinh(const Dep& x) { return nonlinear(std::sinh(x.a), x); }
  friend Dep cosh(const Dep& x) { return nonlinear(std::cosh(x.a), x); }
  friend Dep atan(const Dep& x) { return nonlinear(std::atan(x.a), x); }
  friend Dep asin(const Dep& x) { return nonlinear(std::asin(x.a), x); }
  friend Dep acos(const Dep& x) { return nonlinear(std::acos(x.a), x); }
  // |x| is piecewise linear: second derivative zero (as in ds::ad::Var).
  friend Dep abs(const Dep& x) { return Dep(std::abs(x.a), copy(x.d)); }
  friend Dep pow(const Dep& x, double p) {
    if (p == 1.0) return Dep(x.a, copy(x.d));
    if (p == 0.0) return Dep(1.0);
    return nonlinear(std::pow(x.a, p), x);
  }
  friend Dep pow(const Dep& x, const Dep& p) { return nonlinear(std::pow(x.a, p.a), x, p); }
  friend Dep pow(double s, const Dep& p) { return nonlinear(std::pow(s, p.a), p); }
  friend Dep atan2(const Dep& y, const Dep& x) { return nonlinear(std::atan2(y.a, x.a), y, x); }
  friend Dep hypot(const Dep& x, const Dep& y) { return nonlinear(std::hypot(x.a, y.a), x, y); }
};

/// Second-order forward Taylor scalar over W directions (see the file comment). The symmetric
/// Hessian is stored packed (lower triangle, row by row: W (W + 1) / 2 numbers instead of W^2),
/// which halves the work of every operation; h(i, j) reads it either way round.
template <int W>
struct Jet2 {
  static constexpr int kPacked = W * (W + 1) / 2;
  using G = Eigen::Matrix<double, W, 1>;
  using P = Eigen::Matrix<double, kPacked, 1>;
  double a = 0.0;
  G g = G::Zero();
  P hp = P::Zero();  // H(i, j), i >= j, at i (i + 1) / 2 + j

  Jet2() = default;
  explicit Jet2(double v) : a(v) {}
  Jet2(double v, const G& gv, const P& hv) : a(v), g(gv), hp(hv) {}

  /// The second derivative along directions i and j (either order).
  double h(int i, int j) const {
    return i >= j ? hp[i * (i + 1) / 2 + j] : hp[j * (j + 1) / 2 + i];
  }

  // hp += s u u^T and hp += s (u v^T + v u^T), packed.
  static void add_square(P& out, double s, const G& u) {
    int k = 0;
    for (int i = 0; i < W; ++i) {
      const double su = s * u[i];
      for (int j = 0; j <= i; ++j) out[k++] += su * u[j];
    }
  }
  static void add_cross(P& out, double s, const G& u, const G& v) {
    int k = 0;
    for (int i = 0; i < W; ++i) {
      const double su = s * u[i], sv = s * v[i];
      for (int j = 0; j <= i; ++j) out[k++] += su * v[j] + sv * u[j];
    }
  }

  // f(x) with f' = d1, f'' = d2.
  static Jet2 chain(const Jet2& x, double v, double d1, double d2) {
    Jet2 r(v);
    r.g.noalias() = d1 * x.g;
    r.hp.noalias() = d1 * x.hp;
    if (d2 != 0.0) add_square(r.hp, d2, x.g);
    return r;
  }
  // f(x, y) with first partials fx, fy and second partials fxx, fxy, fyy.
  static Jet2 chain(const Jet2& x, const Jet2& y, double v, double fx, double fy, double fxx,
                    double fxy, double fyy) {
    Jet2 r(v);
    r.g.noalias() = fx * x.g + fy * y.g;
    r.hp.noalias() = fx * x.hp + fy * y.hp;
    if (fxx != 0.0) add_square(r.hp, fxx, x.g);
    if (fyy != 0.0) add_square(r.hp, fyy, y.g);
    if (fxy != 0.0) add_cross(r.hp, fxy, x.g, y.g);
    return r;
  }

  Jet2& operator+=(const Jet2& o) {
    a += o.a;
    g += o.g;
    hp += o.hp;
    return *this;
  }
  Jet2& operator-=(const Jet2& o) {
    a -= o.a;
    g -= o.g;
    hp -= o.hp;
    return *this;
  }
  Jet2& operator*=(const Jet2& o) { return *this = *this * o; }
  Jet2& operator/=(const Jet2& o) { return *this = *this / o; }
  Jet2& operator+=(double s) {
    a += s;
    return *this;
  }
  Jet2& operator-=(double s) {
    a -= s;
    return *this;
  }
  Jet2& operator*=(double s) {
    a *= s;
    g *= s;
    hp *= s;
    return *this;
  }
  Jet2& operator/=(double s) { return *this *= 1.0 / s; }

  friend Jet2 operator+(Jet2 x, const Jet2& y) { return x += y; }
  friend Jet2 operator-(Jet2 x, const Jet2& y) { return x -= y; }
  friend Jet2 operator*(const Jet2& x, const Jet2& y) {
    Jet2 r(x.a * y.a);
    r.g.noalias() = x.a * y.g + y.a * x.g;
    r.hp.noalias() = x.a * y.hp + y.a * x.hp;
    add_cross(r.hp, 1.0, x.g, y.g);
    return r;
  }
  friend Jet2 operator/(const Jet2& x, const Jet2& y) {
    const double inv = 1.0 / y.a, q = x.a * inv;
    return chain(x, y, q, inv, -q * inv, 0.0, -inv * inv, 2.0 * q * inv * inv);
  }
  friend Jet2 operator-(const Jet2& x) { return Jet2(-x.a, -x.g, -x.hp); }
  friend Jet2 operator+(const Jet2& x) { return x; }
  friend Jet2 operator+(Jet2 x, double s) { return x += s; }
  friend Jet2 operator+(double s, Jet2 x) { return x += s; }
  friend Jet2 operator-(Jet2 x, double s) { return x -= s; }
  friend Jet2 operator-(double s, const Jet2& x) { return Jet2(s - x.a, -x.g, -x.hp); }
  friend Jet2 operator*(Jet2 x, double s) { return x *= s; }
  friend Jet2 operator*(double s, Jet2 x) { return x *= s; }
  friend Jet2 operator/(Jet2 x, double s) { return x /= s; }
  friend Jet2 operator/(double s, const Jet2& x) {
    const double inv = 1.0 / x.a;
    return chain(x, s * inv, -s * inv * inv, 2.0 * s * inv * inv * inv);
  }

  friend Jet2 sin(const Jet2& x) {
    const double s = std::sin(x.a), c = std::cos(x.a);
    return chain(x, s, c, -s);
  }
  friend Jet2 cos(const Jet2& x) {
    const double s = std::sin(x.a), c = std::cos(x.a);
    return chain(x, c, -s, -c);
  }
  friend Jet2 tan(const Jet2& x) {
    const double t = std::tan(x.a), d = 1.0 + t * t;
    return chain(x, t, d, 2.0 * t * d);
  }
  friend Jet2 exp(const Jet2& x) {
    const double e = std::exp(x.a);
    return chain(x, e, e, e);
  }
  friend Jet2 log(const Jet2& x) {
    const double inv = 1.0 / x.a;
    return chain(x, std::log(x.a), inv, -inv * inv);
  }
  friend Jet2 sqrt(const Jet2& x) {
    const double r = std::sqrt(x.a);
    return chain(x, r, 0.5 / r, -0.25 / (r * x.a));
  }
  friend Jet2 cbrt(const Jet2& x) {
    const double r = std::cbrt(x.a);
    const double d1 = r / (3.0 * x.a);
    return chain(x, r, d1, -2.0 * d1 / (3.0 * x.a));
  }
  friend Jet2 tanh(const Jet2& x) {
    const double t = std::tanh(x.a), d = 1.0 - t * t;
    return chain(x, t, d, -2.0 * t * d);
  }
  friend Jet2 sinh(const Jet2& x) {
    const double s = std::sinh(x.a), c = std::cosh(x.a);
    return chain(x, s, c, s);
  }
  friend Jet2 cosh(const Jet2& x) {
    const double s = std::sinh(x.a), c = std::cosh(x.a);
    return chain(x, c, s, c);
  }
  friend Jet2 atan(const Jet2& x) {
    const double d = 1.0 / (1.0 + x.a * x.a);
    return chain(x, std::atan(x.a), d, -2.0 * x.a * d * d);
  }
  friend Jet2 asin(const Jet2& x) {
    const double q = 1.0 - x.a * x.a, d = 1.0 / std::sqrt(q);
    return chain(x, std::asin(x.a), d, x.a * d / q);
  }
  friend Jet2 acos(const Jet2& x) {
    const double q = 1.0 - x.a * x.a, d = 1.0 / std::sqrt(q);
    return chain(x, std::acos(x.a), -d, -x.a * d / q);
  }
  friend Jet2 abs(const Jet2& x) { return x.a < 0 ? -x : x; }
  friend Jet2 pow(const Jet2& x, double p) {
    if (p == 0.0) return Jet2(1.0);
    const double v = std::pow(x.a, p);
    const double d1 = p * std::pow(x.a, p - 1.0);
    const double d2 = p == 1.0 ? 0.0 : p * (p - 1.0) * std::pow(x.a, p - 2.0);
    return chain(x, v, d1, d2);
  }
  friend Jet2 pow(const Jet2& x, const Jet2& p) { return exp(p * log(x)); }
  friend Jet2 pow(double s, const Jet2& p) {
    const double v = std::pow(s, p.a), l = std::log(s);
    return chain(p, v, v * l, v * l * l);
  }
  friend Jet2 atan2(const Jet2& y, const Jet2& x) {
    const double r2 = x.a * x.a + y.a * y.a, r4 = r2 * r2;
    // f = atan2(y, x): fy = x / r2, fx = -y / r2
    return chain(y, x, std::atan2(y.a, x.a), x.a / r2, -y.a / r2, -2.0 * x.a * y.a / r4,
                 (y.a * y.a - x.a * x.a) / r4, 2.0 * x.a * y.a / r4);
  }
  friend Jet2 hypot(const Jet2& x, const Jet2& y) { return sqrt(x * x + y * y); }
};

}  // namespace ds::sparse
