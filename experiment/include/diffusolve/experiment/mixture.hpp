// diffusolve/experiment/mixture.hpp — a mixture of generators: `--generator uniform:0.3,dm:0.7`
// (dsrun run, collect and bench).
//
// Each component is a generator plugin with a weight (weights are normalised to sum to 1; a
// name without ":W" has weight 1). Of the `count` guesses of a condition, component i proposes
// a fixed share: floor(w_i count), plus one more for the components with the largest
// remainders (ties: the earlier component), so that guess g of a condition always comes from
// the same component (component_of) whatever else is running. Component i's rows are the next
// block of the matrix, drawn with the seed derive_seed(seed, i + 1).
//
// Options: every option NAME of component C is the mixture's option "C.NAME", e.g.
//   dsrun collect --generator uniform:0.3,dm:0.7 --generator-opt dm.model=round1/dm.h5
// hint() is near_optimal only when every component's is; hint_of_row() gives each guess its own
// component's (run, bench and collect solve every guess with it).
//
// Example:
//   ds::MixtureGenerator mix("uniform:0.3,dm:0.7");   // loads both plugins
//   mix.set_option("dm.model", "round1/dm.h5");
//   mix.prepare(task);
//   ds::Mat guesses = mix.generate(task, y, 10, seed);  // rows 0-2 uniform, 3-9 dm
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "diffusolve/generator.hpp"
#include "diffusolve/loader.hpp"

namespace ds {

/// True when a --generator value names a mixture (has ',' or ':').
bool is_mixture_spec(const std::string& spec);

/// (name, weight) of each component of SPEC, weights normalised. Throws ds::InvalidInput naming
/// the flag for an empty name, a weight that is not a finite number > 0, or a name given twice.
std::vector<std::pair<std::string, double>> parse_mixture_spec(const std::string& spec);

class MixtureGenerator final : public ds::Generator {
 public:
  struct Component {
    std::string name;
    double weight = 0.0;
    std::shared_ptr<ds::Generator> generator;
    ds::PluginDescription info;
  };
  /// Loads every component's plugin.
  explicit MixtureGenerator(const std::string& spec);

  std::string name() const override { return name_; }
  void prepare(const ds::Task& task) override;
  ds::Mat generate(const ds::Task& task, const ds::Vec& y, int count, std::uint64_t seed) override;
  ds::StartHint hint() const override;
  /// The hint of the component that proposes the row.
  ds::StartHint hint_of_row(int count, int row) const override;
  std::string provenance() const override;
  void options_changed() override;

  const std::vector<Component>& components() const { return components_; }
  /// Guesses per component out of `count` (sums to count).
  std::vector<int> allocation(int count) const;
  /// The component that proposes row `row` of a condition's `count` guesses.
  int component_of(int count, int row) const;

 protected:
  /// Each component computes only its own asked rows, of all requests at once (its
  /// generate_many).
  std::vector<ds::Mat> compute_rows(const ds::Task& task,
                                    const std::vector<ds::GuessRequest>& requests) override;

 private:
  std::string name_;
  std::vector<Component> components_;
};

}  // namespace ds
