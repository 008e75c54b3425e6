// Writes the seed corpus of the fuzz targets with the real writers: small valid datasets, model
// files and journals (sweep seeds are the shipped sweeps plus tests/fuzz/corpus/sweep/*).
// Usage: make_seeds CORPUS_DIR   (run by tests/fuzz/run.sh --seeds; the output is committed)
#include <sys/stat.h>

#include <cstdio>
#include <string>

#include "diffusolve/dataset.hpp"
#include "diffusolve/journal.hpp"
#include "diffusolve/model_file.hpp"

namespace {

ds::Dataset small_dataset(int conditions, int guesses) {
  ds::Dataset d;
  ds::DatasetInfo& i = d.info;
  i.task = "toy";
  i.num_variables = 2;
  i.num_conditions = 1;
  i.lower = ds::Vec::Zero(2);
  i.upper = ds::Vec::Constant(2, 2.0);
  i.condition_lower = ds::Vec::Constant(1, -1.0);
  i.condition_upper = ds::Vec::Constant(1, 2.0);
  i.seed = 3;
  i.guesses_per_condition = guesses;
  i.solver = "toy";
  i.generator = "uniform";
  i.collection_key = "seed-corpus";
  for (int c = 0; c < conditions; ++c) {
    d.conditions.push_back(ds::Vec::Constant(1, 0.25 * c));
    for (int g = 0; g < guesses; ++g) {
      ds::Attempt a;
      a.job = static_cast<std::uint64_t>(c * guesses + g);
      a.condition = c;
      a.guess = g;
      a.objective = 0.1 * g;
      a.status = static_cast<std::int8_t>(g % 3);
      a.iterations = 10 + g;
      a.verified = g % 3 == 0;
      a.x = ds::Vec::Constant(2, 0.5 + 0.1 * g);
      d.attempts.push_back(a);
    }
  }
  return d;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_seeds CORPUS_DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  for (const char* sub : {"", "/dataset", "/model", "/journal"}) ::mkdir((dir + sub).c_str(), 0755);
  ds::write_dataset(dir + "/dataset/small.h5", small_dataset(2, 3),
                    {.float32 = false, .compression = 0});
  ds::write_dataset(dir + "/dataset/float32.h5", small_dataset(3, 2),
                    {.float32 = true, .compression = 4});
  ds::write_dataset(dir + "/dataset/empty.h5", small_dataset(1, 0));
  ds::ModelFile m;
  m.attrs = {{"generator", "dm"}, {"task", "toy"}, {"num_variables", "2"}, {"hidden", "4"}};
  m.arrays.push_back({"net.0.weight", {4, 2}, {1, 2, 3, 4, 5, 6, 7, 8}});
  m.arrays.push_back({"net.0.bias", {4}, {0.5f, -0.5f, 1, 0}});
  m.arrays.push_back({"net/scale", {1}, {2}});
  ds::write_model_file(dir + "/model/tiny.h5", m);
  m.arrays.clear();
  m.attrs["generator"] = "cdm";
  ds::write_model_file(dir + "/model/no_arrays.h5", m);
  {
    std::vector<ds::Attempt> none;
    ds::AttemptJournal j(dir + "/journal/three.journal", "fuzz-key", 2, &none);
    for (const auto& a : small_dataset(1, 3).attempts) j.append(a);
    j.sync();
  }
  std::printf("seeds written to %s\n", dir.c_str());
  return 0;
}
