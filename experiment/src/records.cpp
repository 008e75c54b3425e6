#include "diffusolve/experiment/records.hpp"

#include <filesystem>
#include <fstream>
#include <limits>

#include "diffusolve/files.hpp"
#include "diffusolve/generator.hpp"
#include "diffusolve/provenance.hpp"
#include "diffusolve/solver.hpp"

using nlohmann::json;

namespace ds {

json stats_json(const Stats& s) {
  return {{"count", s.count},   {"mean", s.mean}, {"std", s.std}, {"q25", s.q25},
          {"median", s.median}, {"q75", s.q75},   {"min", s.min}, {"max", s.max}};
}

json vec_json(const Vec& v) {
  return std::vector<double>(v.data(), v.data() + v.size());
}

json options_json(const OptionSet& o) {
  json j = json::object();
  for (const auto& [k, v] : o.values()) j[k] = v;
  return j;
}

json machine_json() {
  const MachineInfo m = machine_info();
  return {{"hostname", m.hostname},
          {"cpu", m.cpu_model},
          {"cores", m.cores},
          {"memory_gib", m.memory_gib},
          {"os", m.os}};
}

namespace {

json matrix_json(const ds::Mat& m) {
  json rows = json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    json row = json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(std::move(row));
  }
  return rows;
}

json trajectory_json(const ds::Trajectory& t) {
  json j = {{"times", vec_json(t.times)}, {"states", matrix_json(t.states)}};
  if (t.emphasis.size() > 0) j["emphasis"] = vec_json(t.emphasis);
  return j;
}

json scene_json(const ds::Scene& s) {
  json items = json::array();
  for (const auto& it : s.items) {
    std::string kind = "point";
    switch (it.kind) {
      case ds::SceneItem::Kind::kDisc:
        kind = "disc";
        break;
      case ds::SceneItem::Kind::kSphere:
        kind = "sphere";
        break;
      case ds::SceneItem::Kind::kPolyline:
        kind = "polyline";
        break;
      case ds::SceneItem::Kind::kPoint:
        break;
    }
    json j = {{"kind", kind}, {"label", it.label}, {"role", it.role}};
    if (it.kind == ds::SceneItem::Kind::kPolyline)
      j["points"] = matrix_json(it.points);
    else
      j["centre"] = vec_json(it.centre), j["radius"] = it.radius;
    items.push_back(std::move(j));
  }
  return {{"dims", s.dims}, {"title", s.title}, {"axis_unit", s.axis_unit}, {"items", items}};
}

}  // namespace

json trajectories_header(const ds::Task& task, const std::vector<ds::Vec>& conditions,
                         const std::vector<ds::ExperimentRecord>& records) {
  json scenes = json::array();
  for (const auto& y : conditions) scenes.push_back(scene_json(task.scene(y)));
  json paths = json::array();
  std::vector<std::string> names;
  if (!records.empty()) {
    const ds::Trajectory probe =
        task.rollout(records.front().x0, conditions.at(records.front().condition));
    for (const auto& p : probe.paths) paths.push_back({{"label", p.label}, {"columns", p.columns}});
    names = probe.state_names;
  }
  // lower / upper: the variable box, so that a reader can tell the same solution found twice
  // (ds::SolutionMetric) from the solves' x.
  return {{"type", "header"},
          {"task", task.name()},
          {"state_names", names},
          {"paths", paths},
          {"scenes", scenes},
          {"conditions", conditions.size()},
          {"lower", vec_json(task.lower_bounds())},
          {"upper", vec_json(task.upper_bounds())}};
}

