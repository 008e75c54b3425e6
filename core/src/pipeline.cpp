#include "diffusolve/pipeline.hpp"

#include <poll.h>
#include <sys/prctl.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <thread>
#include <type_traits>

#include "serialize.hpp"

namespace ds {
namespace {

using Clock = std::chrono::steady_clock;

// One list of fields per message, read and written by the same function (Ar is ByteWriter with
// const objects, ByteReader with mutable ones), so the two ends cannot disagree on the order.
template <class Ar, class V>
void fields(Ar& ar, V& v) requires std::is_same_v<std::remove_const_t<V>, Verification> {
  ar(v.finite, v.in_bounds, v.feasible, v.max_violation, v.violation, v.max_bound_violation,
     v.objective);
}

template <class Ar, class J>
void fields(Ar& ar, J& j) requires std::is_same_v<std::remove_const_t<J>, Job> {
  ar(j.index, j.condition, j.y, j.x0);
}

template <class Ar, class R>
void fields(Ar& ar, R& jr) requires std::is_same_v<std::remove_const_t<R>, JobResult> {
  auto& s = jr.result;
  ar(jr.index, s.status, s.x, s.objective, s.max_violation, s.iterations, s.evaluations,
     s.jacobian_evaluations, s.wall_time_s, s.solver_code, s.solver_message);
  fields(ar, jr.raw);
  fields(ar, jr.final);
  ar(jr.diagnostics, jr.error);
}

template <class T>
std::string encode(const T& v) {
  ByteWriter w;
  fields(w, v);
  return w.take();
}

template <class T>
T decode(const std::string& bytes) {
  ByteReader r(bytes);
  T v;
  fields(r, v);
  return v;
}

JobResult failed_job(const Job& job, SolveStatus status, const std::string& why, double wall) {
  JobResult jr;
  jr.index = job.index;
  jr.result.status = status;
  jr.result.x = job.x0;
  jr.result.wall_time_s = wall;
  jr.result.solver_message = why;
  jr.error = why;
  jr.raw.max_violation = jr.raw.violation = NAN;
  jr.final.max_violation = jr.final.violation = NAN;
  return jr;
}

struct Worker {
  pid_t pid = -1;
  int to_child = -1;
  int from_child = -1;
  int job = -1;  // position in the jobs vector, -1 when idle
  Clock::time_point started;
};

std::string describe_exit(int wstatus) {
  if (WIFSIGNALED(wstatus)) {
    const int sig = WTERMSIG(wstatus);
    return "worker process killed by signal " + std::to_string(sig) + " (" + strsignal(sig) + ")";
  }
  if (WIFEXITED(wstatus))
    return "worker process exited with code " + std::to_string(WEXITSTATUS(wstatus));
  return "worker process ended";
}

}  // namespace

int available_cores() {
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : static_cast<int>(n);
}

JobResult solve_job(const Task& task, const Solver& solver, const Job& job, const SolveContext& ctx,
                    const VerifyOptions& vo) {
  JobResult r;
  r.index = job.index;
  try {
    r.raw = verify(task, job.y, job.x0, vo);
  } catch (const std::exception& e) {
    r.raw.max_violation = r.raw.violation = NAN;
    r.error = std::string("verifying the initial guess: ") + e.what();
  }
  const auto t0 = Clock::now();
  try {
    r.result = solver.solve(task, job.y, job.x0, ctx);
  } catch (const std::exception& e) {
    r.result = SolveResult{};
    r.result.status = SolveStatus::kError;
    r.result.solver_message = e.what();
    r.error = std::string("solver threw: ") + e.what();
  } catch (...) {
    r.result = SolveResult{};
    r.result.status = SolveStatus::kError;
    r.error = "solver threw a non-standard exception";
  }
  r.result.wall_time_s = std::chrono::duration<double>(Clock::now() - t0).count();
  // A solver may only claim kConverged .. kError; anything else (a garbage value, or a status
  // only the framework assigns) is an error of the solver, recorded as such.
  const int claimed = static_cast<int>(r.result.status);
  if (claimed < static_cast<int>(SolveStatus::kConverged) ||
      claimed > static_cast<int>(SolveStatus::kError)) {
    r.result.status = SolveStatus::kError;
    r.error =
        "solver " + solver.name() + " returned an invalid status (" + std::to_string(claimed) + ")";
  }
  if (r.result.x.size() != task.num_variables()) {
    if (r.result.status == SolveStatus::kConverged || r.result.status == SolveStatus::kAcceptable) {
      r.result.status = SolveStatus::kError;
      r.error = "solver " + solver.name() + " returned a point of size " +
                std::to_string(r.result.x.size()) + ", the task has " +
                std::to_string(task.num_variables()) + " variables";
    }
    r.result.x = job.x0;
  }
  try {
    r.final = verify(task, job.y, r.result.x, vo);
    if (r.final.finite) r.diagnostics = task.diagnostics(r.result.x, job.y);
  } catch (const std::exception& e) {
    r.final = Verification{};
    r.final.max_violation = r.final.violation = NAN;
    r.error += (r.error.empty() ? "" : "; ") + std::string("verifying the result: ") + e.what();
    r.result.status = SolveStatus::kError;  // the task failed: nothing to claim about x
  }
  // NaN or Inf at the final point (x itself, or the task's objective or constraints there) is a
  // numerical error whatever the solver claims, unless a harder failure is already recorded.
  if (!r.final.finite && r.result.status != SolveStatus::kError) {
    r.result.status = SolveStatus::kNumericalError;
    if (r.error.empty())
      r.error = r.result.x.allFinite() ? "the task's objective or constraints are NaN or Inf at "
                                         "the final point"
                                       : "the final point has NaN or Inf entries";
  }
  return r;
}

WorkerPool::WorkerPool(SolveFn fn, PoolOptions options)
    : fn_(std::move(fn)),
      options_(options),
      workers_(options.workers > 0 ? options.workers : available_cores()) {}

namespace {

/// Ignores SIGPIPE while it lives (writing to a worker that just died must not kill us), and
/// restores the previous handler however the scope is left.
class IgnoreSigpipe {
 public:
  IgnoreSigpipe() {
    struct sigaction ignore {};
    ignore.sa_handler = SIG_IGN;
    sigemptyset(&ignore.sa_mask);
    ::sigaction(SIGPIPE, &ignore, &old_);
  }
  ~IgnoreSigpipe() { ::sigaction(SIGPIPE, &old_, nullptr); }
  IgnoreSigpipe(const IgnoreSigpipe&) = delete;
  IgnoreSigpipe& operator=(const IgnoreSigpipe&) = delete;

