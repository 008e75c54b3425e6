#include "diffusolve/experiment/collect.hpp"

#include <signal.h>
#include <unistd.h>

#include <cerrno>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <unordered_set>

#include "diffusolve/experiment/mixture.hpp"
#include "diffusolve/experiment/records.hpp"
#include "diffusolve/files.hpp"
#include "diffusolve/journal.hpp"
#include "diffusolve/pipeline.hpp"
#include "diffusolve/provenance.hpp"
#include "diffusolve/rng.hpp"

using nlohmann::json;

namespace ds {

namespace {

constexpr std::uint64_t kConditionStream = 0xC0D17105ull;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

std::string fmt17(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

/// What differs between the collection recorded in a file (`was`, with its conditions) and the
/// one asked for (`now`), as "guesses per condition 4 there, 5 here; solver option
/// max_variables: not set there, 1000 here"; empty when nothing the file records differs (the
/// generator's model or data, which only the key holds).
std::string key_differences(const DatasetInfo& was, const std::vector<Vec>& was_conditions,
                            const DatasetInfo& now, const std::vector<Vec>& now_conditions) {
  std::vector<std::string> d;
  const auto cmp = [&](const std::string& what, const std::string& a, const std::string& b) {
    if (a != b) d.push_back(what + " " + (a.empty() ? "(none)" : a) + " there, " + b + " here");
  };
  cmp("task", was.task, now.task);
  cmp("solver", was.solver, now.solver);
  cmp("generator", was.generator, now.generator);
  cmp("seed", std::to_string(was.seed), std::to_string(now.seed));
  cmp("guesses per condition", std::to_string(was.guesses_per_condition),
      std::to_string(now.guesses_per_condition));
  cmp("time limit [s]", fmt17(was.time_limit_s), fmt17(now.time_limit_s));
  cmp("feasibility tolerance", fmt17(was.feas_tol), fmt17(now.feas_tol));
  const std::pair<const char*, std::pair<const std::string*, const std::string*>> opts[] = {
      {"task", {&was.task_options, &now.task_options}},
      {"solver", {&was.solver_options, &now.solver_options}},
      {"generator", {&was.generator_options, &now.generator_options}}};
  for (const auto& [kind, texts] : opts) {
    const json a = json::parse(*texts.first, nullptr, false);
    const json b = json::parse(*texts.second, nullptr, false);
    if (!a.is_object() || !b.is_object()) continue;
    std::set<std::string> names;
    for (const auto& [k, v] : a.items()) names.insert(k);
    for (const auto& [k, v] : b.items()) names.insert(k);
    for (const auto& k : names) {
      const auto text = [&](const json& o) {
        if (!o.contains(k)) return std::string("not set");
        return o[k].is_string() ? o[k].get<std::string>() : o[k].dump();
      };
      if (text(a) != text(b))
        d.push_back(std::string(kind) + " option " + k + ": " + text(a) + " there, " + text(b) +
                    " here");
    }
  }
  if (was_conditions.size() != now_conditions.size()) {
    d.push_back(std::to_string(was_conditions.size()) + " conditions there, " +
                std::to_string(now_conditions.size()) + " here");
  } else {
    for (std::size_t c = 0; c < now_conditions.size(); ++c)
      if (was_conditions[c].size() != now_conditions[c].size() ||
          was_conditions[c] != now_conditions[c]) {
        d.push_back("condition " + std::to_string(c) + " differs");
        break;
      }
  }
  std::string out;
  for (const auto& s : d) out += (out.empty() ? "" : "; ") + s;
  return out;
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

/// False when no process `pid` runs: none exists, or it is a zombie (killed, not yet reaped).
bool process_running(long pid) {
  if (::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) return false;
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(stat, line)) return true;  // no /proc: trust kill()
  const auto paren = line.rfind(')');          // "pid (comm) S ...": the state follows the name
  return paren == std::string::npos || paren + 2 >= line.size() ||
         (line[paren + 2] != 'Z' && line[paren + 2] != 'X');
}

/// Removes FILE.tmp-<pid> and FILE.rank*.tmp-<pid> left by writers that were killed mid-write
/// (SIGKILL during a checkpoint): their process is gone, nothing reads them.
void remove_orphaned_temporaries(const std::string& out) {
  namespace fs = std::filesystem;
  const fs::path p(out);
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  const std::string prefix = p.filename().string();
  std::error_code ec;
  std::vector<fs::path> orphans;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    const auto tmp = name.rfind(".tmp-");
    if (name.rfind(prefix, 0) != 0 || tmp == std::string::npos) continue;
    const std::string pid = name.substr(tmp + 5);
    if (pid.empty() || pid.find_first_not_of("0123456789") != std::string::npos) continue;
    if (!process_running(std::stol(pid))) orphans.push_back(e.path());
  }
  for (const auto& f : orphans) fs::remove(f, ec);
}

std::string rank_file(const std::string& out, int rank, int ranks) {
  return out + ".rank" + std::to_string(rank) + "-of-" + std::to_string(ranks);
}

/// The collection key: everything that determines which attempts exist and what they produce.
std::string collection_key(const Plugins& p, const CollectSettings& s) {
  json keyj = {{"task", p.task->name()},
               {"task_options", options_json(p.task->options())},
               {"solver", p.solver_info.name},
               {"solver_options", options_json(p.solver->options())},
               {"generator", p.generator_info.name},
               {"generator_options", options_json(p.generator->options())},
               {"generator_provenance", p.generator->provenance()},
               {"seed", s.seed},
               {"guesses", s.guesses},
               {"time_limit_s", s.time_limit_s},
               {"hard_timeout_s", s.hard_timeout_s},
               {"feas_tol", s.feas_tol}};
  json cj = json::array();
  for (const auto& y : s.conditions) {
    json row = json::array();
    for (int i = 0; i < y.size(); ++i) row.push_back(fmt17(y[i]));
    cj.push_back(row);
  }
  keyj["conditions"] = cj;
  // A mixture's guesses are solved with their own component's start hint (a dm's near-optimal
  // guesses with the solver's warm profile); earlier builds gave all of them the mixture's one.
  if (dynamic_cast<const MixtureGenerator*>(p.generator.get()) != nullptr)
    keyj["hint"] = "per component";
  return sha256_hex(keyj.dump());
}

DatasetInfo collection_info(const Plugins& p, const CollectSettings& s, const std::string& key) {
  DatasetInfo info;
  const TaskSpec& spec = p.task->spec();
  info.task = p.task->name();
  info.num_variables = p.task->num_variables();
  info.num_conditions = p.task->num_conditions();
  info.lower = spec.lower;
  info.upper = spec.upper;
  info.condition_lower = spec.condition_lower;
  info.condition_upper = spec.condition_upper;
  info.kind = "collection";
  info.seed = s.seed;
  info.guesses_per_condition = s.guesses;
  info.solver = p.solver_info.name;
  info.generator = p.generator_info.name;
  info.solver_options = options_json(p.solver->options()).dump();
  info.task_options = options_json(p.task->options()).dump();
  info.generator_options = options_json(p.generator->options()).dump();
  info.collection_key = key;
  info.git_revision = git_revision();
  info.created_utc = utc_timestamp();
  info.command = s.command_line;
  info.machine = machine_json().dump();
  info.shard_index = s.shard.index;
  info.shard_count = s.shard.count;
  info.time_limit_s = s.time_limit_s;
  info.feas_tol = s.feas_tol;
  return info;
}

bool is_failure(SolveStatus st) {
  return st == SolveStatus::kCrashed || st == SolveStatus::kTimedOut ||
         st == SolveStatus::kNumericalError || st == SolveStatus::kError;
}

/// One collection run: the state recovered from disk, the journal, the loop and its checkpoints.
class Collection {
 public:
  Collection(const Plugins& p, const CollectSettings& s)
      : p_(p),
        s_(s),
        n_(p.task->num_variables()),
        m_(static_cast<std::uint64_t>(s.guesses)),
        total_jobs_(static_cast<std::uint64_t>(s.conditions.size()) * m_),
        share_{s.shard.index * s.ranks + s.rank, s.shard.count * s.ranks},
        mixture_(dynamic_cast<const MixtureGenerator*>(p.generator.get())) {
    r_.key = collection_key(p, s);
    r_.info = collection_info(p, s, r_.key);
    r_.out_file = s.ranks > 1 ? rank_file(s.out, s.rank, s.ranks) : s.out;
    r_.workers = s.in_process ? 1 : (s.workers > 0 ? s.workers : available_cores());
    state_.info = r_.info;
    state_.conditions = s.conditions;
    recover();
  }

