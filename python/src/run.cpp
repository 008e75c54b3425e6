// diffusolve.run's engine (_core._run; the Python wrapper is diffusolve/_run.py): the run of
// ds::run (experiment/src/run.cpp) -- the task's protocol conditions, time limit and solver,
// generation in this process (plan_experiment), solves in forked worker processes (WorkerPool),
// records streamed to OUT/records.jsonl, OUT/summary.json -- with a Python callable as a
// generator and Ctrl-C cancelling the pool while keeping the records done.
#include <atomic>
#include <chrono>
#include <csignal>
#include <optional>

#include "blas.hpp"
#include "common.hpp"
#include "diffusolve/experiment.hpp"
#include "diffusolve/experiment/mixture.hpp"
#include "diffusolve/experiment/records.hpp"
#include "diffusolve/experiment/run.hpp"
#include "diffusolve/files.hpp"
#include "diffusolve/pipeline.hpp"
#include "diffusolve/provenance.hpp"

using nlohmann::json;

namespace dspy {

namespace {

/// A Python callable gen(y, count, seed) -> (count, n) array as a generator. generate() runs in
/// the calling (main) process, as every generator's does, with the GIL taken for the call; the
/// pipeline times it around the call, as it times a plugin's.
class PyGenerator final : public ds::Generator {
 public:
  PyGenerator(py::object fn, std::string name, ds::StartHint hint, std::string provenance)
      : fn_(std::move(fn)),
        name_(std::move(name)),
        hint_(hint),
        provenance_(std::move(provenance)) {}
  ~PyGenerator() override {
    py::gil_scoped_acquire gil;
    fn_ = py::object();
  }
  std::string name() const override { return name_; }
  ds::StartHint hint() const override { return hint_; }
  std::string provenance() const override { return provenance_; }

  ds::Mat generate(const ds::Task& task, const ds::Vec& y, int count, std::uint64_t seed) override {
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() != 0) throw py::error_already_set();  // Ctrl-C between calls
    const std::string call = "generator '" + name_ + "' called with y = " + vec_text(y) +
                             ", count = " + std::to_string(count) +
                             ", seed = " + std::to_string(seed);
    py::object out;
    try {
      out = fn_(to_array(y), count, seed);
    } catch (py::error_already_set& e) {
      if (py::hasattr(e.value(), "add_note")) e.value().attr("add_note")("(in " + call + ")");
      throw;
    }
    const Eigen::Index n = task.num_variables();
    auto arr = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(out);
    if (!arr)
      throw ds::InvalidInput(call + " returned a " +
                             py::str(out.get_type().attr("__name__")).cast<std::string>() +
                             ", expected an array of shape (" + std::to_string(count) + ", " +
                             std::to_string(n) + ")");
    if (arr.ndim() != 2 || arr.shape(0) != count || arr.shape(1) != n) {
      std::string shape = "(";
      for (py::ssize_t i = 0; i < arr.ndim(); ++i)
        shape += (i ? ", " : "") + std::to_string(arr.shape(i)) + (arr.ndim() == 1 ? "," : "");
      throw ds::InvalidInput(call + " returned an array of shape " + shape + "), expected (" +
                             std::to_string(count) + ", " + std::to_string(n) + ") (task '" +
                             task.name() + "': n = " + std::to_string(n) + ")");
    }
    const Eigen::Map<const ds::RowMat> m(arr.data(), count, n);
    for (Eigen::Index r = 0; r < m.rows(); ++r)
      for (Eigen::Index c = 0; c < m.cols(); ++c)
        if (!std::isfinite(m(r, c)))
          throw ds::InvalidInput(call + " returned " + ds::format_number(m(r, c)) + " at row " +
                                 std::to_string(r) + ", column " + std::to_string(c) +
                                 " (guesses must be finite)");
    return m;
  }

 private:
  py::object fn_;
  std::string name_;
  ds::StartHint hint_;
  std::string provenance_;
};

/// Set by the SIGINT handler of a run in the main thread; read by its WorkerPool (cancel).
std::atomic<bool> g_interrupted{false};
struct sigaction g_previous_sigint {};

extern "C" void on_sigint(int sig, siginfo_t* info, void* context) {
  const struct sigaction& prev = g_previous_sigint;
  if (!(prev.sa_flags & SA_SIGINFO) && prev.sa_handler == SIG_IGN) return;
  if (!(prev.sa_flags & SA_SIGINFO) && prev.sa_handler == SIG_DFL) {
    ::signal(sig, SIG_DFL);  // no Python handler: die of it, as without the run
    ::raise(sig);
    return;
  }
  g_interrupted.store(true);
  // Python's own handler too: it trips its flag, so KeyboardInterrupt (or the user's handler)
  // follows once the run returns to Python.
  if (prev.sa_flags & SA_SIGINFO)
    prev.sa_sigaction(sig, info, context);
  else
    prev.sa_handler(sig);
}

/// While it lives (a run in the main thread): SIGINT cancels the pool, then reaches Python.
class SigintGuard {
 public:
  explicit SigintGuard(bool active) : active_(active) {
    if (!active_) return;
    g_interrupted.store(false);
    struct sigaction sa {};
    sa.sa_sigaction = on_sigint;
    sa.sa_flags = SA_SIGINFO | SA_ONSTACK;
    sigemptyset(&sa.sa_mask);
    ::sigaction(SIGINT, &sa, &g_previous_sigint);
  }
  ~SigintGuard() {
    if (active_) ::sigaction(SIGINT, &g_previous_sigint, nullptr);
  }
  SigintGuard(const SigintGuard&) = delete;
  SigintGuard& operator=(const SigintGuard&) = delete;