json trajectory_line(const ds::Task& task, const std::vector<ds::Vec>& conditions,
                     const ds::ExperimentRecord& r) {
  json line = {{"type", "solve"},
               {"index", r.index},
               {"condition", r.condition},
               {"success", r.success},
               {"objective", r.job.final.objective}};
  try {
    const ds::Vec& y = conditions.at(r.condition);
    line["raw"] = trajectory_json(task.rollout(r.x0, y));
    if (r.job.result.x.allFinite()) {
      line["x"] = vec_json(r.job.result.x);
      line["solution"] = trajectory_json(task.rollout(r.job.result.x, y));
    }
  } catch (const std::exception& e) {
    line["error"] = e.what();
  }
  return line;
}

void write_trajectories(const std::string& path, const ds::Task& task,
                        const std::vector<ds::Vec>& conditions,
                        const std::vector<ds::ExperimentRecord>& records) {
  Trajectories t;
  t.header = trajectories_header(task, conditions, records);
  for (const auto& r : records) t.solves.push_back(trajectory_line(task, conditions, r));
  write_trajectories(path, t);
}

void write_trajectories(const std::string& path, const Trajectories& t) {
  std::ofstream out(path + ".tmp", std::ios::trunc);
  if (!out) throw ds::InvalidInput("cannot write " + path);
  out << t.header.dump() << "\n";
  for (const auto& line : t.solves) out << line.dump() << "\n";
  out.close();
  if (!out) throw ds::InvalidInput("cannot write " + path);
  ds::replace_file(path + ".tmp", path);
}

Trajectories read_trajectories(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ds::InvalidInput(path + ": cannot read the file (expected a trajectories.jsonl)");
  Trajectories t;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    json j;
    try {
      j = json::parse(line);
    } catch (const std::exception& e) {
      throw ds::InvalidInput(path + ": line " + std::to_string(lineno) + " is not valid JSON (" +
                             e.what() + ")");
    }
    if (j.value("type", "") == "header")
      t.header = std::move(j);
    else
      t.solves.push_back(std::move(j));
  }
  if (t.header.is_null())
    throw ds::InvalidInput(path +
                           ": no header line (was it written by dsrun --save-trajectories?)");
  return t;
}

json record_json(const ds::ExperimentRecord& r) {
  const ds::JobResult& j = r.job;
  json d = json::object();
  for (const auto& [k, v] : j.diagnostics) d[k] = v;
  return {{"schema", kRecordSchemaVersion},
          {"index", r.index},
          {"condition", r.condition},
          {"sample", r.sample},
          {"y", vec_json(r.y)},
          {"status", std::string(ds::to_string(j.result.status))},
          {"success", r.success},
          {"feasible", j.final.feasible},
          {"objective", j.final.objective},
          {"max_violation", j.final.max_violation},
          {"violation", j.final.violation},
          {"raw_violation", j.raw.violation},
          {"raw_feasible", j.raw.feasible},
          {"iterations", j.result.iterations},
          {"evaluations", j.result.evaluations},
          {"jacobian_evaluations", j.result.jacobian_evaluations},
          {"solve_time_s", j.result.wall_time_s},
          {"sample_time_s", r.sample_time_s},
          {"solver_code", j.result.solver_code},
          {"solver_message", j.result.solver_message},
          {"error", j.error},
          {"diagnostics", d},
          {"x0", vec_json(r.x0)},
          {"x", vec_json(j.result.x)}};
}

namespace {
double number_or_nan(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key)) throw ds::InvalidInput(where + ": the record has no '" + key + "'");
  const json& v = j[key];
  if (v.is_null()) return std::numeric_limits<double>::quiet_NaN();
  if (!v.is_number()) throw ds::InvalidInput(where + ": '" + key + "' is not a number");
  return v.get<double>();
}
}  // namespace

ds::Vec vec_from_json(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || j[key].is_null()) return {};
  if (!j[key].is_array()) throw ds::InvalidInput(where + ": '" + key + "' is not an array");
  ds::Vec v(static_cast<Eigen::Index>(j[key].size()));
  for (std::size_t i = 0; i < j[key].size(); ++i) {
    const json& e = j[key][i];
    if (!e.is_null() && !e.is_number())
      throw ds::InvalidInput(where + ": '" + key + "' holds a non-number");
    v[static_cast<Eigen::Index>(i)] =
        e.is_null() ? std::numeric_limits<double>::quiet_NaN() : e.get<double>();
  }
  return v;
}