  CollectReport run(const ProgressFn& progress, const CollectStartFn& on_start) {
    if (on_start) on_start(r_);
    const auto t_start = Clock::now();
    SolveContext ctx;
    ctx.time_limit_s = s_.time_limit_s;
    ctx.hint = p_.generator->hint();
    VerifyOptions vo;
    vo.constraint_tol = s_.feas_tol;
    PoolOptions po;
    po.workers = s_.workers;
    po.in_process = s_.in_process;
    po.hard_timeout_s = s_.hard_timeout_s;
    po.cancel = s_.stop;
    // Each guess is solved with its proposer's start hint (batch_hint_, filled before a batch
    // runs: forked workers see it as it was when they started, which is for the whole batch).
    WorkerPool pool(
        [&](const Job& j) {
          SolveContext c = ctx;
          const auto i = static_cast<std::size_t>(j.index);
          if (i < batch_hint_.size()) c.hint = batch_hint_[i];
          return solve_job(*p_.task, *p_.solver, j, c, vo);
        },
        po);
    last_checkpoint_ = Clock::now();
    checkpoint_every_ = s_.checkpoint_s;
    std::string failure;
    try {
      loop(pool, progress);
    } catch (const std::exception& e) {
      failure = e.what();
    }
    checkpoint();  // whatever happened, fold what was done into the file
    r_.interrupted = stopped();
    r_.complete = failure.empty() && !r_.interrupted && r_.share_done == r_.share_jobs;
    if (r_.complete && s_.ranks == 1) {
      journal_->remove();
      for (const auto& f : stale_) ::unlink(f.c_str());  // adopted: now in FILE
      for (const auto& f : stale_journals_) ::unlink(f.c_str());
    }
    r_.wall_s = seconds_since(t_start);
    r_.attempts = state_.attempts.size();
    r_.verified = state_.verified_count();
    r_.by_proposer.assign(mixture_ ? mixture_->components().size() : 1, {0, 0});
    for (const auto& at : state_.attempts) {
      const auto i = static_cast<std::size_t>(at.proposer);
      if (i < r_.by_proposer.size())
        ++r_.by_proposer[i].first, r_.by_proposer[i].second += at.verified ? 1 : 0;
    }
    if (!failure.empty())
      throw InvalidInput(failure + " (the attempts done so far are saved in " + r_.out_file +
                         "; run the same command again to continue)");
    return r_;
  }

