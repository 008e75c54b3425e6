#include "blas.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include <cstdlib>
#include <mutex>

namespace dspy {

namespace {

int g_solve_threads = 1;
std::mutex g_mutex;
int g_users = 0, g_saved = -1;

using SetFn = void (*)(int);
using GetFn = int (*)();

/// The loaded OpenBLAS (numpy's, or the one MUMPS linked: one library), or nullptr.
void* openblas() {
  for (const char* name : {"libopenblas.so.0", "libopenblasp-r0.3.21.so", "libopenblas.so"}) {
    if (void* h = ::dlopen(name, RTLD_NOW | RTLD_NOLOAD)) return h;
  }
  return nullptr;
}

void set_threads(int n) {
  if (void* h = openblas()) {
    if (auto set = reinterpret_cast<SetFn>(::dlsym(h, "openblas_set_num_threads"))) set(n);
    ::dlclose(h);  // NOLOAD took a reference
  }
}

int get_threads() {
  int n = -1;
  if (void* h = openblas()) {
    if (auto get = reinterpret_cast<GetFn>(::dlsym(h, "openblas_get_num_threads"))) n = get();
    ::dlclose(h);
  }
  return n;
}

}  // namespace

void init_blas_threads() {
  const char* env = std::getenv("OPENBLAS_NUM_THREADS");
  const int n = env ? std::atoi(env) : 0;
  g_solve_threads = n > 0 ? n : 1;
}

void blas_threads_in_worker() {
  static pid_t done_in = 0;
  if (done_in == ::getpid()) return;
  set_threads(g_solve_threads);
  done_in = ::getpid();
}

SolveBlasThreads::SolveBlasThreads() {
  const std::lock_guard<std::mutex> lock(g_mutex);
  if (g_users++ == 0) {
    g_saved = get_threads();
    if (g_saved > 0 && g_saved != g_solve_threads) set_threads(g_solve_threads);
  }
}

SolveBlasThreads::~SolveBlasThreads() {
  const std::lock_guard<std::mutex> lock(g_mutex);
  if (--g_users == 0 && g_saved > 0 && g_saved != g_solve_threads) set_threads(g_saved);
}

}  // namespace dspy
