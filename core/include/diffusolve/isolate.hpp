// diffusolve/isolate.hpp — run a piece of code in a throw-away child process first.
//
// A task plugin may crash (segfault, abort) or hang on some inputs. Code that must evaluate a task
// at inputs the user did not choose (AutoDiffTask's sparsity probes at the test conditions) first
// runs the evaluation in a forked child with run_isolated(): when the child crashes, hangs past
// the limit or throws, the caller skips that input instead of dying with it. The child's effects
// on memory are discarded; it shares open files, so it must not write to them.
//
// Example:
//   ds::IsolatedOutcome out = ds::run_isolated([&] { task.constraint_jacobian(x, y, g, h, jac); },
//                                              10.0);
//   if (!out.ok) std::fprintf(stderr, "skipped: %s\n", out.what.c_str());
#pragma once

#include <functional>
#include <string>

namespace ds {

struct IsolatedOutcome {
  /// The child ran f to its end without throwing.
  bool ok = false;
  /// Otherwise what happened: "killed by signal 11", "threw: <message>", "timed out after 10 s".
  std::string what;
};

/// Runs f in a forked child process (Linux; elsewhere f runs in-process inside a try block) and
/// waits up to timeout_s seconds (<= 0: no limit) for it. The child dies with the caller
/// (PR_SET_PDEATHSIG) and is killed at the limit. Thread-safe; f should only compute.
IsolatedOutcome run_isolated(const std::function<void()>& f, double timeout_s);

}  // namespace ds
