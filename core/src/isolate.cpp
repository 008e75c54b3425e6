#include "diffusolve/isolate.hpp"

#include <algorithm>
#include <exception>

#ifdef __linux__
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <thread>
#endif

namespace ds {

#ifdef __linux__
namespace {

// The child reports a thrown message through this pipe (at most this many bytes).
constexpr std::size_t kMaxMessage = 512;

}  // namespace

IsolatedOutcome run_isolated(const std::function<void()>& f, double timeout_s) {
  int fds[2];
  if (::pipe(fds) != 0)
    return {false, std::string("cannot create a pipe: ") + std::strerror(errno)};
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    return {false, std::string("cannot fork: ") + std::strerror(errno)};
  }
  if (pid == 0) {
    ::close(fds[0]);
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(3);
    // A crash here is an expected outcome: die of it at once and quietly, without the crash
    // handlers the caller may have installed (a sanitizer's report and symbolization take
    // seconds, the solve that needed this probe has its own time limit).
    for (const int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) ::signal(sig, SIG_DFL);
    int code = 0;
    std::string message;
    try {
      f();
    } catch (const std::exception& e) {
      message = e.what();
      code = 1;
    } catch (...) {
      message = "an exception of unknown type";
      code = 1;
    }
    if (!message.empty()) {
      const std::size_t len = std::min(message.size(), kMaxMessage);
      [[maybe_unused]] const ssize_t w = ::write(fds[1], message.data(), len);
    }
    ::_exit(code);  // no atexit handlers, no stdio flush: the parent's buffers stay the parent's
  }
  ::close(fds[1]);
  int status = 0;
  const auto start = std::chrono::steady_clock::now();
  bool timed_out = false;
  for (;;) {
    const pid_t r = ::waitpid(pid, &status, timeout_s > 0 ? WNOHANG : 0);
    if (r == pid) break;
    if (r < 0 && errno != EINTR) {
      ::close(fds[0]);
      return {false, std::string("cannot wait for the child: ") + std::strerror(errno)};
    }
    if (r == 0) {
      const double waited =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (waited >= timeout_s) {
        ::kill(pid, SIGKILL);
        timed_out = true;
        while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
        }
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(waited < 0.1 ? 1 : 10));
    }
  }
  char buf[kMaxMessage];
  ssize_t got = 0;
  while ((got = ::read(fds[0], buf, sizeof buf)) < 0 && errno == EINTR) {
  }
  ::close(fds[0]);
  IsolatedOutcome out;
  if (timed_out) {
    out.what = "timed out after " + std::to_string(static_cast<long long>(timeout_s)) + " s";
  } else if (WIFSIGNALED(status)) {
    out.what = "killed by signal " + std::to_string(WTERMSIG(status));
  } else if (WIFEXITED(status) && WEXITSTATUS(status) == 0) {
    out.ok = true;
  } else if (got > 0) {
    out.what = "threw: " + std::string(buf, static_cast<std::size_t>(got));
  } else {
    out.what = "exited with code " + std::to_string(WEXITSTATUS(status));
  }
  return out;
}

#else

IsolatedOutcome run_isolated(const std::function<void()>& f, double) {
  try {
    f();
    return {true, {}};
  } catch (const std::exception& e) {
    return {false, std::string("threw: ") + e.what()};
  }
}

#endif

}  // namespace ds
