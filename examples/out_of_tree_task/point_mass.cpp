// point_mass — a complete out-of-tree diffusolve task plugin in one file.
//
// A point mass in the plane starts at rest at (0, 0) and must reach the goal (4, 0) in minimum
// time t_f, steering around a disc obstacle. Piecewise-constant accelerations (ax, ay) in
// [-1, 1]^2 over N = 10 intervals; exact double-integrator steps.
//   x = (t_f, ax_0, ay_0, ..., ax_9, ay_9)            n = 21
//   y = (cx, cy, r): obstacle centre and radius       k = 3
//   J = t_f
//   h: final position = goal (2 equalities)
//   g: (r + 0.1)^2 - |p_i - c|^2 <= 0 at every step   (10 inequalities)
//
// Build against an installed diffusolve:
//   cmake -S . -B build -DCMAKE_PREFIX_PATH=<prefix> && cmake --build build
//   <prefix>/bin/dsrun --task build/libpoint_mass.so --solver ipopt --samples 20
#include <diffusolve/autodiff_task.hpp>
#include <diffusolve/plugin.hpp>

namespace {

constexpr int kSteps = 10;

ds::TaskSpec point_mass_spec() {
  ds::TaskSpec s;
  s.name = "point_mass";
  s.description = "minimum-time point mass around a disc obstacle (out-of-tree example)";
  s.num_variables = 1 + 2 * kSteps;
  s.num_conditions = 3;
  s.num_inequalities = kSteps;
  s.num_equalities = 2;
  s.lower = ds::Vec::Constant(s.num_variables, -1.0);
  s.upper = ds::Vec::Constant(s.num_variables, 1.0);
  s.lower[0] = 1.0;  // t_f in [1, 10]
  s.upper[0] = 10.0;
  s.condition_lower = (ds::Vec(3) << 1.5, -0.5, 0.3).finished();
  s.condition_upper = (ds::Vec(3) << 2.5, 0.5, 0.8).finished();
  s.condition_names = {"cx", "cy", "r"};
  s.protocol_conditions = 4;
  return s;
}

class PointMass final : public ds::AutoDiffTask<PointMass> {
 public:
  PointMass() : AutoDiffTask(point_mass_spec()) {}

  template <typename T, typename P>
  T objective(const T* x, const P* /*y*/) const {
    return x[0];
  }

  template <typename T, typename P>
  void constraints(const T* x, const P* y, T* g, T* h) const {
    const T dt = x[0] / double(kSteps);
    const T zero = ds::constant(0.0, x[0]);
    T px = zero, py = zero, vx = zero, vy = zero;
    for (int i = 0; i < kSteps; ++i) {
      const T ax = x[1 + 2 * i], ay = x[2 + 2 * i];
      px = px + vx * dt + 0.5 * ax * dt * dt;
      py = py + vy * dt + 0.5 * ay * dt * dt;
      vx = vx + ax * dt;
      vy = vy + ay * dt;
      const T dx = px - y[0], dy = py - y[1];
      g[i] = (y[2] + 0.1) * (y[2] + 0.1) - (dx * dx + dy * dy);
    }
    h[0] = px - 4.0;
    h[1] = py;
  }
};

}  // namespace

DS_TASK_PLUGIN(PointMass, "point_mass", "minimum-time point mass around a disc (example)")
