// diffusolve/options.hpp — options as data: every task, solver and generator declares its options
// (name, type, default, documentation), and values arrive as strings from the CLI
// (`--solver-opt tol=1e-6`) or as typed values from code.
//
// Example:
//   ds::OptionSet opts({{"tol", ds::OptionType::kDouble, "1e-8", "KKT tolerance"},
//                       {"max_iter", ds::OptionType::kInt, "3000", "iteration limit"}});
//   opts.set("tol", "1e-6");            // throws ds::InvalidInput naming the option on bad input
//   double tol = opts.get_double("tol");
#pragma once

#include <map>
#include <string>
#include <vector>

#include "diffusolve/types.hpp"

namespace ds {

enum class OptionType { kInt, kDouble, kBool, kString };
std::string_view to_string(OptionType t);

struct OptionSpec {
  std::string name;
  OptionType type = OptionType::kString;
  std::string default_value;  ///< as text, parsed like a user value
  std::string doc;
  std::vector<std::string> choices;  ///< kString only: allowed values (empty = any)
  double min = -1e300;               ///< kInt/kDouble: inclusive range
  double max = 1e300;
};

/// Declared options and their current values. Values are validated on set().
class OptionSet {
 public:
  OptionSet() = default;
  explicit OptionSet(std::vector<OptionSpec> specs);

  const std::vector<OptionSpec>& specs() const { return specs_; }
  bool has(const std::string& name) const;
  /// Parses and stores a value; throws InvalidInput naming the option, the value and what was
  /// expected (type, range, choices), or listing the known options for an unknown name.
  void set(const std::string& name, const std::string& value);
  /// Parses "name=value" (as given to --solver-opt).
  void set_assignment(const std::string& assignment);
  std::string get_string(const std::string& name) const;
  double get_double(const std::string& name) const;
  long long get_int(const std::string& name) const;
  bool get_bool(const std::string& name) const;
  /// Current values as text, for provenance.
  std::map<std::string, std::string> values() const { return values_; }
  /// True when the value was set explicitly (not the default).
  bool is_set(const std::string& name) const;

 private:
  const OptionSpec& spec(const std::string& name) const;
  std::vector<OptionSpec> specs_;
  std::map<std::string, std::string> values_;
  std::map<std::string, bool> explicit_;
};

/// Base for everything that has options.
class Configurable {
 public:
  virtual ~Configurable() = default;
  OptionSet& options() { return options_; }
  const OptionSet& options() const { return options_; }
  /// Called after options changed (e.g. to resize a task whose dimensions depend on them).
  virtual void options_changed() {}
  void set_option(const std::string& name, const std::string& value) {
    options_.set(name, value);
    options_changed();
  }

 protected:
  OptionSet options_;
};

}  // namespace ds