 private:
  bool active_;
};

bool in_main_thread() {
  py::module_ threading = py::module_::import("threading");
  return threading.attr("current_thread")().is(threading.attr("main_thread")());
}

}  // namespace

void bind_run(py::module_& m) {
  m.def(
      "_run",
      [](const py::object& task_or_name, const py::object& generator, int samples,
         std::uint64_t seed, const py::object& conditions, int test_conditions,
         const py::object& solver, const py::dict& solver_options,
         const py::dict& generator_options, int jobs, double time_limit, double hard_timeout,
         double feas_tol, bool raw_only, bool in_process, const std::string& out_dir,
         bool save_trajectories, const py::object& progress, const std::string& name,
         const std::string& hint, const std::string& source, const std::string& provenance,
         const std::string& command) {
        const std::shared_ptr<TaskHandle> th = task_from(task_or_name);
        ds::RunSettings s;
        s.samples = samples;
        s.seed = seed;
        s.test_conditions = test_conditions;
        if (time_limit >= 0) s.time_limit_s = time_limit;
        if (hard_timeout >= 0) s.hard_timeout_s = hard_timeout;
        s.feas_tol = feas_tol;
        s.workers = jobs;
        s.in_process = in_process;
        s.solve = !raw_only;
        s.out_dir = out_dir;
        s.save_trajectories = save_trajectories;
        s.command_line = command;
        ds::check(s);

        ds::Plugins p;
        p.task = th->task;
        p.task_info = th->info;
        const ds::Task& task = *p.task;
        const ds::TaskSpec& spec = task.spec();
        if (!conditions.is_none()) {
          const ds::Mat c = to_mat(conditions, task.num_conditions(), "conditions");
          if (c.rows() == 0) throw ds::InvalidInput("conditions: expected at least one row");
          for (Eigen::Index i = 0; i < c.rows(); ++i) {
            ds::Vec y = c.row(i).transpose();
            try {
              task.check_condition(y);
            } catch (const ds::InvalidInput& e) {
              throw ds::InvalidInput("conditions[" + std::to_string(i) + "]: " + e.what());
            }
            s.conditions.push_back(std::move(y));
          }
        }
        // The solver as ds::load_plugins chooses it: not named, the task's protocol solver with
        // its protocol options.
        const bool protocol = solver.is_none();
        p.solver = ds::load_solver(
            protocol ? ds::protocol_solver(spec) : py::str(solver).cast<std::string>(),
            &p.solver_info);
        if (protocol)
          ds::apply_options(*p.solver, spec.protocol_solver_options,
                            "task '" + spec.name + "': protocol solver option");
        ds::apply_options(*p.solver, option_assignments(solver_options), "solver option");

        const bool callable = !py::isinstance<py::str>(generator);
        if (!callable) {
          const std::string g = generator.cast<std::string>();
          if (ds::is_mixture_spec(g)) {
            auto mix = std::make_shared<ds::MixtureGenerator>(g);
            p.generator_info.kind = DS_PLUGIN_GENERATOR;
            p.generator_info.name = mix->name();
            p.generator_info.description = "a mixture of generators";
            for (const auto& c : mix->components())
              p.generator_info.path += (p.generator_info.path.empty() ? "" : ",") + c.info.path;
            p.generator = std::move(mix);
          } else {
            p.generator = ds::load_generator(g, &p.generator_info);
          }
          ds::apply_options(*p.generator, option_assignments(generator_options),
                            "generator option");
        } else {
          if (!PyCallable_Check(generator.ptr()))
            throw py::type_error(
                "generator: expected a plugin name or a callable gen(y, count, "
                "seed), got a " +
                py::str(generator.get_type().attr("__name__")).cast<std::string>());
          if (!generator_options.empty())
            throw ds::InvalidInput(
                "generator_options are a plugin's; a callable generator takes none");
          if (hint != "none" && hint != "near_optimal")
            throw ds::InvalidInput("hint '" + hint + "', expected none or near_optimal");
          p.generator = std::make_shared<PyGenerator>(
              generator, name,
              hint == "near_optimal" ? ds::StartHint::kNearOptimal : ds::StartHint::kUnknown,
              provenance);
          p.generator_info.kind = DS_PLUGIN_GENERATOR;
          p.generator_info.name = name;
          p.generator_info.description = "a Python callable";
          p.generator_info.path = source;
        }

        // ds::run, with a cancel flag for the pool.
        ds::RunOutcome out;
        ds::ExperimentRequest req = ds::run_request(task, s, out);
        const bool main_thread = in_main_thread();
        std::atomic<bool> stop{false};
        std::atomic<bool>* cancel = main_thread ? &g_interrupted : &stop;
        req.pool.cancel = cancel;

        std::optional<py::error_already_set> pending;  // Ctrl-C, or the progress callback raised
        std::vector<char> done;
        bool interrupted = false;
        {
          py::gil_scoped_release release;
          const auto t_start = std::chrono::steady_clock::now();
          std::optional<ds::RecordWriter> writer;
          if (!s.out_dir.empty()) {
            ds::make_output_dir(s.out_dir);
            out.records_path = s.out_dir + "/records.jsonl";
            writer.emplace(out.records_path, ds::RecordFormat::kJsonl);
          }
          ds::ExperimentPlan plan = ds::plan_experiment(task, *p.generator, req);
          out.result.records = std::move(plan.records);
          done.assign(out.result.records.size(), 0);
          {
            py::gil_scoped_acquire gil;  // a Ctrl-C during a plugin's generation
            if (PyErr_CheckSignals() != 0) pending.emplace();
          }
          if (!pending) {
            const SigintGuard guard(main_thread);
            std::optional<SolveBlasThreads> blas;  // in-process solves: here, while they run
            if (req.pool.in_process) blas.emplace();
            ds::WorkerPool pool(
                [&](const ds::Job& j) {
                  if (!req.pool.in_process) blas_threads_in_worker();
                  return ds::run_job(task, *p.solver, j, plan.context_of(j), req);
                },
                req.pool);
            int successes = 0;
            pool.run(plan.jobs, [&](const ds::JobResult& r, std::size_t n_done) {
              const auto i = static_cast<std::size_t>(r.index);
              ds::ExperimentRecord& rec = out.result.records.at(i);
              rec.job = r;
              rec.success = ds::is_success(r.result.status, r.final);
              done[i] = 1;
              if (rec.success) ++successes;
              if (writer) writer->write(rec);
              py::gil_scoped_acquire gil;
              if (pending) return;
              if (PyErr_CheckSignals() != 0) {
                pending.emplace();
                cancel->store(true);
                return;
              }
              if (!progress.is_none()) {
                try {
                  progress(n_done, plan.jobs.size(), successes);
                } catch (py::error_already_set& e) {
                  pending.emplace(std::move(e));
                  cancel->store(true);
                }
              }
            });
          }
          interrupted = cancel->load() || pending.has_value();
          if (writer) writer->close();
          std::vector<ds::ExperimentRecord> kept;
          for (std::size_t i = 0; i < done.size(); ++i)
            if (done[i]) kept.push_back(std::move(out.result.records[i]));
          out.result.records = std::move(kept);
          const ds::VendiKernel kernel = ds::vendi_kernel(task.lower_bounds(), task.upper_bounds());
          out.result.summary = ds::summarise(
              out.result.records, req.conditions,
              ds::solution_metric(task.lower_bounds(), task.upper_bounds(), req.distinct_tol),
              &kernel);
          out.result.summary.wall_time_s =
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
        }
        // A SIGINT that Python has not seen as an exception yet (its handler was chained).
        if (interrupted && !pending && PyErr_CheckSignals() != 0) pending.emplace();

        out.interrupted = interrupted;
        ds::finish_run(p, s, req, out);
        json records = json::array();
        for (const ds::ExperimentRecord& r : out.result.records)
          records.push_back(ds::record_json(r));
        py::dict result;
        result["summary"] = out.summary.dump();
        result["records"] = records.dump();
        result["records_path"] = out.records_path;
        result["interrupted"] = interrupted;
        result["workers"] = out.workers;
        result["error"] = pending ? pending->value() : py::none();
        return result;
      },
      py::arg("task"), py::arg("generator"), py::arg("samples"), py::arg("seed"),
      py::arg("conditions"), py::arg("test_conditions"), py::arg("solver"),
      py::arg("solver_options"), py::arg("generator_options"), py::arg("jobs"),
      py::arg("time_limit"), py::arg("hard_timeout"), py::arg("feas_tol"), py::arg("raw_only"),
      py::arg("in_process"), py::arg("out"), py::arg("save_trajectories"), py::arg("progress"),
      py::arg("name"), py::arg("hint"), py::arg("source"), py::arg("provenance"),
      py::arg("command"),
      "The engine of diffusolve.run (use that): returns a dict with the summary and records as "
      "JSON text, interrupted, and the exception that stopped the run (error).");
}

}  // namespace dspy
