// dsrun subcommands implemented outside main.cpp.
#pragma once

#include <string>

#include "common.hpp"
#include "diffusolve/generator.hpp"

namespace dsrun {

/// `dsrun collect`: multi-start data collection into an HDF5 dataset (resumable, sharded, MPI).
int cmd_collect(const Args& a, const std::string& command_line);
/// `dsrun data info FILE`, `dsrun data merge OUT IN...`, `dsrun data filter IN OUT`.
int cmd_data_info(const Args& a);
int cmd_data_merge(const Args& a, const std::string& command_line);
int cmd_data_filter(const Args& a, const std::string& command_line);

/// `dsrun train`: fits a trainable generator to a dataset.
int cmd_train(const Args& a, const std::string& command_line);
/// --model FILE: the model file of a learned generator (option "model").
void set_generator_model(ds::Generator& generator, const std::string& model);

/// --data FILE: hands the dataset to a generator that reads one (option "data"); an error for
/// generators without that option.
void set_generator_data(ds::Generator& generator, const std::string& data);

}  // namespace dsrun
