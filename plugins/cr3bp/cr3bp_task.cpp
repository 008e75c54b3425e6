// cr3bp — minimum-fuel low-thrust transfer in the Earth-Moon CR3BP from the end of a GTO spiral
// to the stable manifold of an L1 halo orbit (forward-backward shooting, 20 constant-thrust
// segments). The math is in cr3bp_transfer.hpp; README.md documents the definition with
// figures. x layout and constraint order: see cr3bp_transfer.hpp.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "cr3bp_hessian.hpp"
#include "cr3bp_sensitivity.hpp"
#include "cr3bp_transfer.hpp"
#include "diffusolve/autodiff_task.hpp"
#include "diffusolve/plugin.hpp"

namespace {

using namespace cr3bp_task;

ds::TaskSpec make_spec(const Setup& su, double burn_max, double coast_max) {
  ds::TaskSpec s;
  s.name = "cr3bp";
  s.description =
      "Minimum-fuel low-thrust transfer in the Earth-Moon CR3BP from the end of a 1 N GTO spiral "
      "to the stable manifold of an L1 halo (C = C_L1 - 0.02); forward-backward shooting with 20 "
      "constant-thrust segments, adaptive RK45; x = (t_burn, t_coast_initial, t_coast_final, m_f "
      "[t], u_1..u_20), J = -m_f [t]; y = maximum thrust [N] in [0.1, 1]";
  s.num_variables = kNumVariables;
  s.num_conditions = 1;
  s.num_inequalities = kNumInequalities;
  s.num_equalities = kNumEqualities;
  s.lower = ds::Vec::Constant(kNumVariables, -1.0);
  s.upper = ds::Vec::Constant(kNumVariables, 1.0);
  s.lower.head<4>() << 0.0, 0.0, 0.0, kDryMassKg / kInitialMassKg;
  s.upper.head<4>() << burn_max, coast_max, coast_max, su.anchors.start_mass;
  s.condition_lower = ds::Vec::Constant(1, kThrustMinN);
  s.condition_upper = ds::Vec::Constant(1, kThrustMaxN);
  s.variable_names = {"t_burn", "t_coast_initial", "t_coast_final", "m_f"};
  for (int i = 1; i <= kSegments; ++i)
    for (const char* c : {"ux_", "uy_", "uz_"}) s.variable_names.push_back(c + std::to_string(i));
  s.condition_names = {"thrust_max_N"};
  s.protocol_conditions = 1;
  s.objective_threshold = kObjectiveThreshold;
  // SLSQP verified 75% of uniform starts in the grid collection (Ipopt: 1-2 of 6, README), and
  // a minute bounds the slow ones (median 9.5 s).
  s.protocol_solver = "slsqp";
  s.protocol_time_limit = 60.0;
  s.sequence_offset = 4;  // t_burn, t_coast_initial, t_coast_final, m_f
  s.sequence_steps = kSegments;
  s.sequence_width = 3;
  return s;
}

class Cr3bpTask final : public ds::AutoDiffTask<Cr3bpTask>,
                        public ds::Rollout,
                        public ds::SceneView,
                        public ds::Diagnostics {
 public:
  using AutoDiffTask::constraints;
  using AutoDiffTask::objective;

  Cr3bpTask() : Cr3bpTask(build_setup()) {}

  explicit Cr3bpTask(Setup su)
      : AutoDiffTask(make_spec(su, kBurnMaxTU, kCoastMaxTU)), su_(std::move(su)) {
    options_ = ds::OptionSet({
        {"rtol",
         ds::OptionType::kDouble,
         "1e-9",
         "relative tolerance of the adaptive RK45 (atol = rtol / 100); 1e-9 changes h at the "
         "collected optima by at most 1.8e-7 against rtol 1e-13 (plugins/cr3bp/README.md)",
         {},
         1e-14,
         1e-4},
        {"integrator",
         ds::OptionType::kString,
         "adaptive",
         "adaptive: RK45 with step-size control at rtol (the task's definition); dp5: the same "
         "Dormand-Prince tableau with dp5_steps equal steps per thrust segment and "
         "dp5_coast_steps per coast (no step-size control); both with exact derivatives by "
         "chained per-piece sensitivities. fixed: classical RK4 with fixed_steps steps per piece "
         "(branch-free; what the LibTorch companion uses; derivatives by Jets)",
         {"adaptive", "dp5", "fixed"}},
        {"dp5_steps",
         ds::OptionType::kInt,
         "16",
         "Dormand-Prince steps per thrust segment of integrator=dp5",
         {},
         1,
         100000},
        {"dp5_coast_steps",
         ds::OptionType::kInt,
         "80",
         "Dormand-Prince steps per coast of integrator=dp5",
         {},
         1,
         100000},
        {"fixed_steps",
         ds::OptionType::kInt,
         "100",
         "RK4 steps per piece (coasts and thrust segments) of the fixed integrator and of the "
         "LibTorch companion",
         {},
         4,
         10000},
        {"t_burn_max",
         ds::OptionType::kDouble,
         std::to_string(kBurnMaxTU),
         "upper bound of t_burn [TU]",
         {},
         1e-3,
         100.0},
        {"t_coast_max",
         ds::OptionType::kDouble,
         std::to_string(kCoastMaxTU),
         "upper bound of both coast times [TU]",
         {},
         1e-3,
         100.0},
    });
  }

  void options_changed() override {
    generation_ = next_generation();
    const std::string integrator = options_.get_string("integrator");
    adaptive_ = integrator != "fixed";  // the record/replay path (adaptive or dp5)
    st_.fixed_steps = integrator == "dp5" ? static_cast<int>(options_.get_int("dp5_steps")) : 0;
    st_.fixed_coast_steps =
        integrator == "dp5" ? static_cast<int>(options_.get_int("dp5_coast_steps")) : 0;
    fixed_steps_ = static_cast<int>(options_.get_int("fixed_steps"));
    st_.rtol = options_.get_double("rtol");
    st_.atol = st_.rtol * 1e-2;
    spec_.upper[0] = options_.get_double("t_burn_max");
    spec_.upper[1] = spec_.upper[2] = options_.get_double("t_coast_max");
  }

  /// g and h. The adaptive integrator (the default) takes the double path of
  /// cr3bp_sensitivity.hpp (no derivative work); a value computed together with a Jacobian at
  /// the same x and y is served from a per-thread cache.
  void constraints(const ds::Vec& x, const ds::Vec& y, ds::Vec& g, ds::Vec& h) const override {
    if (!adaptive_) return AutoDiffTask::constraints(x, y, g, h);
    EvalCache& c = cache();
    if (!c.matches(generation_, x, y)) evaluate(x, y, false, c);
    g = c.g;
    h = c.h;
  }

  /// g, h and the exact Jacobian. Adaptive integrator: chained per-piece sensitivities
  /// (cr3bp_sensitivity.hpp); fixed integrator: the generic Jet path of ds::AutoDiffTask.
  void constraint_jacobian(const ds::Vec& x, const ds::Vec& y, ds::Vec& g, ds::Vec& h,
                           ds::RowMat& jac) const override {
    if (!adaptive_) return AutoDiffTask::constraint_jacobian(x, y, g, h, jac);
    EvalCache& c = cache();
    if (!c.matches(generation_, x, y) || !c.has_jac) evaluate(x, y, true, c);
    g = c.g;
    h = c.h;
    jac = c.jac;
  }

  /// H = sigma d2J + sum lambda_g d2g + sum lambda_h d2h, exact for the discrete map. Adaptive and
  /// dp5 integrators: the lambda_h part by per-piece second-order adjoints (cr3bp_hessian.hpp:
  /// one reverse sweep per piece with a 7-vector costate on Jets of the piece's 11 inputs); the g
  /// terms are 2 lambda_g on the diagonal of their u, J = -m_f is linear. Fixed integrator: the
  /// generic path.
  void lagrangian_hessian(const ds::Vec& x, const ds::Vec& y, double sigma, const ds::Vec& lambda_g,
                          const ds::Vec& lambda_h, ds::Mat& hess) const override {
    if (!adaptive_) return AutoDiffTask::lagrangian_hessian(x, y, sigma, lambda_g, lambda_h, hess);
    if (x.size() != kNumVariables || y.size() != 1 || lambda_g.size() != kNumInequalities ||
        lambda_h.size() != kNumEqualities)
      throw ds::InvalidInput(
          "cr3bp: lagrangian_hessian needs x (64), y (1), lambda_g (20) and lambda_h (7)");
    hess.setZero(kNumVariables, kNumVariables);
    add_midpoint_hessian(su_.anchors, su_.dyn, x.data(), y.data(), st_, lambda_h.data(), hess);
    for (int i = 0; i < kSegments; ++i)
      for (int j = 0; j < 3; ++j) hess(4 + 3 * i + j, 4 + 3 * i + j) += 2.0 * lambda_g[i];
    (void)sigma;  // J = -m_f: no second derivatives
    hess = 0.5 * (hess + hess.transpose()).eval();
  }

  /// The generic reference Hessian (forward over reverse Jets through the replayed steps).
  void reference_lagrangian_hessian(const ds::Vec& x, const ds::Vec& y, double sigma,
                                    const ds::Vec& lambda_g, const ds::Vec& lambda_h,
                                    ds::Mat& hess) const {
    AutoDiffTask::lagrangian_hessian(x, y, sigma, lambda_g, lambda_h, hess);
  }

  /// The generic reference: forward-mode Jets (16 variables a pass) through the same discrete
  /// map. Tests compare constraint_jacobian with it.
  void reference_constraint_jacobian(const ds::Vec& x, const ds::Vec& y, ds::Vec& g, ds::Vec& h,
                                     ds::RowMat& jac) const {
    AutoDiffTask::constraint_jacobian(x, y, g, h, jac);
  }

  template <typename T, typename P>
  T objective(const T* x, const P* /*y*/) const {
    return -x[3];
  }

  template <typename T, typename P>
  void constraints(const T* x, const P* y, T* g, T* h) const {
    constraints_impl(x, y, g, h, adaptive_, fixed_steps_);
  }

  /// The LibTorch companion's path (branch-free): always the fixed-step rollout.
  template <typename T, typename P>
  void batched_constraints(const T* x, const P* y, T* g, T* h) const {
    constraints_impl(x, y, g, h, false, fixed_steps_);
  }

  /// Fixed-step RK4 rollout of the same dynamics (steps_per_segment RK4 steps on every piece:
  /// both coasts and the 20 thrust segments). No branching on values: the CDM-loss path.
  template <typename T, typename P>
  void constraints_fixed_step(const T* x, const P* y, T* g, T* h, int steps_per_segment) const {
    constraints_impl(x, y, g, h, false, steps_per_segment);
  }

  /// {0.15 N} (the paper's unseen test condition); with count > 1 the 0.15 N condition first,
  /// then count - 1 values evenly spaced over [0.1, 1] N (both ends included).
  std::vector<ds::Vec> test_conditions(int count = 0) const override {
    if (count <= 0) count = spec_.protocol_conditions;
    std::vector<ds::Vec> out{ds::Vec::Constant(1, kTestThrustN)};
    for (int i = 0; i + 1 < count; ++i) {
      const double f = count == 2 ? 0.5 : static_cast<double>(i) / (count - 2);
      out.push_back(ds::Vec::Constant(1, kThrustMinN + f * (kThrustMaxN - kThrustMinN)));
    }
    return out;
  }

  /// The paper's collection grid: 12 thrust values evenly spaced over [0.1, 1] N.
  std::vector<ds::Vec> collection_conditions() const override {
    std::vector<ds::Vec> out;
    for (double t : training_grid()) out.push_back(ds::Vec::Constant(1, t));
    return out;
  }

  ds::Trajectory rollout(const ds::Vec& x, const ds::Vec& y) const override {
    ds::check_point(*this, x, "x given to rollout");
    check_condition(y);
    std::vector<Piece> pieces;
    State7<double> fw, bw;
    shoot(su_.anchors, su_.dyn, x.data(), y.data(), true, st_, 0, fw, bw, &pieces);
    // pieces: 0 initial coast, 1..10 forward segments, 11 final coast (anchor -> arrival,
    // backward), 12..21 segments 20..11 (backward). Output in physical time order.
    struct Row {
      double t;
      State7<double> s;
      double emph;
    };
    std::vector<Row> rows;
    double t0 = 0.0;
    auto add_forward = [&](const Piece& p, double emph) {
      for (std::size_t i = 0; i < p.x.size(); ++i)
        rows.push_back({t0 + p.s[i] * p.duration, p.x[i], emph});
      t0 += p.duration;
    };
    add_forward(pieces[0], 0.0);
    for (int i = 1; i <= kHalf; ++i) add_forward(pieces[static_cast<std::size_t>(i)], 1.0);
    auto add_backward = [&](const Piece& p, double emph) {
      const double d = -p.duration;  // positive
      for (std::size_t i = p.x.size(); i-- > 0;)
        rows.push_back({t0 + d - p.s[i] * d, p.x[i], emph});
      t0 += d;
    };
    for (std::size_t i = pieces.size() - 1; i >= 12; --i) add_backward(pieces[i], 1.0);
    add_backward(pieces[11], 0.0);
    ds::Trajectory tr;
    tr.state_names = {"x", "y", "z", "vx", "vy", "vz", "m"};
    tr.times.resize(static_cast<Eigen::Index>(rows.size()));
    tr.states.resize(static_cast<Eigen::Index>(rows.size()), 7);
    tr.emphasis.resize(static_cast<Eigen::Index>(rows.size()));
    for (std::size_t r = 0; r < rows.size(); ++r) {
      const auto i = static_cast<Eigen::Index>(r);
      tr.times[i] = r > 0 ? std::max(rows[r].t, tr.times[i - 1]) : rows[r].t;
      for (int c = 0; c < 7; ++c) tr.states(i, c) = rows[r].s[static_cast<std::size_t>(c)];
      tr.emphasis[i] = rows[r].emph;
    }
    tr.paths = {{"spacecraft", {0, 1, 2}}};
    return tr;
  }

  ds::Scene scene(const ds::Vec& y) const override {
    check_condition(y);
    const cr3bp::System sys = cr3bp::System::EarthMoon();
    ds::Scene sc;
    sc.dims = 3;
    sc.title = "cr3bp, max thrust " + std::to_string(y[0]) + " N";
    sc.axis_unit = "LU";
    sc.items.push_back(ds::SceneItem::sphere("Earth", "body", Eigen::Vector3d(-sys.mu, 0, 0),
                                             6378.137 / sys.lu_km));
    sc.items.push_back(ds::SceneItem::sphere("Moon", "body", Eigen::Vector3d(1.0 - sys.mu, 0, 0),
                                             cr3bp::kJplMoonRadiusKm / sys.lu_km));
    sc.items.push_back(ds::SceneItem::point("L1", "lagrange", cr3bp::lagrange_point(1, sys.mu)));
    auto poly = [&](const std::string& label, const std::string& role, const auto& states) {
      ds::Mat points(static_cast<Eigen::Index>(states.size()), 3);
      for (std::size_t i = 0; i < states.size(); ++i)
        for (int c = 0; c < 3; ++c) points(static_cast<Eigen::Index>(i), c) = states[i](c);
      sc.items.push_back(ds::SceneItem::polyline(label, role, std::move(points)));
    };
    poly("L1 halo (C = C_L1 - 0.02)", "orbit", su_.halo_states);
    poly("stable manifold arc", "manifold", su_.arc.x);
    poly("GTO spiral (1 N)", "start", su_.spiral);
    poly("start orbit (ballistic)", "start", su_.start_orbit);
    return sc;
  }

  std::map<std::string, double> diagnostics(const ds::Vec& x, const ds::Vec& y) const override {
    ds::check_point(*this, x, "x given to diagnostics");
    check_condition(y);
    const cr3bp::System sys = cr3bp::System::EarthMoon();
    State7<double> fw, bw;
    std::vector<Piece> pieces;
    shoot(su_.anchors, su_.dyn, x.data(), y.data(), true, st_, 0, fw, bw, &pieces);
    double steps = 0.0;
    for (const Piece& p : pieces) steps += static_cast<double>(p.s.size() - 1);
    const double dr = std::sqrt(sq(fw[0] - bw[0]) + sq(fw[1] - bw[1]) + sq(fw[2] - bw[2]));
    const double dv = std::sqrt(sq(fw[3] - bw[3]) + sq(fw[4] - bw[4]) + sq(fw[5] - bw[5]));
    double max_throttle = 0.0;
    for (int i = 0; i < kSegments; ++i)
      max_throttle =
          std::max(max_throttle, std::sqrt(sq(x[4 + 3 * i]) + sq(x[5 + 3 * i]) + sq(x[6 + 3 * i])));
    return {{"midpoint_position_km", dr * sys.lu_km},
            {"midpoint_velocity_mps", dv * sys.vu_kms() * 1e3},
            {"midpoint_mass_kg", std::abs(fw[6] - bw[6]) * kInitialMassKg},
            {"fuel_used_kg", (su_.anchors.start_mass - x[3]) * kInitialMassKg},
            {"final_mass_kg", x[3] * kInitialMassKg},
            {"transfer_time_days", sys.time_to_days(x[0] + x[1] + x[2])},
            {"burn_time_days", sys.time_to_days(x[0])},
            {"max_throttle", max_throttle},
            {"integration_steps", steps}};
  }

  const Setup& setup() const { return su_; }

 private:
  static double sq(double v) { return v * v; }

  /// The last evaluation of this thread: values and, when has_jac, the Jacobian at (x, y) for
  /// the task instance and option setting `generation`.
  struct EvalCache {
    std::uint64_t generation = 0;
    ds::Vec x, y, g, h;
    bool has_jac = false;
    ds::RowMat jac;
    bool matches(std::uint64_t gen, const ds::Vec& xq, const ds::Vec& yq) const {
      return gen == generation && xq.size() == x.size() && yq.size() == y.size() &&
             std::memcmp(xq.data(), x.data(), sizeof(double) * x.size()) == 0 &&
             std::memcmp(yq.data(), y.data(), sizeof(double) * y.size()) == 0;
    }
  };
  static EvalCache& cache() {
    thread_local EvalCache c;
    return c;
  }
  /// A number unique to every task instance and option setting (the cache key).
  static std::uint64_t next_generation() {
    static std::atomic<std::uint64_t> counter{0};
    return ++counter;
  }

  // flatten: the double path inlined whole (the Jet instantiations of this translation unit
  // otherwise spend GCC's inline budget and leave its small kernels as calls).
  [[gnu::flatten]] void evaluate(const ds::Vec& x, const ds::Vec& y, bool with_jac,
                                 EvalCache& c) const {
    if (x.size() != kNumVariables || y.size() != 1)
      throw ds::InvalidInput("cr3bp: x must have " + std::to_string(kNumVariables) +
                             " entries and y 1 (got " + std::to_string(x.size()) + " and " +
                             std::to_string(y.size()) + ")");
    c.generation = 0;  // invalid until complete (an exception leaves no stale entry)
    c.g.resize(kNumInequalities);
    c.h.resize(kNumEqualities);
    for (int i = 0; i < kSegments; ++i) {
      const double* u = x.data() + 4 + 3 * i;
      c.g[i] = u[0] * u[0] + u[1] * u[1] + u[2] * u[2] - 1.0;
    }
    State7<double> fw, bw;
    c.has_jac = with_jac;
    if (with_jac) {
      MidpointJacobian<> dfw, dbw;
      shoot_with_jacobian(su_.anchors, su_.dyn, x.data(), y.data(), st_, fw, bw, &dfw, &dbw);
      c.jac.setZero(kNumInequalities + kNumEqualities, kNumVariables);
      for (int i = 0; i < kSegments; ++i)
        for (int j = 0; j < 3; ++j) c.jac(i, 4 + 3 * i + j) = 2.0 * x[4 + 3 * i + j];
      for (int r = 0; r < 7; ++r)
        for (int col = 0; col < kNumVariables; ++col)
          c.jac(kNumInequalities + r, col) = dfw[r][col] - dbw[r][col];
    } else {
      shoot_with_jacobian(su_.anchors, su_.dyn, x.data(), y.data(), st_, fw, bw, nullptr, nullptr);
    }
    for (int i = 0; i < 7; ++i) c.h[i] = fw[i] - bw[i];
    c.x = x;
    c.y = y;
    c.generation = generation_;
  }

  template <typename T, typename P>
  void constraints_impl(const T* x, const P* y, T* g, T* h, bool adaptive, int steps) const {
    for (int i = 0; i < kSegments; ++i) {
      const T* u = x + 4 + 3 * i;
      g[i] = u[0] * u[0] + u[1] * u[1] + u[2] * u[2] - 1.0;
    }
    State7<T> fw, bw;
    shoot(su_.anchors, su_.dyn, x, y, adaptive, st_, steps, fw, bw);
    for (int i = 0; i < 7; ++i)
      h[i] = fw[static_cast<std::size_t>(i)] - bw[static_cast<std::size_t>(i)];
  }

  Setup su_;
  std::uint64_t generation_ = next_generation();
  AdaptiveSettings st_;
  bool adaptive_ = true;
  int fixed_steps_ = 100;
};

}  // namespace

DS_TASK_PLUGIN(Cr3bpTask, "cr3bp",
               "Minimum-fuel low-thrust Earth-Moon CR3BP transfer from a GTO spiral to an L1 halo "
               "stable manifold (64 variables, y = max thrust [N])")
