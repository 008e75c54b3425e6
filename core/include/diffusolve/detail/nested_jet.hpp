// Internal: lets second-order Jets (ceres::Jet<ceres::Jet<double, N>, N>, used for exact
// Hessians) mix with plain doubles like first-order Jets do, so task templates written as
// `x[0] / 20.0` or `y[0] - x[1]` instantiate unchanged. Ceres only provides Jet<T> op T, and a
// double is not a Jet<double>, so these overloads live in namespace ceres for ADL.
#pragma once

#include <ceres/jet.h>

namespace ceres {

#define DS_NESTED_JET_OPS(OP)                                                            \
  template <int N>                                                                       \
  inline Jet<Jet<double, N>, N> operator OP(const Jet<Jet<double, N>, N>& f, double s) { \
    return f OP Jet<double, N>(s);                                                       \
  }                                                                                      \
  template <int N>                                                                       \
  inline Jet<Jet<double, N>, N> operator OP(double s, const Jet<Jet<double, N>, N>& f) { \
    return Jet<double, N>(s) OP f;                                                       \
  }
DS_NESTED_JET_OPS(+)
DS_NESTED_JET_OPS(-)
DS_NESTED_JET_OPS(*)
DS_NESTED_JET_OPS(/)
#undef DS_NESTED_JET_OPS

}  // namespace ceres

namespace ds {
template <class T>
struct ScalarOps;
template <int N>
struct ScalarOps<ceres::Jet<ceres::Jet<double, N>, N>> {
  static ceres::Jet<ceres::Jet<double, N>, N> constant(
      double value, const ceres::Jet<ceres::Jet<double, N>, N>&) {
    return ceres::Jet<ceres::Jet<double, N>, N>(ceres::Jet<double, N>(value));
  }
};
}  // namespace ds
