// dsrun collect — multi-start data collection (the paper's first stage) into an HDF5 dataset:
// the command line over ds::collect (diffusolve/experiment/collect.hpp documents the work, the
// journal, shards and resume), with the signals that stop it, MPI, and what it prints.
#include <atomic>
#include <csignal>
#include <cstdio>

#include "commands.hpp"
#include "diffusolve/experiment/collect.hpp"
#include "mpi_env.hpp"
#include "progress.hpp"

namespace dsrun {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_stop_signal(int) {
  g_stop.store(true);
}

/// SIGINT, SIGTERM and SIGHUP stop the collection (it saves) while it runs; restored after.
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

/// The collection's conditions: exactly one of --conditions N, --condition Y..., --grid.
std::vector<ds::Vec> collection_conditions(const CollectArgs& a, const ds::Task& task) {
  const int modes = (a.conditions > 0) + (!a.condition.empty()) + (a.grid ? 1 : 0);
  if (a.conditions < 0)
    throw ds::InvalidInput("--conditions " + std::to_string(a.conditions) + ": expected >= 1");
  if (modes != 1)
    throw ds::InvalidInput(
        "dsrun collect needs exactly one of --conditions N (sampled), --condition Y "
        "(repeatable) or --grid (the task's collection grid)");
  if (!a.condition.empty()) return ds::parse_conditions(a.condition, task);
  if (!a.grid) return ds::sampled_conditions(task, a.seed, a.conditions);
  std::vector<ds::Vec> grid = task.collection_conditions();
  if (grid.empty())
    throw ds::InvalidInput("--grid: task '" + task.name() +
                           "' has no collection grid; use --conditions N");
  return grid;
}

void print_report(const ds::CollectReport& r, const Mpi& mpi, const MixtureGenerator* mixture) {
  std::fprintf(
      stderr,
      "%s%s: %zu new attempts in %.1f s (%.2f solves/s); %llu of %llu jobs of this "
      "%s recorded, %zu verified local optima (%.1f%%)\n",
      mpi.active ? ("rank " + std::to_string(mpi.rank) + " ").c_str() : "",
      r.complete ? "complete" : (r.interrupted ? "interrupted" : "stopped"), r.new_attempts,
      r.wall_s, r.wall_s > 0 ? static_cast<double>(r.new_attempts) / r.wall_s : 0.0,
      static_cast<unsigned long long>(r.share_done), static_cast<unsigned long long>(r.share_jobs),
      r.info.shard_count > 1 ? "shard" : "run", r.verified,
      r.attempts ? 100.0 * static_cast<double>(r.verified) / r.attempts : 0.0);
  for (const auto& [status, f] : r.failures)
    std::fprintf(stderr, "  failed: %d %s (first cause: %s)\n", f.first, status.c_str(),
                 f.second.substr(0, 160).c_str());
  if (r.new_attempts > 0) {
    // pool_s includes the journal appends and checkpoints of the result callback.
    const double in_pool = std::max(0.0, r.pool_s - r.checkpoint_in_pool_s - r.journal_s);
    std::fprintf(stderr,
                 "  time: wall %.1f s = sampling %.1f s + solving in %d worker(s) %.1f s + "
                 "journal %.2f s + checkpoints %.2f s + other %.1f s; the solvers' own time "
                 "is %.1f core-s, %.0f%% of the workers' %.1f core-s in the pool (the rest: "
                 "verification, process start, waiting for a batch's last solve)\n",
                 r.wall_s, r.sampling_s, r.workers, in_pool, r.journal_s, r.checkpoint_s,
                 std::max(0.0, r.wall_s - r.sampling_s - in_pool - r.journal_s - r.checkpoint_s),
                 r.solve_s, in_pool > 0 ? 100.0 * r.solve_s / (r.workers * in_pool) : 0.0,
                 r.workers * in_pool);
  }
  if (mixture)
    for (std::size_t i = 0; i < mixture->components().size() && i < r.by_proposer.size(); ++i) {
      const auto [tried, ok] = r.by_proposer[i];
      std::fprintf(stderr, "  proposed by %s: %zu attempts, %zu verified (%.1f%%)\n",
                   mixture->components()[i].name.c_str(), tried, ok,
                   tried ? 100.0 * static_cast<double>(ok) / static_cast<double>(tried) : 0.0);
    }
}

}  // namespace