 private:
  bool stopped() const { return s_.stop != nullptr && s_.stop->load(); }
  bool mine(std::uint64_t j) const {
    return j % static_cast<std::uint64_t>(share_.count) == static_cast<std::uint64_t>(share_.index);
  }
  /// The mixture component of guess g (the same for recovered and new attempts: the journal
  /// does not store it, the allocation does not change).
  std::int8_t proposer_of(std::int32_t guess) const {
    return static_cast<std::int8_t>(mixture_ ? mixture_->component_of(s_.guesses, guess) : 0);
  }

  /// What earlier runs recorded: FILE (a finished or checkpointed run, or an MPI merge), this
  /// rank's own file, rank files of earlier MPI runs with any number of ranks (so an MPI
  /// collection resumes with another rank count, or without MPI), and the journals.
  void recover() {
    const auto adopt = [&](Attempt&& at) {
      if (at.job >= total_jobs_ || !done_.insert(at.job).second) return;
      at.proposer = proposer_of(at.guess);
      state_.attempts.push_back(std::move(at));
      ++r_.recovered;
    };
    remove_orphaned_temporaries(s_.out);
    std::vector<std::string> sources{s_.out};
    if (r_.out_file != s_.out) sources.push_back(r_.out_file);
    stale_ = rank_files(s_.out, false);
    stale_journals_ = rank_files(s_.out, true);
    for (const auto& f : stale_)
      if (f != r_.out_file) sources.push_back(f);
    for (const std::string& f : sources) {
      if (!file_exists(f)) continue;
      Dataset prev = read_dataset(f);
      if (prev.info.collection_key != r_.key) {
        const std::string what =
            key_differences(prev.info, prev.conditions, r_.info, s_.conditions);
        throw InvalidInput("--out " + f + " holds a different collection (task '" + prev.info.task +
                           "', command: " + prev.info.command +
                           "): " + (what.empty() ? "the generator's model or data differ" : what) +
                           "; use another --out, or delete it to start over");
      }
      for (auto& at : prev.attempts) adopt(std::move(at));
    }
    std::vector<Attempt> from_journal;
    for (const auto& f : stale_journals_)
      if (f != r_.out_file + ".journal") AttemptJournal(f, r_.key, n_, &from_journal);
    journal_ =
        std::make_unique<AttemptJournal>(r_.out_file + ".journal", r_.key, n_, &from_journal);
    // Only rewrite FILE when it lacks something (a no-op rerun leaves a complete file, and its
    // hash, untouched: other collections may use it as their --data).
    dirty_ = !from_journal.empty() || !file_exists(r_.out_file) || !stale_.empty();
    for (auto& at : from_journal) adopt(std::move(at));
    for (std::uint64_t j = 0; j < total_jobs_; ++j)
      if (mine(j)) {
        ++r_.share_jobs;
        r_.share_done += done_.count(j);
      }
    for (const auto& at : state_.attempts) successes_ += at.verified ? 1 : 0;
  }

