#include "diffusolve/journal.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <utility>

#include "diffusolve/types.hpp"

namespace ds {
namespace {

constexpr char kMagic[] = "DSJOURNAL1\n";
constexpr std::size_t kMagicLen = sizeof(kMagic) - 1;

std::array<std::uint32_t, 256> crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}

template <typename T>
void put(std::string& s, const T& v) {
  s.append(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <typename T>
T get(const char*& p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  p += sizeof(T);
  return v;
}

std::size_t payload_size(int n) {
  return 8 + 4 + 4 + 8 + 8 + 8 + 1 + 4 + 8 + 1 + 8 * static_cast<std::size_t>(n);
}

bool write_all(int fd, const char* p, std::size_t len) {
  while (len > 0) {
    const ssize_t w = ::write(fd, p, len);
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += w;
    len -= static_cast<std::size_t>(w);
  }
  return true;
}

std::string read_file(int fd) {
  std::string s;
  char buf[1 << 16];
  ::lseek(fd, 0, SEEK_SET);
  for (;;) {
    const ssize_t r = ::read(fd, buf, sizeof buf);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) break;
    s.append(buf, static_cast<std::size_t>(r));
  }
  return s;
}

}  // namespace

std::uint32_t crc32(const void* data, std::size_t size) {
  static const auto table = crc_table();
  std::uint32_t c = 0xFFFFFFFFu;
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < size; ++i) c = table[(c ^ p[i]) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

AttemptJournal::AttemptJournal(std::string path, std::string key, int n,
                               std::vector<Attempt>* recovered)
    : path_(std::move(path)), key_(std::move(key)), n_(n) {
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0)
    throw InvalidInput("journal " + path_ + ": cannot open (" + std::strerror(errno) + ")");
  const std::string s = read_file(fd_);
  if (s.empty()) {
    write_header();
    return;
  }
  const auto foreign = [&](const std::string& why) {
    ::close(fd_);
    fd_ = -1;
    return InvalidInput("journal " + path_ + ": " + why +
                        "; it belongs to another collection (run with the same arguments, or "
                        "delete it to start over)");
  };
  if (s.size() < kMagicLen + 4 || s.compare(0, kMagicLen, kMagic) != 0) {
    // A header torn by a kill during creation: nothing was recorded yet, start afresh.
    if (s.size() < kMagicLen + 4 && std::string(kMagic).compare(0, s.size(), s) == 0) {
      reset();
      return;
    }
    throw foreign("not a diffusolve journal");
  }
  const char* p = s.data() + kMagicLen;
  const auto keylen = get<std::uint32_t>(p);
  const std::size_t header_len = kMagicLen + 4 + keylen + 4;
  if (s.size() < header_len) {
    reset();
    return;
  }
  const std::string file_key(p, keylen);
  p += keylen;
  const auto file_n = get<std::int32_t>(p);
  if (file_key != key_) throw foreign("collection key differs");
  if (file_n != n_) throw foreign("dimension n differs");
  const std::size_t plen = payload_size(n_);
  std::size_t off = header_len;
  while (off + 8 + plen <= s.size()) {
    const char* q = s.data() + off;
    const auto len = get<std::uint32_t>(q);
    const auto crc = get<std::uint32_t>(q);
    if (len != plen || crc32(q, plen) != crc) break;
    Attempt a;
    a.job = get<std::uint64_t>(q);
    a.condition = get<std::int32_t>(q);
    a.guess = get<std::int32_t>(q);
    a.guess_seed = get<std::uint64_t>(q);
    a.objective = get<double>(q);
    a.max_violation = get<double>(q);
    a.status = get<std::int8_t>(q);
    a.iterations = get<std::int32_t>(q);
    a.time_s = get<double>(q);
    a.verified = get<std::uint8_t>(q) != 0;
    a.x.resize(n_);
    std::memcpy(a.x.data(), q, 8 * static_cast<std::size_t>(n_));
    if (recovered) recovered->push_back(std::move(a));
    off += 8 + plen;
  }
  if (off != s.size() && ::ftruncate(fd_, static_cast<off_t>(off)) != 0)
    throw InvalidInput("journal " + path_ + ": cannot cut the torn tail (" + std::strerror(errno) +
                       ")");
  ::lseek(fd_, 0, SEEK_END);
}

AttemptJournal::~AttemptJournal() {
  if (fd_ >= 0) ::close(fd_);
}

void AttemptJournal::write_header() {
  std::string h(kMagic, kMagicLen);
  put(h, static_cast<std::uint32_t>(key_.size()));
  h += key_;
  put(h, static_cast<std::int32_t>(n_));
  if (::ftruncate(fd_, 0) != 0 || ::lseek(fd_, 0, SEEK_SET) != 0 ||
      !write_all(fd_, h.data(), h.size()) || ::fdatasync(fd_) != 0)
    throw InvalidInput("journal " + path_ + ": cannot write (" + std::strerror(errno) + ")");
}

void AttemptJournal::append(const Attempt& a) {
  if (a.x.size() != n_)
    throw InvalidInput("journal " + path_ + ": attempt with x of size " +
                       std::to_string(a.x.size()) + ", expected " + std::to_string(n_));
  std::string payload;
  payload.reserve(payload_size(n_));
  put(payload, a.job);
  put(payload, a.condition);
  put(payload, a.guess);
  put(payload, a.guess_seed);
  put(payload, a.objective);
  put(payload, a.max_violation);
  put(payload, a.status);
  put(payload, a.iterations);
  put(payload, a.time_s);
  put(payload, static_cast<std::uint8_t>(a.verified ? 1 : 0));
  payload.append(reinterpret_cast<const char*>(a.x.data()), 8 * static_cast<std::size_t>(n_));
  std::string frame;
  frame.reserve(8 + payload.size());
  put(frame, static_cast<std::uint32_t>(payload.size()));
  put(frame, crc32(payload.data(), payload.size()));
  frame += payload;
  if (!write_all(fd_, frame.data(), frame.size()))
    throw InvalidInput("journal " + path_ + ": cannot append (" + std::strerror(errno) + ")");
}

void AttemptJournal::sync() {
  if (fd_ >= 0) ::fdatasync(fd_);
}

void AttemptJournal::reset() {
  write_header();
}

void AttemptJournal::remove() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  ::unlink(path_.c_str());
}

}  // namespace ds
