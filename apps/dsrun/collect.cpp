// dsrun collect — multi-start data collection (the paper's first stage) into an HDF5 dataset.
//
// Work: C conditions x M guesses; attempt `job` = c * M + g solves guess g of condition c, where
// the guesses of condition c are generator.generate(task, y_c, M, derive_seed(seed, c)) and the
// sampled conditions come from Rng(derive_seed(seed, kConditionStream)). Everything is a
// function of the arguments, so any subset of the jobs can run anywhere (shards, MPI ranks,
// resumed runs) and the union equals a one-process run.
//
// Nothing is lost: each completed attempt is appended to FILE.journal (one framed write, CRC)
// before anything else happens; every --checkpoint seconds the journal is folded into FILE
// (atomic rename) and reset. Running the same command again reads FILE and the journal, skips
// every recorded job and continues. A different command on the same FILE is refused.
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <map>
#include <set>
#include <unordered_set>

#include "commands.hpp"
#include "diffusolve/dataset.hpp"
#include "diffusolve/journal.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/pipeline.hpp"
#include "diffusolve/provenance.hpp"
#include "mpi_env.hpp"
#include "progress.hpp"

using nlohmann::json;

namespace dsrun {
namespace {

constexpr std::uint64_t kConditionStream = 0xC0D17105ull;

std::atomic<bool> g_stop{false};
extern "C" void on_stop_signal(int) {
  g_stop.store(true);
}

struct Shard {
  int index = 0, count = 1;
};

Shard parse_shard(const std::string& s) {
  if (s.empty()) return {};
  const auto slash = s.find('/');
  Shard sh;
  try {
    if (slash == std::string::npos) throw std::invalid_argument("no slash");
    std::size_t p1 = 0, p2 = 0;
    sh.index = std::stoi(s.substr(0, slash), &p1);
    sh.count = std::stoi(s.substr(slash + 1), &p2);
    if (p1 != slash || p2 != s.size() - slash - 1) throw std::invalid_argument("trailing");
  } catch (const std::exception&) {
    throw ds::InvalidInput("--shard " + s + ": expected i/N with 0 <= i < N, e.g. 3/16");
  }
  if (sh.count < 1 || sh.index < 0 || sh.index >= sh.count)
    throw ds::InvalidInput("--shard " + s + ": expected i/N with 0 <= i < N, e.g. 3/16");
  return sh;
}

std::string fmt17(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

struct SignalGuard {
  struct sigaction old_int {
  }, old_term{}, old_hup{};
  SignalGuard() {
    g_stop.store(false);
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    ::sigaction(SIGINT, &sa, &old_int);
    ::sigaction(SIGTERM, &sa, &old_term);
    ::sigaction(SIGHUP, &sa, &old_hup);
  }
  ~SignalGuard() {
    ::sigaction(SIGINT, &old_int, nullptr);
    ::sigaction(SIGTERM, &old_term, nullptr);
    ::sigaction(SIGHUP, &old_hup, nullptr);
  }
};

struct MpiGuard {
  Mpi m;
  ~MpiGuard() { mpi_stop(m); }
};

bool file_exists(const std::string& p) {
  std::error_code ec;
  return std::filesystem::exists(p, ec);
}

// FILE.rank<r>-of-<R> files beside FILE (or their journals).
std::vector<std::string> rank_files(const std::string& out, bool journals) {
  namespace fs = std::filesystem;
  std::vector<std::string> found;
  const fs::path p(out);
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  const std::string prefix = p.filename().string() + ".rank";
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    const bool journal = name.size() > 8 && name.compare(name.size() - 8, 8, ".journal") == 0;
    if (name.rfind(prefix, 0) == 0 && journal == journals &&
        name.find(".tmp-") == std::string::npos && name.find("-of-") != std::string::npos)
      found.push_back(e.path().string());
  }
  std::sort(found.begin(), found.end());
  return found;
}

std::string rank_file(const std::string& out, const Mpi& m) {
  return out + ".rank" + std::to_string(m.rank) + "-of-" + std::to_string(m.size);
}

}  // namespace

int cmd_collect(const Args& a, const std::string& command_line) {
  if (a.task.empty()) throw ds::InvalidInput("dsrun collect needs --task (a path or a name)");
  if (a.out.empty())
    throw ds::InvalidInput("dsrun collect needs --out FILE (the HDF5 dataset, e.g. two_car.h5)");
  if (a.guesses < 1)
    throw ds::InvalidInput("--guesses " + std::to_string(a.guesses) +
                           ": expected at least 1 guess per condition");
  if (!(a.checkpoint_s > 0))
    throw ds::InvalidInput("--checkpoint: expected a positive number of seconds");
  check_run_flags(a);
  const int modes = (a.conditions > 0) + (!a.condition.empty()) + (a.grid ? 1 : 0);
  if (a.conditions < 0)
    throw ds::InvalidInput("--conditions " + std::to_string(a.conditions) + ": expected >= 1");
  if (modes != 1)
    throw ds::InvalidInput(
        "dsrun collect needs exactly one of --conditions N (sampled), --condition Y "
        "(repeatable) or --grid (the task's collection grid)");
  const Shard user_shard = parse_shard(a.shard);

  MpiGuard mg;
  mg.m = mpi_start();
  const Mpi& mpi = mg.m;
  const bool root = mpi.rank == 0;
  const bool show = !a.quiet && root;

  const dsrun::Loaded loaded = dsrun::load_plugins(a);
  const auto& task = loaded.task;
  const auto& solver = loaded.solver;
  const auto& generator = loaded.generator;
  const ds::PluginDescription &sd = loaded.solver_info, &gd = loaded.generator_info;
  generator->prepare(*task);
  const int n = task->num_variables();

  std::vector<ds::Vec> conditions;
  if (!a.condition.empty()) {
    conditions = explicit_conditions(a.condition, *task);
  } else if (a.grid) {
    conditions = task->collection_conditions();
    if (conditions.empty())
      throw ds::InvalidInput("--grid: task '" + task->name() +
                             "' has no collection grid; use --conditions N");
  } else {
    ds::Rng rng(ds::derive_seed(a.seed, kConditionStream));
    for (int c = 0; c < a.conditions; ++c) conditions.push_back(task->sample_condition(rng));
  }
  const auto nc = static_cast<std::uint64_t>(conditions.size());
  const auto m = static_cast<std::uint64_t>(a.guesses);
  const std::uint64_t total_jobs = nc * m;

  // The collection key: everything that determines which attempts exist and what they produce.
  json keyj = {{"task", task->name()},
               {"task_options", options_json(task->options())},
               {"solver", sd.name},
               {"solver_options", options_json(solver->options())},
               {"generator", gd.name},
               {"generator_options", options_json(generator->options())},
               {"generator_provenance", generator->provenance()},
               {"seed", a.seed},
               {"guesses", a.guesses},
               {"time_limit_s", loaded.time_limit},
               {"hard_timeout_s", hard_timeout(a, loaded.time_limit)},
               {"feas_tol", a.feas_tol}};
  json cj = json::array();
  for (const auto& y : conditions) {
    json row = json::array();
    for (int i = 0; i < y.size(); ++i) row.push_back(fmt17(y[i]));
    cj.push_back(row);
  }
  keyj["conditions"] = cj;
  const std::string key = ds::sha256_hex(keyj.dump());

  const Shard shard{user_shard.index * mpi.size + mpi.rank, user_shard.count * mpi.size};
  ds::Dataset state;
  ds::DatasetInfo& info = state.info;
  const ds::TaskSpec& spec = task->spec();
  info.task = task->name();
  info.num_variables = n;
  info.num_conditions = task->num_conditions();
  info.lower = spec.lower;
  info.upper = spec.upper;
  info.condition_lower = spec.condition_lower;
  info.condition_upper = spec.condition_upper;
  info.kind = "collection";
  info.seed = a.seed;
  info.guesses_per_condition = a.guesses;
  info.solver = sd.name;
  info.generator = gd.name;
  info.solver_options = options_json(solver->options()).dump();
  info.task_options = options_json(task->options()).dump();
  info.generator_options = options_json(generator->options()).dump();
  info.collection_key = key;
  info.git_revision = ds::git_revision();
  info.created_utc = ds::utc_timestamp();
  info.command = command_line;
  info.machine = machine_json().dump();
  info.shard_index = user_shard.index;
  info.shard_count = user_shard.count;
  info.time_limit_s = loaded.time_limit;
  info.feas_tol = a.feas_tol;
  state.conditions = conditions;

  // Recover what earlier runs recorded: FILE (a finished or checkpointed run, or an MPI merge),
  // this rank's own file, and the journal.
  const std::string own = mpi.active ? rank_file(a.out, mpi) : a.out;
  std::unordered_set<std::uint64_t> done;
  std::size_t recovered = 0;
  // The mixture component of guess g (the same for recovered and new attempts: the journal
  // does not store it, the allocation does not change).
  const auto* mixture = dynamic_cast<const MixtureGenerator*>(generator.get());
  const auto proposer_of = [&](std::int32_t guess) {
    return static_cast<std::int8_t>(mixture ? mixture->component_of(a.guesses, guess) : 0);
  };
  const auto adopt = [&](ds::Attempt&& at) {
    if (at.job >= total_jobs || !done.insert(at.job).second) return;
    at.proposer = proposer_of(at.guess);
    state.attempts.push_back(std::move(at));
    ++recovered;
  };
  // Rank files of an earlier MPI run with any number of ranks are adopted too (so an MPI
  // collection can be resumed with another rank count, or without MPI).
  std::vector<std::string> sources{a.out};
  if (own != a.out) sources.push_back(own);
  const std::vector<std::string> stale = rank_files(a.out, false);
  const std::vector<std::string> stale_journals = rank_files(a.out, true);
  for (const auto& p : stale)
    if (p != own) sources.push_back(p);
  for (const std::string& p : sources) {
    if (!file_exists(p)) continue;
    ds::Dataset prev = ds::read_dataset(p);
    if (prev.info.collection_key != key)
      throw ds::InvalidInput("--out " + p + " holds a different collection (task '" +
                             prev.info.task + "', command: " + prev.info.command +
                             "); use another --out, or delete it to start over");
    for (auto& at : prev.attempts) adopt(std::move(at));
  }
  std::vector<ds::Attempt> from_journal;
  for (const auto& p : stale_journals)
    if (p != own + ".journal") ds::AttemptJournal(p, key, n, &from_journal);
  ds::AttemptJournal journal(own + ".journal", key, n, &from_journal);
  for (auto& at : from_journal) adopt(std::move(at));

  std::uint64_t shard_jobs = 0, shard_done = 0;
  for (std::uint64_t j = 0; j < total_jobs; ++j)
    if (j % static_cast<std::uint64_t>(shard.count) == static_cast<std::uint64_t>(shard.index)) {
      ++shard_jobs;
      shard_done += done.count(j);
    }
  int successes = 0;
  for (const auto& at : state.attempts) successes += at.verified ? 1 : 0;

  const int workers = a.in_process ? 1 : (a.jobs > 0 ? a.jobs : ds::available_cores());
  if (show) {
    std::fprintf(
        stderr,
        "diffusolve collect: task %s, solver %s, generator %s, %llu conditions x %d "
        "guesses, seed %llu, %d worker(s)%s%s\n",
        task->name().c_str(), sd.name.c_str(), gd.name.c_str(), static_cast<unsigned long long>(nc),
        a.guesses, static_cast<unsigned long long>(a.seed), workers,
        mpi.active ? (" per rank, " + std::to_string(mpi.size) + " MPI ranks").c_str() : "",
        shard.count > 1 && !mpi.active ? (", shard " + a.shard).c_str() : "");
    if (recovered > 0)
      std::fprintf(stderr, "resuming: %zu attempts already recorded (%s)\n", recovered,
                   own.c_str());
  }

  SignalGuard signals;
  ds::SolveContext ctx;
  ctx.time_limit_s = loaded.time_limit;
  ctx.hint = generator->hint();
  ds::VerifyOptions vo;
  vo.constraint_tol = a.feas_tol;
  ds::PoolOptions po;
  po.workers = a.jobs;
  po.in_process = a.in_process;
  po.hard_timeout_s = hard_timeout(a, loaded.time_limit);
  po.cancel = &g_stop;
  ds::WorkerPool pool([&](const ds::Job& j) { return ds::solve_job(*task, *solver, j, ctx, vo); },
                      po);

  using Clock = std::chrono::steady_clock;
  auto last_checkpoint = Clock::now();
  const auto t_start = Clock::now();
  // Checkpoints rewrite the whole file: keep them to <= 5% of the wall time on big collections.
  double checkpoint_every = a.checkpoint_s;
  // Only rewrite FILE when it lacks something (a no-op rerun leaves a complete file, and its
  // hash, untouched: other collections may use it as their --data).
  bool dirty = !from_journal.empty() || !file_exists(own) || !stale.empty();
  // Where the time goes (printed at the end): sampling (generate), the pool (solves in the
  // workers, their verification, process start and the parent's bookkeeping), journal appends
  // and checkpoints; solve_s sums the solvers' own wall times.
  double sampling_s = 0, pool_s = 0, journal_s = 0, checkpoint_s = 0, solve_s = 0,
         checkpoint_in_pool_s = 0;
  const auto checkpoint = [&] {
    if (!dirty) return;
    dirty = false;
    const auto t0 = Clock::now();
    struct Account {  // adds the checkpoint's time to checkpoint_s however it ends
      double& sum;
      Clock::time_point start;
      ~Account() { sum += std::chrono::duration<double>(Clock::now() - start).count(); }
    } account{checkpoint_s, t0};
    std::sort(state.attempts.begin(), state.attempts.end(),
              [](const ds::Attempt& x, const ds::Attempt& y) { return x.job < y.job; });
    journal.sync();
    ds::write_dataset(own, state);
    journal.reset();
    last_checkpoint = Clock::now();
    checkpoint_every = std::max(a.checkpoint_s,
                                20.0 * std::chrono::duration<double>(last_checkpoint - t0).count());
  };
  ProgressBar bar(mpi.active ? "rank 0 collecting" : "collecting", show && !a.no_progress);
  bar.set_base(shard_done);
  std::size_t new_attempts = 0;

  // Batches of jobs so that memory stays flat; large, because the workers idle at the end of a
  // batch while its slowest solve finishes.
  const std::size_t batch_size = static_cast<std::size_t>(std::max(1024, 64 * workers));
  // This run's failures by status, with the first cause (the dataset keeps only the status).
  std::map<std::string, std::pair<int, std::string>> failures;
  std::vector<ds::Job> batch;
  std::vector<std::uint64_t> batch_job;
  std::vector<std::uint64_t> batch_seed;
  const auto run_batch = [&] {
    if (batch.empty()) return;
    const auto t_pool = Clock::now();
    pool.run(batch, [&](const ds::JobResult& r, std::size_t) {
      const auto pos = static_cast<std::size_t>(r.index);
      ds::Attempt at;
      at.job = batch_job[pos];
      at.condition = batch[pos].condition;
      at.guess = static_cast<std::int32_t>(at.job % m);
      at.proposer = proposer_of(at.guess);
      at.guess_seed = batch_seed[pos];
      at.objective = r.final.objective;
      at.max_violation = r.final.max_violation;
      at.status = static_cast<std::int8_t>(r.result.status);
      at.iterations = r.result.iterations;
      at.time_s = r.result.wall_time_s;
      at.verified = ds::is_success(r.result.status, r.final);
      if (r.result.x.size() == n)
        at.x = r.result.x;
      else
        at.x = ds::Vec::Constant(n, std::numeric_limits<double>::quiet_NaN());
      if (r.result.status == ds::SolveStatus::kCrashed ||
          r.result.status == ds::SolveStatus::kTimedOut ||
          r.result.status == ds::SolveStatus::kNumericalError ||
          r.result.status == ds::SolveStatus::kError) {
        auto& f = failures[std::string(ds::to_string(r.result.status))];
        if (f.first++ == 0) f.second = r.error.empty() ? r.result.solver_message : r.error;
      }
      if (std::isfinite(r.result.wall_time_s)) solve_s += r.result.wall_time_s;
      const auto t_journal = Clock::now();
      journal.append(at);
      journal_s += std::chrono::duration<double>(Clock::now() - t_journal).count();
      dirty = true;
      successes += at.verified ? 1 : 0;
      done.insert(at.job);
      state.attempts.push_back(std::move(at));
      ++shard_done;
      ++new_attempts;
      bar.update(shard_done, shard_jobs, successes);
      if (std::chrono::duration<double>(Clock::now() - last_checkpoint).count() >=
          checkpoint_every) {
        const double before = checkpoint_s;
        checkpoint();
        checkpoint_in_pool_s += checkpoint_s - before;
      }
    });
    pool_s += std::chrono::duration<double>(Clock::now() - t_pool).count();
    batch.clear();
    batch_job.clear();
    batch_seed.clear();
  };

  bool failed = false;
  std::string failure;
  try {
    for (std::uint64_t c = 0; c < nc && !g_stop.load(); ++c) {
      std::vector<std::uint64_t> todo;
      for (std::uint64_t g = 0; g < m; ++g) {
        const std::uint64_t j = c * m + g;
        if (j % static_cast<std::uint64_t>(shard.count) ==
                static_cast<std::uint64_t>(shard.index) &&
            !done.count(j))
          todo.push_back(j);
      }
      if (todo.empty()) continue;
      const std::uint64_t gseed = ds::derive_seed(a.seed, c);
      const auto t_gen = Clock::now();
      const ds::Mat guesses = generator->generate(*task, conditions[c], a.guesses, gseed);
      sampling_s += std::chrono::duration<double>(Clock::now() - t_gen).count();
      if (guesses.rows() != a.guesses || guesses.cols() != n)
        throw ds::InvalidInput("generator '" + gd.name + "' returned a " +
                               std::to_string(guesses.rows()) + "x" +
                               std::to_string(guesses.cols()) + " matrix, expected " +
                               std::to_string(a.guesses) + "x" + std::to_string(n));
      for (std::uint64_t j : todo) {
        ds::Job job;
        job.index = static_cast<int>(batch.size());
        job.condition = static_cast<int>(c);
        job.y = conditions[c];
        job.x0 = guesses.row(static_cast<Eigen::Index>(j % m)).transpose();
        batch.push_back(std::move(job));
        batch_job.push_back(j);
        batch_seed.push_back(gseed);
        if (batch.size() >= batch_size) run_batch();
        if (g_stop.load()) break;
      }
    }
    if (!g_stop.load()) run_batch();
  } catch (const std::exception& e) {
    failed = true;
    failure = e.what();
  }
  // Whatever happened, fold what was done into the file.
  checkpoint();
  const bool interrupted = g_stop.load();
  const bool complete = !failed && !interrupted && shard_done == shard_jobs;
  if (complete && !mpi.active) {
    journal.remove();
    for (const auto& p : stale) ::unlink(p.c_str());  // adopted: now in FILE
    for (const auto& p : stale_journals) ::unlink(p.c_str());
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t_start).count();

  if (!a.quiet) {
    const std::size_t total_verified = state.verified_count();
    std::fprintf(stderr,
                 "%s%s: %zu new attempts in %.1f s (%.2f solves/s); %llu of %llu jobs of this "
                 "%s recorded, %zu verified local optima (%.1f%%)\n",
                 mpi.active ? ("rank " + std::to_string(mpi.rank) + " ").c_str() : "",
                 complete ? "complete" : (interrupted ? "interrupted" : "stopped"), new_attempts,
                 wall, wall > 0 ? static_cast<double>(new_attempts) / wall : 0.0,
                 static_cast<unsigned long long>(shard_done),
                 static_cast<unsigned long long>(shard_jobs), shard.count > 1 ? "shard" : "run",
                 total_verified,
                 state.attempts.empty() ? 0.0
                                        : 100.0 * static_cast<double>(total_verified) /
                                              static_cast<double>(state.attempts.size()));
    for (const auto& [status, f] : failures)
      std::fprintf(stderr, "  failed: %d %s (first cause: %s)\n", f.first, status.c_str(),
                   f.second.substr(0, 160).c_str());
    if (new_attempts > 0) {
      // pool_s includes the journal appends and checkpoints of the result callback.
      const double in_pool = std::max(0.0, pool_s - checkpoint_in_pool_s - journal_s);
      std::fprintf(stderr,
                   "  time: wall %.1f s = sampling %.1f s + solving in %d worker(s) %.1f s + "
                   "journal %.2f s + checkpoints %.2f s + other %.1f s; the solvers' own time "
                   "is %.1f core-s, %.0f%% of the workers' %.1f core-s in the pool (the rest: "
                   "verification, process start, waiting for a batch's last solve)\n",
                   wall, sampling_s, workers, in_pool, journal_s, checkpoint_s,
                   std::max(0.0, wall - sampling_s - in_pool - journal_s - checkpoint_s), solve_s,
                   in_pool > 0 ? 100.0 * solve_s / (workers * in_pool) : 0.0, workers * in_pool);
    }
    if (mixture) {
      const auto& comps = mixture->components();
      std::vector<std::size_t> tried(comps.size()), ok(comps.size());
      for (const auto& at : state.attempts) {
        const auto i = static_cast<std::size_t>(at.proposer);
        if (i < comps.size()) ++tried[i], ok[i] += at.verified ? 1 : 0;
      }
      for (std::size_t i = 0; i < comps.size(); ++i)
        std::fprintf(
            stderr, "  proposed by %s: %zu attempts, %zu verified (%.1f%%)\n",
            comps[i].name.c_str(), tried[i], ok[i],
            tried[i] ? 100.0 * static_cast<double>(ok[i]) / static_cast<double>(tried[i]) : 0.0);
    }
  }

  // MPI: rank 0 merges the rank files once every rank completed its share.
  if (mpi.active) {
    const bool all_done = mpi_all(mpi, complete);
    if (all_done && root) {
      ds::Dataset merged;
      merged.info = info;
      merged.info.created_utc = ds::utc_timestamp();
      merged.conditions = conditions;
      std::set<std::uint64_t> seen;
      std::vector<std::string> parts;
      for (int r = 0; r < mpi.size; ++r) {
        Mpi other = mpi;
        other.rank = r;
        parts.push_back(rank_file(a.out, other));
      }
      if (file_exists(a.out)) parts.insert(parts.begin(), a.out);
      for (const auto& p : parts) {
        ds::Dataset d = ds::read_dataset(p, task->name());
        if (d.info.collection_key != key)
          throw ds::InvalidInput("MPI merge: " + p + " holds a different collection");
        for (auto& at : d.attempts)
          if (seen.insert(at.job).second) merged.attempts.push_back(std::move(at));
      }
      std::sort(merged.attempts.begin(), merged.attempts.end(),
                [](const ds::Attempt& x, const ds::Attempt& y) { return x.job < y.job; });
      ds::write_dataset(a.out, merged);
      for (const auto& p : stale)  // rank files of earlier runs with other rank counts: adopted
        if (std::find(parts.begin(), parts.end(), p) == parts.end()) ::unlink(p.c_str());
      const std::string mine = "-of-" + std::to_string(mpi.size) + ".journal";
      for (const auto& p : stale_journals)  // journals of other rank counts: adopted
        if (p.find(mine) == std::string::npos) ::unlink(p.c_str());
      if (show)
        std::fprintf(stderr, "merged %d rank files into %s: %zu attempts, %zu verified\n", mpi.size,
                     a.out.c_str(), merged.attempts.size(), merged.verified_count());
    }
    mpi_barrier(mpi);
    if (all_done) {
      journal.remove();
      ::unlink(own.c_str());
    }
  }
  if (failed)
    throw ds::InvalidInput(failure + " (the attempts done so far are saved in " + own +
                           "; run the same command again to continue)");
  if (interrupted) {
    if (!a.quiet)
      std::fprintf(stderr, "saved %s; run the same command again to continue\n", own.c_str());
    return 130;
  }
  if (show && !mpi.active) std::fprintf(stderr, "wrote %s\n", a.out.c_str());
  return 0;
}

}  // namespace dsrun
