#include "diffusolve/experiment/sweep.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#define TOML_HEADER_ONLY 1
#define TOML_EXCEPTIONS 1
#include <toml++/toml.h>

#include "diffusolve/loader.hpp"
#include "diffusolve/types.hpp"

using nlohmann::json;

namespace ds {

bool BaselineSolver::applies_to(const std::string& task) const {
  return tasks.empty() || std::find(tasks.begin(), tasks.end(), task) != tasks.end();
}

int Sweep::samples_for(const std::string& task) const {
  const auto it = task_samples.find(task);
  return it == task_samples.end() ? samples : it->second;
}

double Sweep::time_limit_for(const std::string& task) const {
  const auto it = task_time_limit.find(task);
  return it == task_time_limit.end() ? time_limit : it->second;
}

std::vector<std::uint64_t> Sweep::seed_list() const {
  std::vector<std::uint64_t> out;
  for (int i = 0; i < seeds; ++i) out.push_back(first_seed + static_cast<std::uint64_t>(i));
  return out;
}

json Sweep::to_json() const {
  json per_task = json::object();
  for (const auto& [t, n] : task_samples) per_task[t]["samples"] = n;
  for (const auto& [t, l] : task_time_limit) per_task[t]["time_limit"] = l;
  json baselines = json::object();
  for (const auto& b : baseline_solvers)
    baselines[b.label] = {{"solver", b.solver}, {"tasks", b.tasks}, {"options", b.options}};
  return {{"source", source},
          {"tasks", tasks},
          {"generators", generators},
          {"solvers", solvers},
          {"samples", samples},
          {"seeds", seeds},
          {"first_seed", first_seed},
          {"oracle", oracle},
          {"time_limit", time_limit < 0 ? json(nullptr) : json(time_limit)},
          {"jobs", jobs},
          {"per_task", per_task},
          {"task_options", task_options},
          {"solver_options", solver_options},
          {"generator_options", generator_options},
          {"baseline_solvers", baselines}};
}

namespace {

[[noreturn]] void bad(const std::string& source, const std::string& key, const std::string& what) {
  throw ds::InvalidInput("sweep " + source + ": '" + key + "' " + what);
}

std::vector<std::string> names(const json& v, const std::string& source, const std::string& key) {
  if (!v.is_array() || v.empty()) bad(source, key, "must be a non-empty list of names");
  std::vector<std::string> out;
  std::set<std::string> seen;
  for (const auto& e : v) {
    if (!e.is_string() || e.get<std::string>().empty())
      bad(source, key, "must hold names (non-empty strings), got " + e.dump());
    if (!seen.insert(e.get<std::string>()).second)
      bad(source, key, "names '" + e.get<std::string>() + "' twice");
    out.push_back(e.get<std::string>());
  }
  return out;
}

long long integer(const json& v, const std::string& source, const std::string& key, long long lo,
                  long long hi) {
  if (!v.is_number_integer()) bad(source, key, "must be an integer, got " + v.dump());
  const long long n = v.get<long long>();
  if (n < lo || n > hi)
    bad(source, key,
        "is " + std::to_string(n) + ", expected " + std::to_string(lo) + " .. " +
            std::to_string(hi));
  return n;
}

double seconds(const json& v, const std::string& source, const std::string& key) {
  if (v.is_null()) return -1.0;
  if (!v.is_number()) bad(source, key, "must be a number of seconds or null, got " + v.dump());
  const double d = v.get<double>();
  if (!std::isfinite(d) || d < 0) bad(source, key, "must be >= 0 seconds, got " + v.dump());
  return d;
}

OptionTable options(const json& v, const std::string& source, const std::string& key) {
  if (!v.is_object()) bad(source, key, "must be a table of PLUGIN -> {OPTION: VALUE}");
  OptionTable out;
  for (const auto& [plugin, opts] : v.items()) {
    const std::string k = key + "." + plugin;
    if (!opts.is_object()) bad(source, k, "must be a table of OPTION: VALUE");
    for (const auto& [name, value] : opts.items()) {
      std::string text;
      if (value.is_string())
        text = value.get<std::string>();
      else if (value.is_boolean())
        text = value.get<bool>() ? "true" : "false";
      else if (value.is_number_integer())
        text = std::to_string(value.get<long long>());
      else if (value.is_number())
        text = value.dump();
      else
        bad(source, k + "." + name, "must be a string, number or boolean, got " + value.dump());
      out[plugin][name] = text;
    }
  }
  return out;
}

json toml_node_to_json(const toml::node& n) {
  if (const auto* t = n.as_table()) {
    json j = json::object();
    for (const auto& [k, v] : *t) j[std::string(k.str())] = toml_node_to_json(v);
    return j;
  }
  if (const auto* a = n.as_array()) {
    json j = json::array();
    for (const auto& v : *a) j.push_back(toml_node_to_json(v));
    return j;
  }
  if (const auto* s = n.as_string()) return s->get();
  if (const auto* i = n.as_integer()) return i->get();
  if (const auto* f = n.as_floating_point()) return f->get();
  if (const auto* b = n.as_boolean()) return b->get();
  std::ostringstream os;
  os << n.source().begin;
  throw ds::InvalidInput("a date or time value at " + os.str() + " (expected names, numbers, " +
                         "booleans, lists and tables)");
}

void parse_per_task(Sweep& s, const json& v, const std::string& source, const std::string& key) {
  if (!v.is_object()) bad(source, key, "must be a table of TASK -> {samples, time_limit}");
  for (const auto& [task, t] : v.items()) {
    const std::string k = key + "." + task;
    if (!t.is_object()) bad(source, k, "must be a table with samples and/or time_limit");
    for (const auto& [tk, tv] : t.items()) {
      if (tk == "samples")
        s.task_samples[task] = static_cast<int>(integer(tv, source, k + ".samples", 1, 10000000));
      else if (tk == "time_limit")
        s.task_time_limit[task] = seconds(tv, source, k + ".time_limit");
      else
        bad(source, k + "." + tk, "is not a per-task key (expected samples or time_limit)");
    }
  }
}

std::vector<BaselineSolver> parse_baselines(const json& v, const std::string& source,
                                            const std::string& key) {
  if (!v.is_object()) bad(source, key, "must be a table of LABEL -> {solver, tasks, options}");
  std::vector<BaselineSolver> out;
  for (const auto& [label, b] : v.items()) {
    const std::string k = key + "." + label;
    if (!b.is_object()) bad(source, k, "must be a table with solver, tasks and options");
    BaselineSolver bs;
    bs.label = label;
    for (const auto& [bk, bv] : b.items()) {
      if (bk == "solver") {
        if (!bv.is_string() || bv.get<std::string>().empty())
          bad(source, k + ".solver", "must be a solver plugin name, got " + bv.dump());
        bs.solver = bv.get<std::string>();
      } else if (bk == "tasks") {
        bs.tasks = names(bv, source, k + ".tasks");
      } else if (bk == "options") {
        bs.options = options(json{{label, bv}}, source, key)[label];
      } else {
        bad(source, k + "." + bk, "is not a baseline-solver key (expected solver, tasks, options)");
      }
    }
    if (bs.solver.empty()) bad(source, k, "needs a 'solver' (a solver plugin name)");
    out.push_back(std::move(bs));
  }
  return out;
}

}  // namespace

Sweep parse_sweep_json(const json& doc, const std::string& source) {
  if (!doc.is_object()) throw ds::InvalidInput("sweep " + source + ": expected a table of keys");
  static const std::set<std::string> known{
      "tasks",        "generators",     "solvers",           "samples",       "seeds",
      "first_seed",   "oracle",         "time_limit",        "jobs",          "per_task",
      "task_options", "solver_options", "generator_options", "sweep_version", "baseline_solvers"};
  Sweep s;
  s.source = source;
  for (const auto& [key, v] : doc.items()) {
    if (!known.count(key)) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      bad(source, key, "is not a sweep key (expected one of " + list + ")");
    }
    if (key == "sweep_version") {
      const long long version = integer(v, source, key, 1, 1LL << 30);
      if (version != kSweepVersion)
        bad(source, key,
            "is " + std::to_string(version) + ", this diffusolve reads sweep version " +
                std::to_string(kSweepVersion) + " (written for a newer diffusolve?)");
    }
    if (key == "tasks") s.tasks = names(v, source, key);
    if (key == "generators") s.generators = names(v, source, key);
    if (key == "solvers") s.solvers = names(v, source, key);
    if (key == "samples") s.samples = static_cast<int>(integer(v, source, key, 1, 10000000));
    if (key == "seeds") s.seeds = static_cast<int>(integer(v, source, key, 1, 1000));
    if (key == "first_seed")
      s.first_seed = static_cast<std::uint64_t>(integer(v, source, key, 0, 1LL << 62));
    if (key == "oracle") {
      if (!v.is_boolean()) bad(source, key, "must be true or false, got " + v.dump());
      s.oracle = v.get<bool>();
    }
    if (key == "time_limit") s.time_limit = seconds(v, source, key);
    if (key == "jobs") s.jobs = static_cast<int>(integer(v, source, key, 0, 4096));
    if (key == "per_task") parse_per_task(s, v, source, key);
    if (key == "task_options") s.task_options = options(v, source, key);
    if (key == "solver_options") s.solver_options = options(v, source, key);
    if (key == "generator_options") s.generator_options = options(v, source, key);
    if (key == "baseline_solvers") s.baseline_solvers = parse_baselines(v, source, key);
  }
  for (const auto& b : s.baseline_solvers) {
    if (b.label == "protocol" ||
        std::find(s.solvers.begin(), s.solvers.end(), b.label) != s.solvers.end())
      bad(source, "baseline_solvers." + b.label,
          "uses the name of a solver the sweep already runs: give the setting its own label");
    if (b.label.find('/') != std::string::npos)
      bad(source, "baseline_solvers." + b.label, "is a label, it must not contain '/'");
  }
  for (const auto& g : s.generators)
    if (g == kOracle)
      bad(source, "generators",
          "names 'oracle': the oracle row is added by \"oracle\": true (it needs the reference "
          "multi-start of the sweep)");
  return s;
}

