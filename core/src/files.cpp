#include "diffusolve/files.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "diffusolve/types.hpp"

namespace ds {

void replace_file(const std::string& tmp, const std::string& path) {
  const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    ::unlink(tmp.c_str());
    throw InvalidInput("cannot write " + path + ": rename failed (" + why + ")");
  }
}

void write_text_atomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  std::ofstream f(tmp, std::ios::trunc);
  if (!f) throw InvalidInput("cannot write " + path + " (cannot create " + tmp + ")");
  f << text;
  f.close();
  if (!f) {
    ::unlink(tmp.c_str());
    throw InvalidInput("cannot write " + path);
  }
  replace_file(tmp, path);
}

bool file_exists(const std::string& path) {
  std::error_code ec;
  return std::filesystem::exists(path, ec);
}

}  // namespace ds
