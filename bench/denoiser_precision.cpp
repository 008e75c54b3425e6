// ds_denoiser_precision — how precisely dm / cdm models reconstruct held-out optima: per model,
// the x0-reconstruction error (RMS on the model's unit box [-1, 1]) at noise levels 0.01 ... 1
// of its K steps, on the validation split of its training data (its own seed and fraction: rows
// it was not trained on), next to the error of the mode-matched lookup (the nearest-in-x optimum
// of a neighbouring training condition). The precision benchmark of bench/precision.sh.
//
//   build/bench/ds_denoiser_precision TASK DATA.h5 MODEL.h5 [MODEL.h5 ...] [--rows N]
//   e.g. build/bench/ds_denoiser_precision two_car data/two_car/train.h5 data/two_car/cdm.h5
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <vector>

#include "diffusolve/learn/diffusion_generator.hpp"
#include "diffusolve/loader.hpp"

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc), models;
  long long rows = 4000;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--rows") {
      char* end = nullptr;
      rows = i + 1 < args.size() ? std::strtoll(args[i + 1].c_str(), &end, 10) : -1;
      if (i + 1 >= args.size() || *end != '\0' || rows < 0) {
        std::fprintf(stderr, "ds_denoiser_precision: --rows needs a count >= 0 (0: all)\n");
        return 2;
      }
      ++i;
    } else {
      models.push_back(args[i]);
    }
  }
  if (models.size() < 3) {
    std::fprintf(stderr,
                 "usage: ds_denoiser_precision TASK DATA.h5 MODEL.h5 [MODEL.h5 ...] [--rows N]\n");
    return 2;
  }
  try {
    const auto task = ds::load_task(models[0]);
    const std::string data = models[1];
    bool header = false;
    for (std::size_t m = 2; m < models.size(); ++m) {
      const ds::learn::DenoiserPrecision p =
          ds::learn::denoiser_precision(*task, models[m], data, rows);
      if (!header) {
        std::printf("%-40s %-4s %-9s %6s", "model", "pred", "retrieval", "rows");
        for (double l : p.levels)
          std::printf(" %9s", ("t=" + std::to_string(l).substr(0, 4)).c_str());
        std::printf(" %9s\n", "lookup");
        header = true;
      }
      std::printf("%-40s %-4s %-9s %6lld", p.model.c_str(), p.prediction.c_str(),
                  p.retrieval ? "on" : "off", p.rows);
      for (double e : p.x0_rmse) std::printf(" %9.4f", e);
      std::printf(" %9.4f%s\n", p.lookup_rmse, p.same_dataset ? "" : "  (trained on other data)");
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ds_denoiser_precision: %s\n", e.what());
    return 1;
  }
  return 0;
}
