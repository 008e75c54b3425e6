// diffusolve/solver.hpp — the abstract NLP solver that refines an initial guess into a KKT point.
//
// A configured solver (options set) serves many solves: all per-solve state lives inside
// solve(), so solve() is const. Whether two solves may run concurrently in threads is declared
// by thread_safe() (Ipopt 3.11 + MUMPS may not: the pipeline runs solves in worker processes).
// Expected outcomes (infeasible, iteration limit, ...) are statuses, never exceptions.
//
// Example:
//   ds::SolveContext ctx;
//   ctx.time_limit_s = 5.0;
//   ds::SolveResult r = solver.solve(task, y, x0, ctx);
//   std::cout << ds::to_string(r.status) << " J=" << r.objective << "\n";
#pragma once

#include <string>

#include "diffusolve/options.hpp"
#include "diffusolve/task.hpp"
#include "diffusolve/types.hpp"

namespace ds {

class Solver : public Configurable {
 public:
  ~Solver() override = default;
  virtual std::string name() const = 0;
  /// Solves P_y from x0 (size n, clipped to the box by the solver if outside).
  virtual SolveResult solve(const Task& task, const Vec& y, const Vec& x0,
                            const SolveContext& ctx) const = 0;
  /// True when concurrent solve() calls from several threads are safe.
  virtual bool thread_safe() const { return false; }
};

}  // namespace ds
