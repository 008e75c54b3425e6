// Generator plugin "file": initial guesses written by any program (a PyTorch model in Python, a
// homotopy script, another framework), read from an HDF5 file with datasets `x0` (N x n,
// float64 or float32) and `y` (N x k): see diffusolve/guess_file.hpp.
//
// For condition y_c and `count` guesses it returns the first `count` rows whose y equals y_c
// (within 1e-9 relative per entry), in file order. Too few such rows, or none, is an error
// naming the condition and how many rows there are. The seed does not change which rows: a file
// is one fixed set of guesses (write more rows than a run needs per condition).
//
// Options: path (required), hint (none | near_optimal: what the guesses are, for the solver's
// warm-start profile; default none).
//
//   dsrun --task two_car --generator file --generator-opt path=G.h5 --samples 200
#include <string>

#include "diffusolve/generator.hpp"
#include "diffusolve/guess_file.hpp"
#include "diffusolve/plugin.hpp"
#include "diffusolve/provenance.hpp"

namespace {

std::string condition_text(const ds::Vec& y) {
  std::string s;
  for (Eigen::Index i = 0; i < y.size(); ++i) s += (i ? ", " : "") + std::to_string(y[i]);
  return "(" + s + ")";
}

class File final : public ds::Generator {
 public:
  File() {
    options_ = ds::OptionSet({
        {"path", ds::OptionType::kString, "", "HDF5 file with datasets x0 (N x n) and y (N x k)"},
        {"hint",
         ds::OptionType::kString,
         "none",
         "what the guesses are: none, or near_optimal (the solvers then use their warm profile)",
         {"none", "near_optimal"}},
    });
  }
  std::string name() const override { return "file"; }

  void prepare(const ds::Task& task) override {
    const std::string path = options_.get_string("path");
    if (path.empty())
      throw ds::InvalidInput(
          "generator 'file' needs --generator-opt path=G.h5 (datasets x0 and y, e.g. written "
          "with h5py)");
    file_ = ds::read_guess_file(path, task.num_variables(), task.num_conditions());
    provenance_ = "guess file " + path + " sha256 " + ds::sha256_file(path) + " (" +
                  std::to_string(file_.x0.rows()) + " rows)";
  }

  ds::Mat generate(const ds::Task& task, const ds::Vec& y, int count, std::uint64_t) override {
    if (count < 0) throw ds::InvalidInput("generator 'file': count must be >= 0");
    if (file_.path.empty()) throw ds::InvalidInput("generator 'file': prepare() was not called");
    const std::vector<Eigen::Index> rows = file_.rows_for(y);
    if (static_cast<int>(rows.size()) < count)
      throw ds::InvalidInput("generator 'file': " + file_.path + " has " +
                             std::to_string(rows.size()) + " rows for the condition y = " +
                             condition_text(y) + ", the run needs " + std::to_string(count) +
                             (rows.empty() ? " (no row of y equals it within 1e-9 relative)" : ""));
    ds::Mat m(count, task.num_variables());
    for (int r = 0; r < count; ++r) m.row(r) = file_.x0.row(rows[static_cast<std::size_t>(r)]);
    return m;
  }

  ds::StartHint hint() const override {
    return options_.get_string("hint") == "near_optimal" ? ds::StartHint::kNearOptimal
                                                         : ds::StartHint::kUnknown;
  }
  std::string provenance() const override { return provenance_; }

 private:
  ds::GuessFile file_;
  std::string provenance_;
};

}  // namespace

DS_GENERATOR_PLUGIN(File, "file",
                    "Initial guesses read from an HDF5 file (x0, y) written by any program")