json toml_to_json(const std::string& text, const std::string& source) {
  try {
    const toml::table t = toml::parse(text, source);
    return toml_node_to_json(t);
  } catch (const toml::parse_error& e) {
    std::ostringstream os;
    os << e.source().begin;
    throw ds::InvalidInput("sweep " + source + ": not valid TOML at " + os.str() + ": " +
                           std::string(e.description()));
  } catch (const ds::InvalidInput& e) {
    throw ds::InvalidInput("sweep " + source + ": " + e.what());
  }
}

Sweep parse_sweep_text(const std::string& text, const std::string& format,
                       const std::string& source) {
  json doc;
  if (format == "toml") {
    doc = toml_to_json(text, source);
  } else if (format == "json") {
    try {
      doc = json::parse(text);
    } catch (const std::exception& e) {
      throw ds::InvalidInput("sweep " + source + ": not valid JSON (" + e.what() + ")");
    }
  } else {
    throw ds::InvalidInput("sweep " + source + ": format '" + format + "', expected toml or json");
  }
  return parse_sweep_json(doc, source);
}

Sweep load_sweep(const std::string& path_or_name) {
  std::string path = path_or_name;
  if (path.find('/') == std::string::npos && path.find('.') == std::string::npos) {
    for (const char* ext : {".toml", ".json"}) {
      path = ds::find_data_file("sweeps/" + path_or_name + ext);
      if (!path.empty()) break;
    }
    if (path.empty())
      throw ds::InvalidInput("--sweep " + path_or_name +
                             ": no such shipped sweep (looked for sweeps/" + path_or_name +
                             ".toml and .json on the data search path) and no such file");
  }
  std::string format;
  if (path.ends_with(".toml"))
    format = "toml";
  else if (path.ends_with(".json"))
    format = "json";
  else
    throw ds::InvalidInput("--sweep " + path + ": expected a .toml or .json file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ds::InvalidInput("--sweep " + path + ": cannot read the file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_sweep_text(ss.str(), format, path);
}

}  // namespace ds
