// Solution banks and nearest-condition lookups (diffusolve/solution_bank.hpp).
#include "diffusolve/solution_bank.hpp"

#include <algorithm>
#include <numeric>
#include <utility>

#include "diffusolve/loader.hpp"
#include "diffusolve/rng.hpp"

namespace ds {

SolutionBank open_solution_bank(const Task& task, std::string path, const std::string& generator,
                                const std::string& source) {
  if (path.empty()) {
    const std::string rel = task.name() + "/train.h5";
    path = find_data_file(rel);
    if (path.empty()) {
      std::string dirs;
      for (const auto& d : data_search_path()) dirs += "\n  " + d;
      throw InvalidInput("generator '" + generator + "': no shipped solution bank " + rel +
                         " for task '" + task.name() + "' on the data search path" +
                         (dirs.empty() ? std::string(" (no data directory found)") : dirs) +
                         "\nmake it with: scripts/build-datasets.sh " + task.name() +
                         " (data/README.md), or pass " + source + " FILE");
    }
  }
  const std::string named = "generator '" + generator + "': " + source + " " + path;
  SolutionBank bank{path, {}};
  try {
    bank.data = read_dataset(path);
  } catch (const InvalidInput& e) {
    throw InvalidInput(named + ": " + e.what());
  }
  check_dataset_dims(bank.data.info, task.name(), task.num_variables(), task.num_conditions(),
                     named);
  if (bank.data.verified_count() == 0)
    throw InvalidInput("generator '" + generator + "': dataset " + path +
                       " holds no verified solution");
  return bank;
}

NearestSolutions::NearestSolutions(const Dataset& d) : n_(d.info.num_variables) {
  lower_ = d.info.condition_lower;
  scale_ = d.info.condition_upper - d.info.condition_lower;
  for (Eigen::Index i = 0; i < scale_.size(); ++i)
    if (!(scale_[i] > 0)) scale_[i] = 1.0;  // a fixed condition entry: unscaled
  std::vector<std::vector<Vec>> by_condition(d.conditions.size());
  for (const auto& a : d.attempts)
    if (a.verified && a.x.allFinite() && a.condition >= 0 &&
        static_cast<std::size_t>(a.condition) < d.conditions.size())
      by_condition[static_cast<std::size_t>(a.condition)].push_back(a.x);
  for (std::size_t c = 0; c < d.conditions.size(); ++c) {
    if (by_condition[c].empty()) continue;
    scaled_.push_back((d.conditions[c] - lower_).cwiseQuotient(scale_));
    raw_.push_back(d.conditions[c]);
    total_ += by_condition[c].size();
    solutions_.push_back(std::move(by_condition[c]));
  }
}

Mat NearestSolutions::draw(const Vec& y, int count, std::size_t pool_size, std::uint64_t seed,
                           const std::string& who) const {
  Mat conditions;
  return draw(y, count, pool_size, seed, who, conditions);
}

Mat NearestSolutions::draw(const Vec& y, int count, std::size_t pool_size, std::uint64_t seed,
                           const std::string& who, Mat& conditions) const {
  if (count < 0) throw InvalidInput("generator '" + who + "': count must be >= 0");
  if (scaled_.empty())
    throw InvalidInput("generator '" + who + "': no verified solution to draw from");
  if (y.size() != lower_.size())
    throw InvalidInput("generator '" + who + "': condition of size " + std::to_string(y.size()) +
                       ", the dataset's have " + std::to_string(lower_.size()));
  const Vec z = (y - lower_).cwiseQuotient(scale_);
  std::vector<double> dist(scaled_.size());
  for (std::size_t i = 0; i < scaled_.size(); ++i) dist[i] = (scaled_[i] - z).squaredNorm();
  std::vector<std::size_t> order(scaled_.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return dist[a] < dist[b]; });
  const std::size_t want = std::max(static_cast<std::size_t>(count), pool_size);
  // The pool: the nearest conditions' solutions, nearest first, the last condition's a seeded
  // subset when it does not fit whole. Then `count` of the pool, drawn without replacement.
  Rng rng(seed);
  using Pick = std::pair<const Vec*, std::size_t>;     // a solution and its condition
  const auto shuffle = [&rng](std::vector<Pick>& v) {  // seeded Fisher-Yates
    for (std::size_t i = 0; i + 1 < v.size(); ++i) std::swap(v[i], v[i + rng.below(v.size() - i)]);
  };
  std::vector<Pick> pool;
  for (std::size_t i : order) {
    if (pool.size() >= want) break;
    std::vector<Pick> these;
    for (const auto& x : solutions_[i]) these.emplace_back(&x, i);
    if (pool.size() + these.size() > want) {
      shuffle(these);
      these.resize(want - pool.size());
    }
    pool.insert(pool.end(), these.begin(), these.end());
  }
  shuffle(pool);
  Mat m(count, n_);
  conditions.resize(count, lower_.size());
  for (int r = 0; r < count; ++r) {
    const Pick& p = pool[static_cast<std::size_t>(r) % pool.size()];
    m.row(r) = p.first->transpose();
    conditions.row(r) = raw_[p.second].transpose();
  }
  return m;
}

}  // namespace ds
