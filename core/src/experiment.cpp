#include "diffusolve/experiment.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

namespace ds {

ExperimentPlan plan_experiment(const Task& task, Generator& generator,
                               const ExperimentRequest& req) {
  if (req.conditions.empty()) throw InvalidInput("no conditions to run (expected at least one)");
  if (req.samples < 1)
    throw InvalidInput("samples is " + std::to_string(req.samples) + ", expected at least 1");
  for (const Vec& y : req.conditions) task.check_condition(y);
  generator.prepare(task);

  const int nc = static_cast<int>(req.conditions.size());
  ExperimentPlan plan;
  for (int c = 0; c < nc; ++c) {
    const int count = req.samples / nc + (c < req.samples % nc ? 1 : 0);
    if (count == 0) continue;
    const auto t0 = std::chrono::steady_clock::now();
    Mat guesses = generator.generate(task, req.conditions[c], count, derive_seed(req.seed, c));
    const double per_sample =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / count;
    if (guesses.rows() != count || guesses.cols() != task.num_variables())
      throw InvalidInput("generator '" + generator.name() + "' returned a " +
                         std::to_string(guesses.rows()) + "x" + std::to_string(guesses.cols()) +
                         " matrix, expected " + std::to_string(count) + "x" +
                         std::to_string(task.num_variables()));
    for (int s = 0; s < count; ++s) {
      Job j;
      j.index = static_cast<int>(plan.jobs.size());
      j.condition = c;
      j.y = req.conditions[c];
      j.x0 = guesses.row(s).transpose();
      ExperimentRecord rec;
      rec.index = j.index;
      rec.condition = c;
      rec.sample = s;
      rec.sample_time_s = per_sample;
      rec.y = j.y;
      rec.x0 = j.x0;
      plan.records.push_back(std::move(rec));
      plan.jobs.push_back(std::move(j));
      plan.hints.push_back(generator.hint_of_row(count, s));
    }
  }
  plan.context = req.context;
  plan.context.hint = generator.hint();
  return plan;
}

JobResult run_job(const Task& task, const Solver& solver, const Job& j, const SolveContext& ctx,
                  const ExperimentRequest& req) {
  if (req.solve) return solve_job(task, solver, j, ctx, req.verify);
  JobResult r;
  r.index = j.index;
  r.result.status = SolveStatus::kNotSolved;
  r.result.x = j.x0;
  try {
    r.raw = verify(task, j.y, j.x0, req.verify);
  } catch (const std::exception& e) {
    r.raw.max_violation = r.raw.violation = std::numeric_limits<double>::quiet_NaN();
    r.error = std::string("verifying the initial guess: ") + e.what();
  }
  r.final = r.raw;
  return r;
}

ExperimentResult run_experiment(const Task& task, Generator& generator, const Solver& solver,
                                const ExperimentRequest& req, const ProgressFn& progress,
                                const RecordFn& on_record) {
  const auto t_start = std::chrono::steady_clock::now();
  ExperimentPlan plan = plan_experiment(task, generator, req);
  ExperimentResult out;
  out.records = std::move(plan.records);
  WorkerPool pool([&](const Job& j) { return run_job(task, solver, j, plan.context_of(j), req); },
                  req.pool);
  int successes = 0;
  pool.run(plan.jobs, [&](const JobResult& r, std::size_t done) {
    ExperimentRecord& rec = out.records.at(static_cast<std::size_t>(r.index));
    rec.job = r;
    rec.success = is_success(r.result.status, r.final);
    if (rec.success) ++successes;
    if (on_record) on_record(rec);
    if (progress) progress(done, plan.jobs.size(), successes);
  });
  const VendiKernel kernel = vendi_kernel(task.lower_bounds(), task.upper_bounds());
  out.summary = summarise(
      out.records, req.conditions,
      solution_metric(task.lower_bounds(), task.upper_bounds(), req.distinct_tol), &kernel);
  out.summary.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return out;
}

namespace {

/// An unsuccessful solve counted under its status and cause (failures keep first-seen order).
void count_failure(ExperimentSummary& s, const ExperimentRecord& r) {
  if (r.job.result.status == SolveStatus::kNotSolved) return;
  std::string cause = !r.job.error.empty() ? r.job.error : r.job.result.solver_message;
  if (cause.empty() && r.job.result.status == SolveStatus::kConverged)
    cause = "converged, but the point failed verification";
  if (cause.size() > 160) cause = cause.substr(0, 157) + "...";
  const std::string status(to_string(r.job.result.status));
  auto it = std::find_if(s.failures.begin(), s.failures.end(), [&](const FailureCause& f) {
    return f.status == status && f.cause == cause;
  });
  if (it == s.failures.end())
    s.failures.push_back({status, cause, 1, r.index});
  else
    ++it->count;
}

/// One condition's samples, successes, best J, Vendi of the samples and of the distinct
/// solutions.
ConditionSummary summarise_condition(int c, const Vec& y,
                                     const std::vector<const ExperimentRecord*>& rs,
                                     const SolutionMetric& same, const VendiKernel& vk) {
  ConditionSummary cs;
  cs.condition = c;
  cs.y = y;
  cs.samples = static_cast<int>(rs.size());
  cs.best_objective = std::numeric_limits<double>::quiet_NaN();
  if (rs.empty()) return cs;
  const int n = static_cast<int>(rs.front()->x0.size());
  Mat samples(cs.samples, n);
  std::vector<Vec> sols;
  for (int i = 0; i < cs.samples; ++i) {
    samples.row(i) = rs[i]->x0.transpose();
    if (rs[i]->success) {
      sols.push_back(rs[i]->job.result.x);
      const double obj = rs[i]->job.final.objective;
      if (std::isnan(cs.best_objective) || obj < cs.best_objective) cs.best_objective = obj;
    }
  }
  cs.successes = static_cast<int>(sols.size());
  cs.vendi_samples = vendi_score(samples, vk);
  if (!sols.empty()) {
    Mat sm(static_cast<Eigen::Index>(sols.size()), n);
    for (std::size_t i = 0; i < sols.size(); ++i)
      sm.row(static_cast<Eigen::Index>(i)) = sols[i].transpose();
    const Mat distinct = distinct_rows(sm, same);
    cs.distinct_solutions = static_cast<int>(distinct.rows());
    cs.vendi_solutions = vendi_score(distinct, vk);
  }
  return cs;
}

}  // namespace

ExperimentSummary summarise(const std::vector<ExperimentRecord>& records,
                            const std::vector<Vec>& conditions, const SolutionMetric& same,
                            const VendiKernel* kernel) {
  const VendiKernel unit;
  const VendiKernel& vk = kernel ? *kernel : unit;
  ExperimentSummary s;
  s.samples = static_cast<int>(records.size());
  s.best_objective = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> times, solve_times, iters, raw_v;
  int raw_feasible = 0, raw_count = 0;
  const int nc = static_cast<int>(conditions.size());
  std::vector<std::vector<const ExperimentRecord*>> by_condition(nc);
  for (const auto& r : records) {
    if (r.condition >= 0 && r.condition < nc) by_condition[r.condition].push_back(&r);
    s.sampling_time_s += r.sample_time_s;
    ++s.status_counts[std::string(to_string(r.job.result.status))];
    if (r.job.result.status == SolveStatus::kConverged && !r.job.final.feasible)
      ++s.converged_infeasible;
    if (!std::isnan(r.job.raw.violation)) {  // NaN: the worker died before verifying x0
      raw_v.push_back(r.job.raw.violation);
      ++raw_count;
      if (r.job.raw.feasible) ++raw_feasible;
    }
    if (!r.success) {
      count_failure(s, r);
      continue;
    }
    ++s.successes;
    times.push_back(r.sample_time_s + r.job.result.wall_time_s);
    solve_times.push_back(r.job.result.wall_time_s);
    iters.push_back(r.job.result.iterations);
    if (std::isnan(s.best_objective) || r.job.final.objective < s.best_objective)
      s.best_objective = r.job.final.objective;
  }
  std::stable_sort(s.failures.begin(), s.failures.end(),
                   [](const FailureCause& a, const FailureCause& b) { return a.count > b.count; });
  s.feasible_optimal_ratio = s.samples ? static_cast<double>(s.successes) / s.samples : 0.0;
  s.time_s = describe(times);
  s.solve_time_s = describe(solve_times);
  s.iterations = describe(iters);
  s.violation_raw = describe(raw_v);
  s.feasible_ratio_raw = raw_count ? static_cast<double>(raw_feasible) / raw_count : 0.0;
  double vs_sum = 0, vsol_sum = 0;
  int vs_n = 0, vsol_n = 0;
  for (int c = 0; c < nc; ++c) {
    s.conditions.push_back(summarise_condition(c, conditions[c], by_condition[c], same, vk));
    const ConditionSummary& cs = s.conditions.back();
    if (cs.samples == 0) continue;
    vs_sum += cs.vendi_samples, ++vs_n;
    if (cs.successes > 0) vsol_sum += cs.vendi_solutions, ++vsol_n;
  }
  s.vendi_samples = vs_n ? vs_sum / vs_n : 0.0;
  s.vendi_solutions = vsol_n ? vsol_sum / vsol_n : 0.0;
  return s;
}

}  // namespace ds