 private:
  struct sigaction old_ {};
};

/// One WorkerPool::run over worker processes. The destructor kills the workers still solving,
/// closes every pipe and reaps every child, whichever way run() ends (done, cancelled, or an
/// exception from spawning, polling or the caller's on_result).
class PoolRun {
 public:
  PoolRun(const std::vector<Job>& jobs, const WorkerPool::ResultFn& on_result,
          const std::function<JobResult(const Job&)>& safe_call, const PoolOptions& options,
          int workers)
      : jobs_(jobs),
        on_result_(on_result),
        safe_call_(safe_call),
        options_(options),
        results_(jobs.size()),
        workers_(static_cast<std::size_t>(
            std::max(1, std::min<int>(workers, static_cast<int>(jobs.size()))))) {
    for (JobResult& r : results_) r.index = -1;
  }
  ~PoolRun() {
    for (Worker& w : workers_) {
      if (w.job >= 0 && w.pid > 0) ::kill(w.pid, SIGKILL);  // cancelled or failed mid-solve
      close_fds(w);
      reap(w);
    }
  }
  PoolRun(const PoolRun&) = delete;
  PoolRun& operator=(const PoolRun&) = delete;

  std::vector<JobResult> run(const std::function<bool()>& cancelled) {
    for (Worker& w : workers_) spawn(w);
    for (Worker& w : workers_) dispatch(w);
    while (done_ < jobs_.size() && !cancelled())
      if (!poll_once()) break;  // nothing in flight (should not happen)
    return std::move(results_);
  }

