// Generator plugin "nearest": initial guesses drawn from a dataset's verified solutions of the
// conditions nearest to y: the nearest-neighbour baseline a learned generator has to beat.
//
// The distance between conditions is Euclidean on y scaled to [0, 1] over the dataset's
// condition box. For condition y and `count` guesses, the pool is max(count, `pool`) verified
// solutions of the nearest conditions, nearest first: each condition's solutions whole, the last
// condition's a seeded subset when they do not all fit. The guesses are `count` of the pool,
// drawn without replacement, in a seeded order. With `pool` 0 they are thus the nearest
// condition's solutions, then the next one's, and so on. A condition equal to y counts like any
// other (the protocol's test conditions are not in the shipped training sets: the nearest one is
// 13-26% of the box away on two_car, bench/results/two_car/condition_distance.txt).
//
// Options: data (an HDF5 dataset from `dsrun collect` / `dsrun data filter`; default: the task's
// shipped solution bank <task>/train.h5; `dsrun --data FILE` sets it), pool (the least number
// of solutions to draw from, default 0: just `count`), hint (near_optimal, the default, hands
// the guesses to the solver's warm profile under profile=auto, as the learned generators do).
//
//   dsrun --task two_car --generator nearest --samples 600
//   dsrun --task two_car --generator nearest --generator-opt pool=50 --data my_collection.h5
#include <algorithm>
#include <cstdint>
#include <numeric>
#include <string>
#include <vector>

#include "../common/solution_bank.hpp"
#include "diffusolve/generator.hpp"
#include "diffusolve/plugin.hpp"
#include "diffusolve/provenance.hpp"

namespace {

class Nearest final : public ds::Generator {
 public:
  Nearest() {
    options_ = ds::OptionSet({
        {"data", ds::OptionType::kString, "",
         "dataset (HDF5) whose verified solutions are drawn from; empty: the task's shipped bank "
         "<task>/train.h5"},
        {"pool",
         ds::OptionType::kInt,
         "0",
         "least number of solutions (of the nearest conditions, taken whole) the guesses of a "
         "condition are drawn from without replacement; 0: the guesses' count",
         {},
         0,
         1e9},
        {"hint",
         ds::OptionType::kString,
         "near_optimal",
         "start hint handed to the solver (near_optimal: its warm profile under profile=auto)",
         {"unknown", "near_optimal"}},
    });
  }
  std::string name() const override { return "nearest"; }

  ds::StartHint hint() const override {
    return options_.get_string("hint") == "near_optimal" ? ds::StartHint::kNearOptimal
                                                         : ds::StartHint::kUnknown;
  }

  void prepare(const ds::Task& task) override {
    const ds::generators::SolutionBank bank =
        ds::generators::open_solution_bank(task, options_.get_string("data"), name());
    const ds::Dataset& d = bank.data;
    lower_ = d.info.condition_lower;
    scale_ = d.info.condition_upper - d.info.condition_lower;
    for (Eigen::Index i = 0; i < scale_.size(); ++i)
      if (!(scale_[i] > 0)) scale_[i] = 1.0;  // a fixed condition entry: unscaled
    conditions_.clear();
    scaled_.clear();
    solutions_.assign(d.conditions.size(), {});
    for (const auto& a : d.attempts)
      if (a.verified && a.x.allFinite() && a.condition >= 0 &&
          static_cast<std::size_t>(a.condition) < d.conditions.size())
        solutions_[a.condition].push_back(a.x);
    std::size_t total = 0;
    for (std::size_t c = 0; c < d.conditions.size(); ++c) {
      if (solutions_[c].empty()) continue;
      conditions_.push_back(static_cast<int>(c));
      scaled_.push_back((d.conditions[c] - lower_).cwiseQuotient(scale_));
      total += solutions_[c].size();
    }
    provenance_ = "dataset " + bank.path + " sha256 " + ds::sha256_file(bank.path) + " (" +
                  std::to_string(total) + " verified solutions over " +
                  std::to_string(conditions_.size()) + " conditions)";
  }

  ds::Mat generate(const ds::Task& task, const ds::Vec& y, int count, std::uint64_t seed) override {
    if (count < 0) throw ds::InvalidInput("generator 'nearest': count must be >= 0");
    if (conditions_.empty())
      throw ds::InvalidInput("generator 'nearest': prepare() was not called");
    if (y.size() != lower_.size())
      throw ds::InvalidInput("generator 'nearest': condition of size " + std::to_string(y.size()) +
                             ", the dataset's have " + std::to_string(lower_.size()));
    const ds::Vec z = (y - lower_).cwiseQuotient(scale_);
    std::vector<double> dist(conditions_.size());
    for (std::size_t i = 0; i < conditions_.size(); ++i) dist[i] = (scaled_[i] - z).squaredNorm();
    std::vector<std::size_t> order(conditions_.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return dist[a] < dist[b]; });
    const std::size_t want = std::max<std::size_t>(
        static_cast<std::size_t>(count), static_cast<std::size_t>(options_.get_int("pool")));
    // The pool: the nearest conditions' solutions, nearest first, the last condition's a seeded
    // subset when it does not fit whole. Then `count` of the pool, drawn without replacement.
    ds::Rng rng(seed);
    const auto shuffle = [&rng](std::vector<const ds::Vec*>& v) {  // seeded Fisher-Yates
      for (std::size_t i = 0; i + 1 < v.size(); ++i)
        std::swap(v[i], v[i + rng.below(v.size() - i)]);
    };
    std::vector<const ds::Vec*> pool;
    for (std::size_t i : order) {
      if (pool.size() >= want) break;
      std::vector<const ds::Vec*> these;
      for (const auto& x : solutions_[conditions_[i]]) these.push_back(&x);
      if (pool.size() + these.size() > want) {
        shuffle(these);
        these.resize(want - pool.size());
      }
      pool.insert(pool.end(), these.begin(), these.end());
    }
    shuffle(pool);
    // Fewer solutions in the whole dataset than guesses: rows repeat, in the pool's order.
    ds::Mat m(count, task.num_variables());
    for (int r = 0; r < count; ++r)
      m.row(r) = pool[static_cast<std::size_t>(r) % pool.size()]->transpose();
    return m;
  }

  std::string provenance() const override { return provenance_; }

 private:
  ds::Vec lower_, scale_;
  std::vector<int> conditions_;                  // dataset rows with at least one verified solution
  std::vector<ds::Vec> scaled_;                  // their y on [0, 1]
  std::vector<std::vector<ds::Vec>> solutions_;  // verified x per dataset condition row
  std::string provenance_;
};

}  // namespace

DS_GENERATOR_PLUGIN(Nearest, "nearest",
                    "verified solutions of a dataset's conditions nearest to y (nearest neighbour)")