  void checkpoint() {
    if (!dirty_) return;
    dirty_ = false;
    const auto t0 = Clock::now();
    struct Account {  // adds the checkpoint's time however it ends
      double& sum;
      Clock::time_point start;
      ~Account() { sum += seconds_since(start); }
    } account{r_.checkpoint_s, t0};
    std::sort(state_.attempts.begin(), state_.attempts.end(),
              [](const Attempt& x, const Attempt& y) { return x.job < y.job; });
    journal_->sync();
    write_dataset(r_.out_file, state_);
    journal_->reset();
    last_checkpoint_ = Clock::now();
    // Checkpoints rewrite the whole file: keep them to <= 5% of the wall time.
    checkpoint_every_ = std::max(s_.checkpoint_s, 20.0 * seconds_since(t0));
  }

  void record(const JobResult& r, std::uint64_t job, const Job& j, std::uint64_t seed,
              const ProgressFn& progress) {
    // The solve's outcome as a record (as `dsrun run` records it), kept as the dataset's attempt.
    ExperimentRecord rec;
    rec.index = static_cast<int>(job);
    rec.condition = j.condition;
    rec.sample = static_cast<int>(job % m_);
    rec.job = r;
    rec.success = is_success(r.result.status, r.final);
    Attempt at =
        attempt_from_record(rec, job, seed, proposer_of(rec.sample), n_);  // x: NaN if none
    if (is_failure(r.result.status)) {
      auto& f = r_.failures[std::string(to_string(r.result.status))];
      if (f.first++ == 0) f.second = r.error.empty() ? r.result.solver_message : r.error;
    }
    if (std::isfinite(r.result.wall_time_s)) r_.solve_s += r.result.wall_time_s;
    const auto t_journal = Clock::now();
    journal_->append(at);
    r_.journal_s += seconds_since(t_journal);
    dirty_ = true;
    successes_ += at.verified ? 1 : 0;
    done_.insert(at.job);
    state_.attempts.push_back(std::move(at));
    ++r_.share_done;
    ++r_.new_attempts;
    if (progress) progress(r_.share_done, r_.share_jobs, successes_);
    if (seconds_since(last_checkpoint_) >= checkpoint_every_) {
      const double before = r_.checkpoint_s;
      checkpoint();
      r_.checkpoint_in_pool_s += r_.checkpoint_s - before;
    }
  }