 private:
  static void close_fds(Worker& w) {
    if (w.to_child >= 0) ::close(w.to_child);
    if (w.from_child >= 0) ::close(w.from_child);
    w.to_child = w.from_child = -1;
  }
  static int reap(Worker& w) {
    int status = 0;
    if (w.pid > 0)
      while (::waitpid(w.pid, &status, 0) < 0 && errno == EINTR) {
      }
    w.pid = -1;
    return status;
  }
  static double seconds_since(Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
  }

  /// The child's loop: read a job, solve it, reply, until the parent closes the pipe.
  [[noreturn]] void serve(int from_parent, int to_parent) {
    std::string frame;
    while (read_frame(from_parent, frame)) {
      Job job;
      std::string reply;
      try {
        job = decode<Job>(frame);
        JobResult jr = safe_call_(job);
        jr.index = job.index;
        reply = encode(jr);
      } catch (const std::exception& e) {
        reply = encode(failed_job(job, SolveStatus::kError, e.what(), 0.0));
      }
      if (!write_frame(to_parent, reply)) break;
    }
    std::fflush(nullptr);
    ::_exit(0);
  }

  void spawn(Worker& w) {
    int down[2], up[2];
    if (::pipe(down) != 0)
      throw std::runtime_error(std::string("cannot create worker pipe: ") + std::strerror(errno));
    if (::pipe(up) != 0) {
      const int err = errno;
      ::close(down[0]);
      ::close(down[1]);
      throw std::runtime_error(std::string("cannot create worker pipe: ") + std::strerror(err));
    }
    std::fflush(nullptr);
    const pid_t parent = ::getpid();
    const pid_t pid = ::fork();
    if (pid < 0) {
      const int err = errno;
      for (int fd : {down[0], down[1], up[0], up[1]}) ::close(fd);
      throw std::runtime_error(std::string("cannot fork a worker: ") + std::strerror(err));
    }
    if (pid == 0) {
      // Child: keep only our own pipe ends.
      for (Worker& other : workers_) close_fds(other);
      ::close(down[1]);
      ::close(up[0]);
      ::signal(SIGPIPE, SIG_DFL);
      // Interrupts are the parent's business (it cancels and kills us); die with the parent.
      ::signal(SIGINT, SIG_IGN);
      ::signal(SIGTERM, SIG_IGN);
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (::getppid() != parent) ::_exit(0);  // the parent died before prctl
      serve(down[0], up[1]);
    }
    ::close(down[0]);
    ::close(up[1]);
    w.pid = pid;
    w.to_child = down[1];
    w.from_child = up[0];
    w.job = -1;
  }

  void finish(Worker& w, JobResult jr) {
    const std::size_t pos = static_cast<std::size_t>(w.job);
    jr.index = jobs_[pos].index;
    results_[pos] = std::move(jr);
    w.job = -1;
    ++done_;
    if (on_result_) on_result_(results_[pos], done_);
  }

  /// The worker's job ended without a reply: recorded as `status`, the worker replaced.
  void replace(Worker& w, SolveStatus status, const std::string& why, double wall) {
    const std::size_t pos = static_cast<std::size_t>(w.job);
    close_fds(w);
    const int st = reap(w);
    finish(w, failed_job(jobs_[pos], status, why.empty() ? describe_exit(st) : why, wall));
    spawn(w);
  }

  void dispatch(Worker& w) {
    while (next_ < jobs_.size() && w.job < 0) {
      const std::size_t pos = next_++;
      w.job = static_cast<int>(pos);
      w.started = Clock::now();
      if (!write_frame(w.to_child, encode(jobs_[pos]))) replace(w, SolveStatus::kCrashed, "", 0.0);
    }
  }