ds::Attempt attempt_from_record(const ds::ExperimentRecord& r, std::uint64_t job,
                                std::uint64_t guess_seed, int proposer, Eigen::Index n) {
  ds::Attempt a;
  a.job = job;
  a.condition = r.condition;
  a.guess = r.sample;
  a.proposer = static_cast<std::int8_t>(proposer);
  a.guess_seed = guess_seed;
  a.objective = r.job.final.objective;
  a.max_violation = r.job.final.max_violation;
  a.status = static_cast<std::int8_t>(r.job.result.status);
  a.iterations = r.job.result.iterations;
  a.time_s = r.job.result.wall_time_s;
  a.verified = r.success;
  a.x = r.job.result.x.size() == n ? r.job.result.x
                                   : ds::Vec::Constant(n, std::numeric_limits<double>::quiet_NaN());
  return a;
}

ds::ExperimentRecord record_from_attempt(const ds::Attempt& a, const ds::Vec& y, double feas_tol) {
  ds::ExperimentRecord r;
  r.index = static_cast<int>(a.job);
  r.condition = a.condition;
  r.sample = a.guess;
  r.success = a.verified;
  r.y = y;
  r.job.index = r.index;
  r.job.result.status = static_cast<ds::SolveStatus>(a.status);
  r.job.result.x = a.x;
  r.job.result.iterations = a.iterations;
  r.job.result.wall_time_s = a.time_s;
  r.job.final.objective = a.objective;
  r.job.final.max_violation = a.max_violation;
  r.job.final.feasible = a.max_violation <= feas_tol;  // false for NaN
  const double nan = std::numeric_limits<double>::quiet_NaN();
  r.job.final.violation = r.job.raw.violation = r.job.raw.max_violation = nan;
  r.job.raw.objective = nan;
  return r;
}

ds::ExperimentRecord record_from_json(const json& j, const std::string& where) {
  if (!j.is_object()) throw ds::InvalidInput(where + ": expected a JSON object (one record)");
  if (j.contains("schema")) {
    const json& v = j["schema"];
    if (!v.is_number_integer() || v.get<long long>() < 1)
      throw ds::InvalidInput(where + ": 'schema' is not a record schema version (an integer >= 1)");
    if (v.get<long long>() > kRecordSchemaVersion)
      throw ds::InvalidInput(where + ": record schema " + std::to_string(v.get<long long>()) +
                             " is newer than this diffusolve reads (" +
                             std::to_string(kRecordSchemaVersion) +
                             "); read it with the diffusolve that wrote it");
  }
  ds::ExperimentRecord r;
  try {
    r.index = j.at("index").get<int>();
    r.condition = j.at("condition").get<int>();
    r.sample = j.value("sample", 0);
    r.success = j.at("success").get<bool>();
    r.job.index = r.index;
    r.job.result.status = ds::solve_status_from_string(j.at("status").get<std::string>());
    r.job.final.feasible = j.value("feasible", false);
    r.job.raw.feasible = j.value("raw_feasible", false);
    r.job.result.iterations = j.value("iterations", 0);
    r.job.result.evaluations = j.value("evaluations", 0);
    r.job.result.jacobian_evaluations = j.value("jacobian_evaluations", 0);
    r.job.result.solver_code = j.value("solver_code", 0);
    r.job.result.solver_message = j.value("solver_message", std::string());
    r.job.error = j.value("error", std::string());
  } catch (const ds::InvalidInput& e) {
    throw ds::InvalidInput(where + ": " + e.what());
  } catch (const std::exception& e) {
    throw ds::InvalidInput(where + ": not a diffusolve record (" + e.what() + ")");
  }
  r.job.final.objective = number_or_nan(j, "objective", where);
  r.job.final.max_violation = number_or_nan(j, "max_violation", where);
  r.job.final.violation = number_or_nan(j, "violation", where);
  r.job.raw.violation = number_or_nan(j, "raw_violation", where);
  r.job.result.wall_time_s = number_or_nan(j, "solve_time_s", where);
  r.sample_time_s = number_or_nan(j, "sample_time_s", where);
  if (j.contains("diagnostics") && !j["diagnostics"].is_null()) {
    const json& d = j["diagnostics"];
    if (!d.is_object()) throw ds::InvalidInput(where + ": 'diagnostics' is not an object");
    for (const auto& [k, v] : d.items()) {
      if (!v.is_null() && !v.is_number())
        throw ds::InvalidInput(where + ": diagnostic '" + k + "' is not a number");
      r.job.diagnostics[k] =
          v.is_null() ? std::numeric_limits<double>::quiet_NaN() : v.get<double>();
    }
  }
  r.y = vec_from_json(j, "y", where);
  r.x0 = vec_from_json(j, "x0", where);
  r.job.result.x = vec_from_json(j, "x", where);
  r.job.result.objective = r.job.final.objective;
  return r;
}

