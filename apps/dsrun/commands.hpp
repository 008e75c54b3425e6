// dsrun subcommands implemented outside main.cpp.
#pragma once

#include <string>

#include "common.hpp"
#include "diffusolve/generator.hpp"

namespace dsrun {

/// `dsrun collect`: multi-start data collection into an HDF5 dataset (resumable, sharded, MPI).
int cmd_collect(const CollectArgs& a, const std::string& command_line);
/// `dsrun data info FILE`, `dsrun data merge OUT IN...`, `dsrun data filter IN OUT`.
int cmd_data_info(const DataArgs& a);
int cmd_data_seal(const DataArgs& a);
int cmd_data_merge(const DataArgs& a, const std::string& command_line);
int cmd_data_filter(const DataArgs& a, const std::string& command_line);
int cmd_data_compare(const DataArgs& a);
int cmd_data_export(const DataArgs& a);

/// `dsrun train`: fits a trainable generator to a dataset.
int cmd_train(const TrainArgs& a, const std::string& command_line);

/// `dsrun bench`: a sweep of tasks x solvers x generators x seeds and its report
/// (resumable; MPI).
int cmd_bench(const BenchArgs& a, const std::string& command_line);

}  // namespace dsrun
