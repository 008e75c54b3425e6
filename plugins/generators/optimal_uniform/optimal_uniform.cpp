// Generator plugin "optimal-uniform": initial guesses drawn uniformly from a dataset's verified
// solutions, of any condition (the paper's "optimal uniform" baseline).
//
// Options: data (an HDF5 dataset from `dsrun collect` / `dsrun data filter`; default: the task's
// shipped solution bank <task>/train.h5 on the data search path, see data/README.md).
// `dsrun --data FILE` sets the option. The dataset must belong to the task (name and dimensions);
// a dataset without a verified solution is an error.
//
//   dsrun --task two_car --generator optimal-uniform --samples 600
//   dsrun --task two_car --generator optimal-uniform --data my_collection.h5
#include <string>
#include <vector>

#include "diffusolve/generator.hpp"
#include "diffusolve/plugin.hpp"
#include "diffusolve/provenance.hpp"
#include "diffusolve/solution_bank.hpp"

namespace {

class OptimalUniform final : public ds::Generator {
 public:
  OptimalUniform() {
    options_ = ds::OptionSet({
        {"data", ds::OptionType::kString, "",
         "dataset (HDF5) whose verified solutions are sampled; empty: the task's shipped bank "
         "<task>/train.h5"},
    });
  }
  std::string name() const override { return "optimal-uniform"; }

  void prepare(const ds::Task& task) override {
    const ds::SolutionBank bank = ds::open_solution_bank(task, options_.get_string("data"), name());
    solutions_.clear();
    for (const auto& a : bank.data.attempts)
      if (a.verified && a.x.allFinite()) solutions_.push_back(a.x);
    if (solutions_.empty())
      throw ds::InvalidInput("generator 'optimal-uniform': dataset " + bank.path +
                             " holds no verified solution");
    provenance_ = "dataset " + bank.path + " sha256 " + ds::sha256_file(bank.path) + " (" +
                  std::to_string(solutions_.size()) + " verified solutions)";
  }

  ds::Mat generate(const ds::Task& task, const ds::Vec& y, int count, std::uint64_t seed) override {
    (void)y;  // any condition: the paper's baseline ignores y
    if (count < 0) throw ds::InvalidInput("generator 'optimal-uniform': count must be >= 0");
    if (solutions_.empty())
      throw ds::InvalidInput("generator 'optimal-uniform': prepare() was not called");
    ds::Rng rng(seed);
    ds::Mat m(count, task.num_variables());
    for (int r = 0; r < count; ++r) m.row(r) = solutions_[rng.below(solutions_.size())].transpose();
    return m;
  }

  std::string provenance() const override { return provenance_; }

 private:
  std::vector<ds::Vec> solutions_;
  std::string provenance_;
};

}  // namespace

DS_GENERATOR_PLUGIN(OptimalUniform, "optimal-uniform",
                    "verified solutions of a dataset (any condition), drawn uniformly")