std::vector<ds::ExperimentRecord> read_records(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ds::InvalidInput(path + ": cannot read the records file");
  std::vector<ds::ExperimentRecord> out;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    const std::string where = path + " line " + std::to_string(lineno);
    json j;
    try {
      j = json::parse(line);
    } catch (const std::exception& e) {
      throw ds::InvalidInput(where + " is not valid JSON (" + e.what() + ")");
    }
    out.push_back(record_from_json(j, where));
  }
  return out;
}

void make_output_dir(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (!std::filesystem::is_directory(dir))
    throw InvalidInput("--out " + dir + ": cannot create the directory");
}

RecordFormat record_format_from_string(const std::string& text, const std::string& flag) {
  if (text == "jsonl") return RecordFormat::kJsonl;
  if (text == "csv") return RecordFormat::kCsv;
  throw InvalidInput(flag + " " + text + ": expected jsonl or csv");
}

RecordWriter::RecordWriter(std::string path, RecordFormat format, bool append)
    : path_(std::move(path)), format_(format) {
  out_.open(path_, append ? std::ios::app : std::ios::trunc);
  if (!out_) throw InvalidInput("cannot write the records file " + path_);
  if (format_ == RecordFormat::kCsv && (!append || out_.tellp() == 0))
    out_ << "index,condition,sample,status,success,feasible,objective,max_violation,violation,"
            "raw_violation,iterations,solve_time_s,sample_time_s,solver_code,x\n";
}

void RecordWriter::write(const ExperimentRecord& r) {
  if (format_ == RecordFormat::kCsv) {
    const JobResult& j = r.job;
    out_.precision(17);
    out_ << r.index << ',' << r.condition << ',' << r.sample << ',' << to_string(j.result.status)
         << ',' << r.success << ',' << j.final.feasible << ',' << j.final.objective << ','
         << j.final.max_violation << ',' << j.final.violation << ',' << j.raw.violation << ','
         << j.result.iterations << ',' << j.result.wall_time_s << ',' << r.sample_time_s << ','
         << j.result.solver_code << ',';
    for (int i = 0; i < j.result.x.size(); ++i) out_ << (i ? ";" : "") << j.result.x[i];
    out_ << '\n';
  } else {
    out_ << record_json(r).dump() << '\n';
  }
  out_.flush();
  if (!out_) throw InvalidInput("cannot write the records file " + path_);
}

void RecordWriter::close() {
  if (!out_.is_open()) return;
  out_.close();
  if (!out_) throw InvalidInput("cannot write the records file " + path_);
}