int cmd_collect(const CollectArgs& a, const std::string& command_line) {
  if (a.task.empty()) throw ds::InvalidInput("dsrun collect needs --task (a path or a name)");
  check_run_flags(a);
  ds::CollectSettings s;
  s.out = a.out;
  s.guesses = a.guesses;
  s.checkpoint_s = a.checkpoint_s;
  s.interleave = a.interleave;
  s.shard = ds::parse_shard(a.shard);
  ds::check(s);  // refused by name before any plugin is loaded
  MpiGuard mg;
  mg.m = mpi_start();
  const Mpi& mpi = mg.m;
  const bool show = !a.quiet && mpi.rank == 0;
  const Loaded loaded = load_plugins(a);
  s.conditions = collection_conditions(a, *loaded.task);
  s.seed = a.seed;
  s.time_limit_s = loaded.time_limit;
  s.hard_timeout_s = hard_timeout(a, loaded.time_limit);
  s.feas_tol = a.feas_tol;
  s.workers = a.jobs;
  s.in_process = a.in_process;
  s.rank = mpi.rank;
  s.ranks = mpi.size;
  s.command_line = command_line;
  s.stop = &g_stop;
  ProgressBar bar(mpi.active ? "rank 0 collecting" : "collecting", show && !a.no_progress);
  const auto on_start = [&](const ds::CollectReport& r) {
    bar.set_base(r.share_done);
    if (!show) return;
    std::fprintf(
        stderr,
        "diffusolve collect: task %s, solver %s, generator %s, %zu conditions x %d "
        "guesses, seed %llu, %d worker(s)%s%s\n",
        loaded.task->name().c_str(), loaded.solver_info.name.c_str(),
        loaded.generator_info.name.c_str(), s.conditions.size(), a.guesses,
        static_cast<unsigned long long>(a.seed), r.workers,
        mpi.active ? (" per rank, " + std::to_string(mpi.size) + " MPI ranks").c_str() : "",
        s.shard.count > 1 && !mpi.active ? (", shard " + a.shard).c_str() : "");
    if (r.recovered > 0)
      std::fprintf(stderr, "resuming: %zu attempts already recorded (%s)\n", r.recovered,
                   r.out_file.c_str());
  };
  ds::CollectReport r;
  {
    SignalGuard signals;
    r = ds::collect(
        loaded, s,
        [&](std::size_t done, std::size_t total, int ok) { bar.update(done, total, ok); },
        on_start);
  }
  if (!a.quiet) print_report(r, mpi, dynamic_cast<const MixtureGenerator*>(loaded.generator.get()));
  // MPI: rank 0 merges the rank files once every rank completed its share.
  if (mpi.active) {
    const bool all_done = mpi_all(mpi, r.complete);
    if (all_done && mpi.rank == 0) {
      const ds::Dataset merged = ds::merge_rank_files(r, s, s.conditions);
      if (show)
        std::fprintf(stderr, "merged %d rank files into %s: %zu attempts, %zu verified\n", mpi.size,
                     a.out.c_str(), merged.attempts.size(), merged.verified_count());
    }
    mpi_barrier(mpi);
    if (all_done) ds::remove_rank_file(r);
  }
  if (r.interrupted) {
    if (!a.quiet)
      std::fprintf(stderr, "saved %s; run the same command again to continue\n",
                   r.out_file.c_str());
    return 130;
  }
  if (show && !mpi.active) std::fprintf(stderr, "wrote %s\n", a.out.c_str());
  return 0;
}

}  // namespace dsrun