  void loop(WorkerPool& pool, const ProgressFn& progress) {
    // Batches of jobs so that memory stays flat; large, because the workers idle at the end of
    // a batch while its slowest solve finishes.
    const std::size_t batch_size = static_cast<std::size_t>(std::max(1024, 64 * r_.workers));
    std::vector<Job> batch;
    std::vector<std::uint64_t> batch_job, batch_seed;
    const auto run_batch = [&] {
      if (batch.empty()) return;
      const auto t_pool = Clock::now();
      pool.run(batch, [&](const JobResult& r, std::size_t) {
        const auto pos = static_cast<std::size_t>(r.index);
        record(r, batch_job[pos], batch[pos], batch_seed[pos], progress);
      });
      r_.pool_s += seconds_since(t_pool);
      batch.clear(), batch_job.clear(), batch_seed.clear(), batch_hint_.clear();
    };
    // Rounds of `per_round` guesses of every condition (one round: condition by condition).
    const std::uint64_t per_round =
        s_.interleave > 0 ? std::min<std::uint64_t>(static_cast<std::uint64_t>(s_.interleave), m_)
                          : m_;
    std::map<std::uint64_t, Guesses> guesses;  // the conditions in flight
    for (std::uint64_t first = 0; first < m_ && !stopped(); first += per_round)
      for (std::uint64_t c = 0; c < s_.conditions.size() && !stopped(); ++c) {
        std::vector<std::uint64_t> todo;
        for (std::uint64_t g = first; g < std::min(first + per_round, m_); ++g)
          if (mine(c * m_ + g) && !done_.count(c * m_ + g)) todo.push_back(c * m_ + g);
        if (todo.empty()) continue;
        const std::uint64_t gseed = derive_seed(s_.seed, c);
        if (!guesses.count(c)) generate_from(c, guesses);
        for (std::uint64_t j : todo) {
          Job job;
          job.index = static_cast<int>(batch.size());
          job.condition = static_cast<int>(c);
          job.y = s_.conditions[c];
          job.x0 = guesses[c].row(static_cast<int>(j % m_));
          batch.push_back(std::move(job));
          batch_job.push_back(j);
          batch_seed.push_back(gseed);
          batch_hint_.push_back(
              p_.generator->hint_of_row(static_cast<int>(m_), static_cast<int>(j % m_)));
          if (batch.size() >= batch_size) run_batch();
          if (stopped()) break;
        }
        if (per_round == m_) guesses.erase(c);  // condition by condition: not needed again
      }
    if (!stopped()) run_batch();
  }

  /// The guesses of a condition that this process still has to solve: rows `rows` (ascending)
  /// of the condition's m guesses.
  struct Guesses {
    std::vector<int> rows;
    Mat x;
    Vec row(int g) const {
      const auto it = std::lower_bound(rows.begin(), rows.end(), g);
      return x.row(it - rows.begin()).transpose();
    }
  };

  /// The guesses of condition c (its seed: derive_seed(seed, c)) that are this process's and
  /// not yet done: those are the only ones generated.
  std::vector<int> rows_to_do(std::uint64_t c) const {
    std::vector<int> rows;
    for (std::uint64_t g = 0; g < m_; ++g)
      if (mine(c * m_ + g) && !done_.count(c * m_ + g)) rows.push_back(static_cast<int>(g));
    return rows;
  }

  /// Generates the guesses of condition c and of the next conditions not generated yet, about
  /// kBatchRows rows in all, in one generate_many (a learned generator's batch), and checks them.
  void generate_from(std::uint64_t c, std::map<std::uint64_t, Guesses>& guesses) {
    constexpr std::size_t kBatchRows = 512;
    std::vector<GuessRequest> req;
    std::vector<std::uint64_t> which;
    std::size_t rows = 0;
    for (std::uint64_t d = c; d < s_.conditions.size() && (d == c || rows < kBatchRows); ++d) {
      if (guesses.count(d)) continue;
      GuessRequest r{s_.conditions[d], s_.guesses, derive_seed(s_.seed, d), rows_to_do(d)};
      if (r.rows.empty() && d != c) continue;
      rows += r.rows.size();
      req.push_back(std::move(r));
      which.push_back(d);
    }
    const auto t_gen = Clock::now();
    std::vector<Mat> x = p_.generator->generate_many(*p_.task, req);
    r_.sampling_s += seconds_since(t_gen);
    if (x.size() != req.size())
      throw InvalidInput("generator '" + p_.generator_info.name + "' answered " +
                         std::to_string(x.size()) + " of " + std::to_string(req.size()) +
                         " conditions");
    for (std::size_t i = 0; i < req.size(); ++i) {
      if (x[i].rows() != static_cast<Eigen::Index>(req[i].rows.size()) || x[i].cols() != n_)
        throw InvalidInput("generator '" + p_.generator_info.name + "' returned a " +
                           std::to_string(x[i].rows()) + "x" + std::to_string(x[i].cols()) +
                           " matrix, expected " + std::to_string(req[i].rows.size()) + "x" +
                           std::to_string(n_));
      guesses[which[i]] = Guesses{std::move(req[i].rows), std::move(x[i])};
    }
  }