  void on_readable(Worker& w) {
    std::string frame;
    const std::size_t pos = static_cast<std::size_t>(w.job);
    const double wall = seconds_since(w.started);
    if (!read_frame(w.from_child, frame)) {
      replace(w, SolveStatus::kCrashed, "", wall);
      return;
    }
    JobResult jr;
    try {
      jr = decode<JobResult>(frame);
    } catch (const std::exception& e) {
      jr = failed_job(jobs_[pos], SolveStatus::kError,
                      std::string("corrupt reply from worker: ") + e.what(), wall);
    }
    finish(w, std::move(jr));
  }

  /// Waits for a reply or a hard cut-off and handles what happened; false: nothing in flight.
  bool poll_once() {
    std::vector<pollfd> fds;
    std::vector<Worker*> which;
    int timeout_ms = -1;
    for (Worker& w : workers_) {
      if (w.job < 0) continue;
      fds.push_back({w.from_child, POLLIN, 0});
      which.push_back(&w);
      if (options_.hard_timeout_s > 0) {
        const double left = options_.hard_timeout_s - seconds_since(w.started);
        const int ms = std::max(0, static_cast<int>(left * 1000.0) + 1);
        timeout_ms = timeout_ms < 0 ? ms : std::min(timeout_ms, ms);
      }
    }
    if (fds.empty()) return false;
    if (options_.cancel != nullptr) timeout_ms = timeout_ms < 0 ? 100 : std::min(timeout_ms, 100);
    const int rc = ::poll(fds.data(), fds.size(), timeout_ms);
    if (rc < 0 && errno != EINTR) throw std::runtime_error("poll on workers failed");
    for (std::size_t f = 0; f < fds.size(); ++f) {
      Worker& w = *which[f];
      if (rc > 0 && (fds[f].revents & (POLLIN | POLLHUP | POLLERR)) != 0) {
        on_readable(w);
        dispatch(w);
      } else if (options_.hard_timeout_s > 0 && w.job >= 0 &&
                 seconds_since(w.started) >= options_.hard_timeout_s) {
        const double wall = seconds_since(w.started);
        ::kill(w.pid, SIGKILL);
        replace(w, SolveStatus::kTimedOut,
                "solve exceeded the hard cut-off of " + std::to_string(options_.hard_timeout_s) +
                    " s; worker killed",
                wall);
        dispatch(w);
      }
    }
    return true;
  }

  const std::vector<Job>& jobs_;
  const WorkerPool::ResultFn& on_result_;
  const std::function<JobResult(const Job&)>& safe_call_;
  const PoolOptions& options_;
  std::vector<JobResult> results_;
  std::vector<Worker> workers_;
  std::size_t next_ = 0, done_ = 0;
};

}  // namespace

std::vector<JobResult> WorkerPool::run(const std::vector<Job>& jobs, const ResultFn& on_result) {
  const auto cancelled = [this] {
    return options_.cancel != nullptr && options_.cancel->load(std::memory_order_relaxed);
  };
  const std::function<JobResult(const Job&)> safe_call = [this](const Job& j) {
    try {
      return fn_(j);
    } catch (const std::exception& e) {
      return failed_job(j, SolveStatus::kError, e.what(), 0.0);
    } catch (...) {
      return failed_job(j, SolveStatus::kError, "non-standard exception", 0.0);
    }
  };
  if (options_.in_process || jobs.empty()) {
    std::vector<JobResult> results(jobs.size());
    for (JobResult& r : results) r.index = -1;
    for (std::size_t i = 0; i < jobs.size() && !cancelled(); ++i) {
      results[i] = safe_call(jobs[i]);
      results[i].index = jobs[i].index;
      if (on_result) on_result(results[i], i + 1);
    }
    return results;
  }
  const IgnoreSigpipe sigpipe;
  PoolRun pool(jobs, on_result, safe_call, options_, workers_);
  return pool.run(cancelled);
}

}  // namespace ds
