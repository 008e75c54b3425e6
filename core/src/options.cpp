#include "diffusolve/options.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

namespace ds {
namespace {

std::string range_text(const OptionSpec& s) {
  std::ostringstream os;
  const bool lo = s.min > -1e299, hi = s.max < 1e299;
  if (lo && hi)
    os << " in [" << s.min << ", " << s.max << "]";
  else if (lo)
    os << " >= " << s.min;
  else if (hi)
    os << " <= " << s.max;
  return os.str();
}

std::string expected_text(const OptionSpec& s) {
  switch (s.type) {
    case OptionType::kInt:
      return "an integer" + range_text(s);
    case OptionType::kDouble:
      return "a finite number" + range_text(s);
    case OptionType::kBool:
      return "true/false (also 1/0, yes/no, on/off)";
    case OptionType::kString: {
      if (s.choices.empty()) return "a string";
      std::string c;
      for (const auto& v : s.choices) c += (c.empty() ? "" : ", ") + v;
      return "one of: " + c;
    }
  }
  return "a value";
}

bool parse_bool(const std::string& v, bool& out) {
  if (v == "true" || v == "1" || v == "yes" || v == "on") return out = true, true;
  if (v == "false" || v == "0" || v == "no" || v == "off") return out = false, true;
  return false;
}

bool parse_double(const std::string& v, double& out) {
  if (v.empty()) return false;
  errno = 0;
  char* end = nullptr;
  out = std::strtod(v.c_str(), &end);
  return errno == 0 && end == v.c_str() + v.size() && std::isfinite(out);
}

bool parse_int(const std::string& v, long long& out) {
  if (v.empty()) return false;
  errno = 0;
  char* end = nullptr;
  out = std::strtoll(v.c_str(), &end, 10);
  return errno == 0 && end == v.c_str() + v.size();
}

}  // namespace

std::string_view to_string(OptionType t) {
  switch (t) {
    case OptionType::kInt:
      return "int";
    case OptionType::kDouble:
      return "double";
    case OptionType::kBool:
      return "bool";
    case OptionType::kString:
      return "string";
  }
  return "?";
}

OptionSet::OptionSet(std::vector<OptionSpec> specs) : specs_(std::move(specs)) {
  for (const auto& s : specs_) {
    set(s.name, s.default_value);
    explicit_[s.name] = false;
  }
}

bool OptionSet::has(const std::string& name) const {
  for (const auto& s : specs_)
    if (s.name == name) return true;
  return false;
}

const OptionSpec& OptionSet::spec(const std::string& name) const {
  for (const auto& s : specs_)
    if (s.name == name) return s;
  std::string known;
  for (const auto& s : specs_) known += (known.empty() ? "" : ", ") + s.name;
  throw InvalidInput("unknown option '" + name +
                     "' (known options: " + (known.empty() ? std::string("none") : known) + ")");
}

void OptionSet::set(const std::string& name, const std::string& value) {
  const OptionSpec& s = spec(name);
  const auto bad = [&]() {
    return InvalidInput("option '" + name + "': invalid value '" + value + "' (expected " +
                        expected_text(s) + ")");
  };
  switch (s.type) {
    case OptionType::kInt: {
      long long v = 0;
      if (!parse_int(value, v) || v < s.min || v > s.max) throw bad();
      break;
    }
    case OptionType::kDouble: {
      double v = 0;
      if (!parse_double(value, v) || v < s.min || v > s.max) throw bad();
      break;
    }
    case OptionType::kBool: {
      bool v = false;
      if (!parse_bool(value, v)) throw bad();
      break;
    }
    case OptionType::kString: {
      if (!s.choices.empty()) {
        bool ok = false;
        for (const auto& c : s.choices) ok = ok || c == value;
        if (!ok) throw bad();
      }
      break;
    }
  }
  values_[name] = value;
  explicit_[name] = true;
}

void OptionSet::set_assignment(const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InvalidInput("option assignment '" + assignment + "': expected NAME=VALUE");
  set(assignment.substr(0, eq), assignment.substr(eq + 1));
}

bool OptionSet::is_set(const std::string& name) const {
  auto it = explicit_.find(name);
  return it != explicit_.end() && it->second;
}

std::string OptionSet::get_string(const std::string& name) const {
  spec(name);
  return values_.at(name);
}

double OptionSet::get_double(const std::string& name) const {
  double v = 0;
  parse_double(get_string(name), v);
  return v;
}

long long OptionSet::get_int(const std::string& name) const {
  long long v = 0;
  parse_int(get_string(name), v);
  return v;
}

bool OptionSet::get_bool(const std::string& name) const {
  bool v = false;
  parse_bool(get_string(name), v);
  return v;
}

}  // namespace ds
