#include "diffusolve/types.hpp"

#include <array>
#include <string>
#include <utility>

namespace ds {
namespace {
constexpr std::array<std::pair<SolveStatus, std::string_view>, 10> kStatusNames{{
    {SolveStatus::kConverged, "converged"},
    {SolveStatus::kAcceptable, "acceptable"},
    {SolveStatus::kInfeasible, "infeasible"},
    {SolveStatus::kIterationLimit, "iteration_limit"},
    {SolveStatus::kTimeLimit, "time_limit"},
    {SolveStatus::kNumericalError, "numerical_error"},
    {SolveStatus::kError, "error"},
    {SolveStatus::kCrashed, "crashed"},
    {SolveStatus::kTimedOut, "timed_out"},
    {SolveStatus::kNotSolved, "not_solved"},
}};
}  // namespace

std::string_view to_string(SolveStatus s) {
  for (const auto& [status, name] : kStatusNames)
    if (status == s) return name;
  return "unknown";
}

SolveStatus solve_status_from_string(std::string_view s) {
  for (const auto& [status, name] : kStatusNames)
    if (name == s) return status;
  std::string known;
  for (const auto& [status, name] : kStatusNames)
    known += (known.empty() ? "" : ", ") + std::string(name);
  throw InvalidInput("unknown solve status '" + std::string(s) + "' (expected one of: " + known +
                     ")");
}

std::string_view to_string(StartHint h) {
  switch (h) {
    case StartHint::kUnknown:
      return "unknown";
    case StartHint::kNearOptimal:
      return "near_optimal";
  }
  return "unknown";
}

}  // namespace ds
