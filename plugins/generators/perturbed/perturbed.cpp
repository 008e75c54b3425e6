// Generator plugin "perturbed": verified optima of the same condition, perturbed.
//
// The yardstick for every generator (the warm-start curve) and the oracle of the benchmarks:
// reads the records of an earlier `dsrun --out DIR` run (DIR/records.jsonl), keeps its verified
// solutions (success = true) grouped by condition y, and for a condition y proposes one of y's
// optima (uniformly at random) with every variable moved by a normal N(0, (sigma * range)^2),
// clipped into the box. sigma = 0 gives the optima themselves.
//
// Options: reference (path of records.jsonl, required), sigma (fraction of each variable's range,
// default 0.01), hint (auto|unknown|near_optimal: auto = near_optimal when sigma <= 0.05).
// A condition without a reference optimum is an error naming the condition.
//
//   dsrun --task two_car --generator perturbed --generator-opt reference=ref/records.jsonl
//         --generator-opt sigma=0.01 --solver ipopt --samples 100   (one command line)
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "diffusolve/experiment/records.hpp"
#include "diffusolve/generator.hpp"
#include "diffusolve/metrics.hpp"
#include "diffusolve/plugin.hpp"
#include "diffusolve/provenance.hpp"

namespace {

class Perturbed final : public ds::Generator {
 public:
  Perturbed() {
    options_ = ds::OptionSet({
        {"reference", ds::OptionType::kString, "",
         "records.jsonl of a run whose verified solutions are the reference optima"},
        {"sigma",
         ds::OptionType::kDouble,
         "0.01",
         "standard deviation of the perturbation, as a fraction of each variable's range",
         {},
         0.0,
         10.0},
        {"hint",
         ds::OptionType::kString,
         "auto",
         "start hint handed to the solver (auto: near_optimal when sigma <= 0.05)",
         {"auto", "unknown", "near_optimal"}},
    });
  }
  std::string name() const override { return "perturbed"; }

  void prepare(const ds::Task& task) override {
    const std::string path = options_.get_string("reference");
    if (path.empty())
      throw ds::InvalidInput(
          "generator 'perturbed' needs --generator-opt reference=DIR/records.jsonl (the records "
          "of a run with verified solutions)");
    optima_.clear();
    std::vector<ds::ExperimentRecord> records;
    try {
      records =
          ds::read_records(path);  // the one record schema (diffusolve/experiment/records.hpp)
    } catch (const ds::InvalidInput& e) {
      throw ds::InvalidInput(std::string("generator 'perturbed': ") + e.what());
    }
    for (const ds::ExperimentRecord& r : records) {
      const ds::Vec& x = r.job.result.x;
      if (!r.success || x.size() == 0 || r.y.size() == 0) continue;
      if (x.size() != task.num_variables() || r.y.size() != task.num_conditions())
        throw ds::InvalidInput(
            "generator 'perturbed': " + path + " record " + std::to_string(r.index) +
            " has x of size " + std::to_string(x.size()) + " and y of size " +
            std::to_string(r.y.size()) + ", task '" + task.name() + "' expects " +
            std::to_string(task.num_variables()) + " and " + std::to_string(task.num_conditions()));
      optima_[std::vector<double>(r.y.data(), r.y.data() + r.y.size())].emplace_back(
          x.data(), x.data() + x.size());
    }
    if (optima_.empty())
      throw ds::InvalidInput("generator 'perturbed': " + path +
                             " holds no verified solution (success = true)");
    provenance_ = "reference " + path + " sha256 " + ds::sha256_file(path);
  }

  ds::Mat generate(const ds::Task& task, const ds::Vec& y, int count, std::uint64_t seed) override {
    if (count < 0) throw ds::InvalidInput("generator 'perturbed': count must be >= 0");
    const std::vector<double> key(y.data(), y.data() + y.size());
    auto it = optima_.find(key);
    // Else "the same condition" (diffusolve/metrics.hpp): round-off in y written as text.
    for (auto cand = optima_.begin(); it == optima_.end() && cand != optima_.end(); ++cand)
      if (ds::same_condition(
              Eigen::Map<const ds::Vec>(cand->first.data(), static_cast<Eigen::Index>(key.size())),
              y))
        it = cand;
    if (it == optima_.end())
      throw ds::InvalidInput(
          "generator 'perturbed': the reference has no verified optimum for "
          "this condition (run the reference on the same conditions)");
    const double sigma = options_.get_double("sigma");
    const ds::Vec& lo = task.lower_bounds();
    const ds::Vec& hi = task.upper_bounds();
    ds::Rng rng(seed);
    ds::Mat m(count, task.num_variables());
    for (int r = 0; r < count; ++r) {
      const auto& x = it->second[rng.below(it->second.size())];
      for (int c = 0; c < task.num_variables(); ++c) {
        const double v = x[c] + sigma * (hi[c] - lo[c]) * rng.normal();
        m(r, c) = std::min(hi[c], std::max(lo[c], v));
      }
    }
    return m;
  }

  ds::StartHint hint() const override {
    const std::string h = options_.get_string("hint");
    if (h == "near_optimal") return ds::StartHint::kNearOptimal;
    if (h == "unknown") return ds::StartHint::kUnknown;
    return options_.get_double("sigma") <= 0.05 ? ds::StartHint::kNearOptimal
                                                : ds::StartHint::kUnknown;
  }
  std::string provenance() const override { return provenance_; }

 private:
  std::map<std::vector<double>, std::vector<std::vector<double>>> optima_;
  std::string provenance_;
};

}  // namespace

DS_GENERATOR_PLUGIN(Perturbed, "perturbed",
                    "verified optima of the same condition, perturbed by sigma x range (oracle)")
