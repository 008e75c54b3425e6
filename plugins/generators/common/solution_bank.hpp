// Internal to the generator plugins (not installed): opening a task's solution bank, the
// dataset behind optimal-uniform and nearest. `data` empty: the task's shipped <task>/train.h5
// on the data search path (data/README.md). Throws ds::InvalidInput naming the generator and
// the file when there is none, when it belongs to another task, or when it holds no verified
// solution.
#pragma once

#include <string>

#include "diffusolve/dataset.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/provenance.hpp"
#include "diffusolve/task.hpp"

namespace ds::generators {

struct SolutionBank {
  std::string path;  ///< the file read
  Dataset data;      ///< its contents
};

inline SolutionBank open_solution_bank(const Task& task, std::string path,
                                       const std::string& generator) {
  if (path.empty()) {
    const std::string rel = task.name() + "/train.h5";
    path = find_data_file(rel);
    if (path.empty()) {
      std::string dirs;
      for (const auto& d : data_search_path()) dirs += "\n  " + d;
      throw InvalidInput("generator '" + generator + "': no shipped solution bank " + rel +
                         " for task '" + task.name() + "' on the data search path" +
                         (dirs.empty() ? std::string(" (no data directory found)") : dirs) +
                         "\nmake it with: scripts/build-datasets.sh " + task.name() +
                         " (data/README.md), or pass --data FILE");
    }
  }
  SolutionBank bank{path, read_dataset(path)};
  check_dataset_dims(bank.data.info, task.name(), task.num_variables(), task.num_conditions(),
                     "generator '" + generator + "': --data " + path);
  if (bank.data.verified_count() == 0)
    throw InvalidInput("generator '" + generator + "': dataset " + path +
                       " holds no verified solution");
  return bank;
}

}  // namespace ds::generators
