#include "diffusolve/experiment/mixture.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <set>

#include "diffusolve/rng.hpp"

namespace ds {

bool is_mixture_spec(const std::string& spec) {
  return spec.find(',') != std::string::npos || spec.find(':') != std::string::npos;
}

std::vector<std::pair<std::string, double>> parse_mixture_spec(const std::string& spec) {
  const std::string who = "--generator " + spec + ": ";
  std::vector<std::pair<std::string, double>> out;
  std::set<std::string> seen;
  std::size_t start = 0;
  while (start <= spec.size()) {
    const std::size_t comma = std::min(spec.find(',', start), spec.size());
    const std::string part = spec.substr(start, comma - start);
    const std::size_t colon = part.rfind(':');
    const std::string name = colon == std::string::npos ? part : part.substr(0, colon);
    double w = 1.0;
    if (colon != std::string::npos) {
      const std::string wt = part.substr(colon + 1);
      std::size_t used = 0;
      try {
        w = std::stod(wt, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (wt.empty() || used != wt.size() || !std::isfinite(w) || w <= 0)
        throw ds::InvalidInput(who + "weight '" + wt + "' of '" + name +
                               "' is not a number > 0 (expected NAME:WEIGHT,NAME:WEIGHT,...)");
    }
    if (name.empty())
      throw ds::InvalidInput(who + "an empty generator name (expected NAME:WEIGHT,...)");
    if (!seen.insert(name).second) throw ds::InvalidInput(who + "'" + name + "' is named twice");
    out.emplace_back(name, w);
    start = comma + 1;
  }
  double total = 0;
  for (const auto& [n, w] : out) total += w;
  for (auto& [n, w] : out) w /= total;
  return out;
}

MixtureGenerator::MixtureGenerator(const std::string& spec) {
  std::vector<ds::OptionSpec> specs;
  for (const auto& [gname, w] : parse_mixture_spec(spec)) {
    Component c;
    c.name = gname;
    c.weight = w;
    c.generator = ds::load_generator(gname, &c.info);
    c.name = c.generator->name();
    for (const ds::OptionSpec& o : c.generator->options().specs()) {
      ds::OptionSpec p = o;
      p.name = c.name + "." + o.name;
      p.default_value = c.generator->options().get_string(o.name);
      p.doc = "option " + o.name + " of component " + c.name + ": " + o.doc;
      specs.push_back(std::move(p));
    }
    char wt[32];
    std::snprintf(wt, sizeof wt, "%.4g", w);
    name_ += (name_.empty() ? "" : ",") + c.name + ":" + wt;
    components_.push_back(std::move(c));
  }
  options_ = ds::OptionSet(std::move(specs));
}

void MixtureGenerator::options_changed() {
  for (auto& c : components_) {
    const std::string prefix = c.name + ".";
    for (const auto& [k, v] : options_.values())
      if (k.compare(0, prefix.size(), prefix) == 0 && options_.is_set(k))
        c.generator->set_option(k.substr(prefix.size()), v);
  }
}

void MixtureGenerator::prepare(const ds::Task& task) {
  for (auto& c : components_) {
    try {
      c.generator->prepare(task);
    } catch (const ds::InvalidInput& e) {
      throw ds::InvalidInput("mixture component '" + c.name + "': " + e.what());
    }
  }
}

std::vector<int> MixtureGenerator::allocation(int count) const {
  std::vector<int> n(components_.size());
  std::vector<std::pair<double, std::size_t>> rest;
  int given = 0;
  for (std::size_t i = 0; i < components_.size(); ++i) {
    const double share = components_[i].weight * count;
    n[i] = static_cast<int>(std::floor(share));
    given += n[i];
    rest.emplace_back(share - n[i], i);
  }
  // Largest remainders first; equal remainders: the earlier component.
  std::stable_sort(rest.begin(), rest.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  for (std::size_t k = 0; given < count; ++k, ++given) ++n[rest[k % rest.size()].second];
  return n;
}

int MixtureGenerator::component_of(int count, int row) const {
  const std::vector<int> n = allocation(count);
  int end = 0;
  for (std::size_t i = 0; i < n.size(); ++i) {
    end += n[i];
    if (row < end) return static_cast<int>(i);
  }
  return static_cast<int>(n.size()) - 1;
}

namespace {

/// Throws unless component `name` returned a rows x cols matrix.
void check_part(const std::string& name, const ds::Mat& part, int rows, int cols) {
  if (part.rows() != rows || part.cols() != cols)
    throw ds::InvalidInput("mixture component '" + name + "' returned a " +
                           std::to_string(part.rows()) + "x" + std::to_string(part.cols()) +
                           " matrix, expected " + std::to_string(rows) + "x" +
                           std::to_string(cols));
}

}  // namespace

ds::Mat MixtureGenerator::generate(const ds::Task& task, const ds::Vec& y, int count,
                                   std::uint64_t seed) {
  const std::vector<int> n = allocation(count);
  ds::Mat out(count, task.num_variables());
  int row = 0;
  for (std::size_t i = 0; i < components_.size(); ++i) {
    if (n[i] == 0) continue;
    const ds::Mat part =
        components_[i].generator->generate(task, y, n[i], ds::derive_seed(seed, i + 1));
    check_part(components_[i].name, part, n[i], task.num_variables());
    out.middleRows(row, n[i]) = part;
    row += n[i];
  }
  return out;
}

std::vector<ds::Mat> MixtureGenerator::compute_rows(const ds::Task& task,
                                                    const std::vector<ds::GuessRequest>& requests) {
  std::vector<ds::Mat> out;
  std::vector<std::vector<int>> alloc;  // per request: guesses per component
  for (const ds::GuessRequest& r : requests) {
    out.emplace_back(static_cast<Eigen::Index>(r.rows.size()), task.num_variables());
    alloc.push_back(allocation(r.count));
  }
  for (std::size_t i = 0; i < components_.size(); ++i) {
    // Component i's share of every request (rows in its own numbering), and where each goes.
    std::vector<ds::GuessRequest> sub;
    std::vector<std::pair<std::size_t, std::vector<int>>> places;  // request, rows of out
    for (std::size_t q = 0; q < requests.size(); ++q) {
      const ds::GuessRequest& r = requests[q];
      const std::vector<int>& n = alloc[q];
      int first = 0;
      for (std::size_t j = 0; j < i; ++j) first += n[j];
      ds::GuessRequest part{r.y, n[i], ds::derive_seed(r.seed, i + 1), {}};
      std::vector<int> at;
      for (std::size_t k = 0; k < r.rows.size(); ++k)
        if (r.rows[k] >= first && r.rows[k] < first + n[i]) {
          part.rows.push_back(r.rows[k] - first);
          at.push_back(static_cast<int>(k));
        }
      if (part.rows.empty()) continue;
      sub.push_back(std::move(part));
      places.emplace_back(q, std::move(at));
    }
    if (sub.empty()) continue;
    const std::vector<ds::Mat> parts = components_[i].generator->generate_many(task, sub);
    if (parts.size() != sub.size())
      throw ds::InvalidInput("mixture component '" + components_[i].name + "' answered " +
                             std::to_string(parts.size()) + " of " + std::to_string(sub.size()) +
                             " requests");
    for (std::size_t k = 0; k < sub.size(); ++k) {
      check_part(components_[i].name, parts[k], static_cast<int>(sub[k].rows.size()),
                 task.num_variables());
      const auto& [q, at] = places[k];
      for (std::size_t j = 0; j < at.size(); ++j)
        out[q].row(at[j]) = parts[k].row(static_cast<Eigen::Index>(j));
    }
  }
  return out;
}

ds::StartHint MixtureGenerator::hint_of_row(int count, int row) const {
  return components_[static_cast<std::size_t>(component_of(count, row))].generator->hint();
}

ds::StartHint MixtureGenerator::hint() const {
  for (const auto& c : components_)
    if (c.generator->hint() != ds::StartHint::kNearOptimal) return ds::StartHint::kUnknown;
  return ds::StartHint::kNearOptimal;
}

std::string MixtureGenerator::provenance() const {
  std::string s;
  for (const auto& c : components_) {
    const std::string p = c.generator->provenance();
    s += (s.empty() ? "" : "; ") + c.name + ": " + (p.empty() ? "-" : p);
  }
  return s;
}

}  // namespace ds