namespace {
/// A plugin's path and SHA-256. A mixture's paths are comma-separated, and so are their hashes;
/// a path that is no file (a Python callable's "<callable>") has an empty hash.
json plugin_file_json(const std::string& paths) {
  std::string hashes;
  for (std::size_t start = 0; start <= paths.size();) {
    std::size_t end = paths.find(',', start);
    if (end == std::string::npos) end = paths.size();
    const std::string path = paths.substr(start, end - start);
    hashes += (start > 0 ? "," : "") + (ds::file_exists(path) ? ds::sha256_file(path) : "");
    start = end + 1;
  }
  return {{"path", paths}, {"sha256", hashes}};
}
}  // namespace

json plugins_provenance(const ds::Task& task, const ds::Solver& solver,
                        const ds::Generator& generator, const ds::PluginDescription& td,
                        const ds::PluginDescription& sd, const ds::PluginDescription& gd) {
  return {{"plugins",
           {{"task", plugin_file_json(td.path)},
            {"solver", plugin_file_json(sd.path)},
            {"generator", plugin_file_json(gd.path)}}},
          {"task_options", options_json(task.options())},
          {"solver_options", options_json(solver.options())},
          {"generator_options", options_json(generator.options())},
          {"generator_provenance", generator.provenance()}};
}

namespace {
json failures_json(const std::vector<ds::FailureCause>& failures) {
  json out = json::array();
  for (const auto& f : failures)
    out.push_back({{"status", f.status},
                   {"cause", f.cause},
                   {"count", f.count},
                   {"first_index", f.first_index}});
  return out;
}
}  // namespace

void print_failures(const ds::ExperimentSummary& s, std::FILE* out) {
  int failed = 0;
  for (const auto& f : s.failures) failed += f.count;
  if (failed == 0) return;
  std::fprintf(out, "  %-24s %d of %d solves, by cause:\n", "failures", failed, s.samples);
  const std::size_t shown = std::min<std::size_t>(s.failures.size(), 8);
  for (std::size_t i = 0; i < shown; ++i) {
    const auto& f = s.failures[i];
    std::fprintf(out, "    %6d  %-16s %s (first: record %d)\n", f.count, f.status.c_str(),
                 f.cause.empty() ? "(no message)" : f.cause.c_str(), f.first_index);
  }
  if (s.failures.size() > shown)
    std::fprintf(out, "    ... %zu more causes in summary.json (\"failures\")\n",
                 s.failures.size() - shown);
}

json summary_json(const ds::ExperimentSummary& s) {
  json conds = json::array();
  for (const auto& c : s.conditions)
    conds.push_back({{"condition", c.condition},
                     {"y", vec_json(c.y)},
                     {"samples", c.samples},
                     {"successes", c.successes},
                     {"distinct_solutions", c.distinct_solutions},
                     {"best_objective", c.best_objective},
                     {"vendi_samples", c.vendi_samples},
                     {"vendi_solutions", c.vendi_solutions}});
  return {
      {"samples", s.samples},
      {"successes", s.successes},
      {"feasible_optimal_ratio", s.feasible_optimal_ratio},
      {"time_s", stats_json(s.time_s)},
      {"solve_time_s", stats_json(s.solve_time_s)},
      {"iterations", stats_json(s.iterations)},
      {"best_objective", s.best_objective},
      {"vendi_samples", s.vendi_samples},
      {"vendi_solutions", s.vendi_solutions},
      {"violation_raw", stats_json(s.violation_raw)},
      {"feasible_ratio_raw", s.feasible_ratio_raw},
      {"status_counts", s.status_counts},
      {"converged_but_infeasible", s.converged_infeasible},
      {"failures", failures_json(s.failures)},
      {"wall_time_s", s.wall_time_s},
      {"sampling_time_s", s.sampling_time_s},
      {"solves_per_second", s.wall_time_s > 0 ? s.samples / s.wall_time_s : 0.0},
      {"per_condition", conds},
  };
}

}  // namespace ds
