// Monodromy matrix and invariant-manifold arcs.
#include <Eigen/Eigenvalues>

#include <cmath>

#include "cr3bp/cr3bp.hpp"

namespace cr3bp {
namespace {

Vec6 normalise_position(Vec6 v) {
  const double n = v.head<3>().norm();
  v /= n;
  if (v(0) < 0.0) v = -v;  // sign convention: positive x component at tau = 0
  return v;
}

}  // namespace

MonodromyAnalysis monodromy(const PeriodicOrbit& orbit, double mu, const Rk45Options& opt) {
  MonodromyAnalysis m;
  m.monodromy = propagate_with_stm(orbit.x0, 0.0, orbit.period, mu, opt).stm;
  Eigen::EigenSolver<Mat6> es(m.monodromy);
  m.eigenvalues = es.eigenvalues();
  int iu = -1, is = -1;
  for (int i = 0; i < 6; ++i) {
    const std::complex<double> l = m.eigenvalues(i);
    if (std::abs(l.imag()) > 1e-8 * std::max(1.0, std::abs(l))) continue;
    if (iu < 0 || std::abs(l.real()) > std::abs(m.eigenvalues(iu).real())) iu = i;
    if (is < 0 || std::abs(l.real()) < std::abs(m.eigenvalues(is).real())) is = i;
  }
  if (iu < 0) throw CorrectionError("monodromy: no real eigenvalue");
  m.lambda_unstable = m.eigenvalues(iu).real();
  m.lambda_stable = m.eigenvalues(is).real();
  m.v_unstable = normalise_position(es.eigenvectors().col(iu).real());
  m.v_stable = normalise_position(es.eigenvectors().col(is).real());
  m.stability_index = 0.5 * (m.lambda_unstable + 1.0 / m.lambda_unstable);
  return m;
}

ManifoldArc manifold_arc(const PeriodicOrbit& orbit, const MonodromyAnalysis& mon, double mu,
                         ManifoldKind kind, int side, double tau, double d, double duration,
                         const Rk45Options& opt) {
  if (!(tau >= 0.0 && tau < 1.0)) throw std::invalid_argument("manifold_arc: tau in [0, 1)");
  if (!(duration > 0.0)) throw std::invalid_argument("manifold_arc: duration must be > 0");
  const StmResult at = propagate_with_stm(orbit.x0, 0.0, tau * orbit.period, mu, opt);
  const Vec6 v0 = kind == ManifoldKind::kUnstable ? mon.v_unstable : mon.v_stable;
  Vec6 v = at.stm * v0;
  v /= v.head<3>().norm();
  v *= side >= 0 ? 1.0 : -1.0;
  ManifoldArc arc;
  arc.orbit_point = at.x;
  arc.direction = v;
  const Vec6 xs = at.x + d * v;
  Rk45Options o = opt;
  o.dense = true;
  const double tf = kind == ManifoldKind::kUnstable ? duration : -duration;
  auto r = propagate(xs, 0.0, tf, mu, o);
  if (!r.success) throw CorrectionError("manifold_arc: propagation failed: " + r.message);
  arc.t = std::move(r.steps.t);
  arc.x = std::move(r.states);
  return arc;
}

}  // namespace cr3bp
