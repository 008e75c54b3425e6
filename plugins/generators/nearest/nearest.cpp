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
#include <cstdint>
#include <string>

#include "diffusolve/generator.hpp"
#include "diffusolve/plugin.hpp"
#include "diffusolve/projection.hpp"
#include "diffusolve/provenance.hpp"
#include "diffusolve/solution_bank.hpp"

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
        ds::projection_option(),
    });
  }
  std::string name() const override { return "nearest"; }

  ds::StartHint hint() const override {
    return options_.get_string("hint") == "near_optimal" ? ds::StartHint::kNearOptimal
                                                         : ds::StartHint::kUnknown;
  }

  void prepare(const ds::Task& task) override {
    const ds::SolutionBank bank = ds::open_solution_bank(task, options_.get_string("data"), name());
    nearest_ = ds::NearestSolutions(bank.data);
    provenance_ = "dataset " + bank.path + " sha256 " + ds::sha256_file(bank.path) + " (" +
                  std::to_string(nearest_.solutions()) + " verified solutions over " +
                  std::to_string(nearest_.conditions()) + " conditions)";
  }

  // The lookup itself is ds::NearestSolutions::draw (diffusolve/solution_bank.hpp).
  ds::Mat generate(const ds::Task& task, const ds::Vec& y, int count, std::uint64_t seed) override {
    if (nearest_.conditions() == 0)
      throw ds::InvalidInput("generator 'nearest': prepare() was not called");
    ds::Mat rows =
        nearest_.draw(y, count, static_cast<std::size_t>(options_.get_int("pool")), seed, name());
    ds::project_rows(task, y, rows, static_cast<int>(options_.get_int("project")));
    return rows;
  }

  std::string provenance() const override { return provenance_; }

 private:
  ds::NearestSolutions nearest_;
  std::string provenance_;
};

}  // namespace

DS_GENERATOR_PLUGIN(Nearest, "nearest",
                    "verified solutions of a dataset's conditions nearest to y (nearest neighbour)")