  const Plugins& p_;
  const CollectSettings& s_;
  std::vector<StartHint> batch_hint_;  // the start hint of each job of the batch in flight
  const int n_;
  const std::uint64_t m_, total_jobs_;
  const Shard share_;  ///< this process's share: the user's shard split over the ranks
  const MixtureGenerator* mixture_;
  CollectReport r_;
  Dataset state_;
  std::unordered_set<std::uint64_t> done_;
  std::vector<std::string> stale_, stale_journals_;
  std::unique_ptr<AttemptJournal> journal_;
  bool dirty_ = false;
  int successes_ = 0;
  Clock::time_point last_checkpoint_;
  double checkpoint_every_ = 60.0;
};

}  // namespace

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
    throw InvalidInput("--shard " + s + ": expected i/N with 0 <= i < N, e.g. 3/16");
  }
  if (sh.count < 1 || sh.index < 0 || sh.index >= sh.count)
    throw InvalidInput("--shard " + s + ": expected i/N with 0 <= i < N, e.g. 3/16");
  return sh;
}

std::vector<Vec> sampled_conditions(const Task& task, std::uint64_t seed, int count) {
  Rng rng(derive_seed(seed, kConditionStream));
  std::vector<Vec> out;
  for (int c = 0; c < count; ++c) out.push_back(task.sample_condition(rng));
  return out;
}

void check(const CollectSettings& s) {
  if (s.out.empty())
    throw InvalidInput("dsrun collect needs --out FILE (the HDF5 dataset, e.g. two_car.h5)");
  if (s.guesses < 1)
    throw InvalidInput("--guesses " + std::to_string(s.guesses) +
                       ": expected at least 1 guess per condition");
  if (!(s.checkpoint_s > 0))
    throw InvalidInput("--checkpoint: expected a positive number of seconds");
  if (s.interleave < 0)
    throw InvalidInput("--interleave " + std::to_string(s.interleave) +
                       ": expected 0 (condition by condition) or K >= 1 guesses per round");
  if (s.shard.count < 1 || s.shard.index < 0 || s.shard.index >= s.shard.count)
    throw InvalidInput("--shard " + std::to_string(s.shard.index) + "/" +
                       std::to_string(s.shard.count) + ": expected i/N with 0 <= i < N");
  if (s.ranks < 1 || s.rank < 0 || s.rank >= s.ranks)
    throw InvalidInput("collect: rank " + std::to_string(s.rank) + " of " +
                       std::to_string(s.ranks));
}

CollectReport collect(const Plugins& plugins, const CollectSettings& settings,
                      const ProgressFn& progress, const CollectStartFn& on_start) {
  check(settings);
  if (settings.conditions.empty()) throw InvalidInput("collect: no conditions to collect on");
  plugins.generator->prepare(*plugins.task);
  Collection c(plugins, settings);
  return c.run(progress, on_start);
}

Dataset merge_rank_files(const CollectReport& report, const CollectSettings& s,
                         const std::vector<Vec>& conditions) {
  Dataset merged;
  merged.info = report.info;
  merged.info.created_utc = utc_timestamp();
  merged.conditions = conditions;
  std::set<std::uint64_t> seen;
  std::vector<std::string> parts;
  for (int r = 0; r < s.ranks; ++r) parts.push_back(rank_file(s.out, r, s.ranks));
  if (file_exists(s.out)) parts.insert(parts.begin(), s.out);
  for (const auto& f : parts) {
    Dataset d = read_dataset(f, report.info.task);
    if (d.info.collection_key != report.key)
      throw InvalidInput("MPI merge: " + f + " holds a different collection");
    for (auto& at : d.attempts)
      if (seen.insert(at.job).second) merged.attempts.push_back(std::move(at));
  }
  std::sort(merged.attempts.begin(), merged.attempts.end(),
            [](const Attempt& x, const Attempt& y) { return x.job < y.job; });
  write_dataset(s.out, merged);
  for (const auto& f : rank_files(s.out, false))  // rank files of other rank counts: adopted
    if (std::find(parts.begin(), parts.end(), f) == parts.end()) ::unlink(f.c_str());
  const std::string mine = "-of-" + std::to_string(s.ranks) + ".journal";
  for (const auto& f : rank_files(s.out, true))  // journals of other rank counts: adopted
    if (f.find(mine) == std::string::npos) ::unlink(f.c_str());
  return merged;
}

void remove_rank_file(const CollectReport& report) {
  ::unlink((report.out_file + ".journal").c_str());
  ::unlink(report.out_file.c_str());
}

}  // namespace ds
