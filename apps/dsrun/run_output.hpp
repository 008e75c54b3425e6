// What dsrun writes about a run, shared by `dsrun run` and `dsrun bench`: one record per solve
// (records.jsonl), the summary (summary.json), and the rollouts of raw samples and solutions
// (trajectories.jsonl, drawn by `dsrun plot` and by the bench report's figures).
#pragma once

#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "diffusolve/experiment.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/task.hpp"

namespace dsrun {

/// One line of records.jsonl (the keys are what users script against: add, don't rename).
nlohmann::json record_json(const ds::ExperimentRecord& r);
/// Inverse of record_json for what ds::summarise and the figures need; throws ds::InvalidInput
/// naming `where` (file and line) when a key is missing or has the wrong type.
ds::ExperimentRecord record_from_json(const nlohmann::json& j, const std::string& where);
/// Reads every record of a records.jsonl file (throws ds::InvalidInput naming file and line).
std::vector<ds::ExperimentRecord> read_records(const std::string& path);

/// The summary keys of summary.json that come from the experiment itself (no provenance).
nlohmann::json summary_json(const ds::ExperimentSummary& s);
/// The failures of a run by cause (status, message, count), for the printed summary.
void print_failures(const ds::ExperimentSummary& s, std::FILE* out = stdout);

/// Provenance of the loaded plugins: their paths and SHA-256, every option's value, and the
/// generator's own provenance (model or dataset hash).
nlohmann::json plugins_provenance(const ds::Task& task, const ds::Solver& solver,
                                  const ds::Generator& generator, const ds::PluginDescription& td,
                                  const ds::PluginDescription& sd, const ds::PluginDescription& gd);

/// trajectories.jsonl: the header line (task, state names, paths, one scene per condition) and
/// one line per solve with the rollouts of its raw sample and of the solver's point.
nlohmann::json trajectories_header(const ds::Task& task, const std::vector<ds::Vec>& conditions,
                                   const std::vector<ds::ExperimentRecord>& records);
nlohmann::json trajectory_line(const ds::Task& task, const std::vector<ds::Vec>& conditions,
                               const ds::ExperimentRecord& r);
void write_trajectories(const std::string& path, const ds::Task& task,
                        const std::vector<ds::Vec>& conditions,
                        const std::vector<ds::ExperimentRecord>& records);

}  // namespace dsrun
