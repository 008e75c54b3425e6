// diffusolve/rng.hpp — a small, platform-independent random number generator.
//
// std::uniform_real_distribution and friends are implementation-defined, so results would differ
// between standard libraries. ds::Rng (xoshiro256** seeded by splitmix64) produces the same
// stream everywhere, which is what "identical results for a given seed" needs.
//
// Example:
//   ds::Rng rng(ds::derive_seed(seed, condition_index));
//   double u = rng.uniform(-1.0, 1.0);
#pragma once

#include <cstdint>

namespace ds {

/// Mixes a base seed with a stream index into an independent seed (splitmix64 of both).
std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream);

class Rng {
 public:
  explicit Rng(std::uint64_t seed);
  /// Next 64 random bits.
  std::uint64_t next();
  /// Uniform in [0, 1) with 53 random bits.
  double uniform01();
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform01(); }
  /// Standard normal (Box-Muller, both values used).
  double normal();
  /// Uniform integer in [0, n).
  std::uint64_t below(std::uint64_t n);

 private:
  std::uint64_t s_[4];
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace ds
