// diffusolve/model_file.hpp — trained generator models on disk (HDF5, schema "diffusolve-model").
//
// A model file holds named float32 arrays (the network's parameters and buffers, e.g.
// "denoiser.blocks.0.fc1.weight") and string attributes: generator, task, dimensions,
// normalisation, hyper-parameters, dataset hash, git revision, training command. The torch side
// (ds_learn) converts modules to and from this container, so model files need no torch to be
// inspected and are readable from Python (h5py: f["params"][name], f.attrs[...]).
//
// Example:
//   ds::ModelFile m = ds::read_model_file("data/two_car/cdm.h5", "cdm", "two_car");
//   int n = std::stoi(m.attr("num_variables"));
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace ds {

inline constexpr int kModelSchemaVersion = 1;

struct ModelArray {
  std::string name;
  std::vector<std::int64_t> shape;
  std::vector<float> data;  ///< row-major, product(shape) values
};

struct ModelFile {
  std::map<std::string, std::string> attrs;
  std::vector<ModelArray> arrays;

  /// The attribute `key`; throws InvalidInput naming the key when it is missing.
  const std::string& attr(const std::string& key) const;
  const ModelArray* find(const std::string& name) const;
};

/// Reads a model file. Non-empty expected_generator / expected_task must match the file's
/// "generator" / "task" attributes. Throws InvalidInput naming the file for a missing, corrupt,
/// truncated or foreign file, another schema version, or arrays whose size does not match.
ModelFile read_model_file(const std::string& path, const std::string& expected_generator = {},
                          const std::string& expected_task = {});
/// Reads a model file without an integrity seal (seal.hpp), trusting it: only for `dsrun data
/// seal`. Every other reader refuses unsealed files.
ModelFile read_model_file_unsealed(const std::string& path);
/// Writes atomically (temporary file + fsync + rename) and sealed (seal.hpp).
void write_model_file(const std::string& path, const ModelFile& model);

}  // namespace ds
