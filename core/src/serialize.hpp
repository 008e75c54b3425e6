// Internal: a tiny length-prefixed binary encoding for worker messages (same machine, same
// build, so native byte order is fine).
#pragma once

#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <map>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "diffusolve/types.hpp"

namespace ds {

class ByteWriter {
 public:
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    buf_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void put_string(const std::string& s) {
    put(static_cast<std::uint64_t>(s.size()));
    buf_.append(s);
  }
  void put_vec(const Vec& v) {
    put(static_cast<std::uint64_t>(v.size()));
    buf_.append(reinterpret_cast<const char*>(v.data()), sizeof(double) * v.size());
  }
  void put_map(const std::map<std::string, double>& m) {
    put(static_cast<std::uint64_t>(m.size()));
    for (const auto& [k, v] : m) {
      put_string(k);
      put(v);
    }
  }
  /// Writes each field in turn (strings, vectors, maps and trivially copyable values).
  template <class... T>
  void operator()(const T&... fields) {
    (field(fields), ...);
  }
  std::string take() { return std::move(buf_); }

 private:
  template <class T>
  void field(const T& v) {
    if constexpr (std::is_same_v<T, std::string>)
      put_string(v);
    else if constexpr (std::is_same_v<T, Vec>)
      put_vec(v);
    else if constexpr (std::is_same_v<T, std::map<std::string, double>>)
      put_map(v);
    else
      put(v);
  }
  std::string buf_;
};

class ByteReader {
 public:
  explicit ByteReader(const std::string& s) : s_(s) {}
  template <class T>
  T get() {
    T v;
    need(sizeof(T));
    std::memcpy(&v, s_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::string get_string() {
    const auto n = get<std::uint64_t>();
    need(n);
    std::string out = s_.substr(pos_, n);
    pos_ += n;
    return out;
  }
  Vec get_vec() {
    const auto n = get<std::uint64_t>();
    need(n * sizeof(double));
    Vec v(static_cast<Eigen::Index>(n));
    std::memcpy(v.data(), s_.data() + pos_, n * sizeof(double));
    pos_ += n * sizeof(double);
    return v;
  }
  std::map<std::string, double> get_map() {
    std::map<std::string, double> m;
    const auto n = get<std::uint64_t>();
    for (std::uint64_t i = 0; i < n; ++i) {
      std::string k = get_string();
      m[std::move(k)] = get<double>();
    }
    return m;
  }
  /// Reads each field in turn, in the order ByteWriter::operator() wrote them.
  template <class... T>
  void operator()(T&... fields) {
    (field(fields), ...);
  }

 private:
  template <class T>
  void field(T& v) {
    if constexpr (std::is_same_v<T, std::string>)
      v = get_string();
    else if constexpr (std::is_same_v<T, Vec>)
      v = get_vec();
    else if constexpr (std::is_same_v<T, std::map<std::string, double>>)
      v = get_map();
    else
      v = get<T>();
  }
  void need(std::size_t n) const {
    if (n > s_.size() || pos_ > s_.size() - n) throw std::runtime_error("truncated message");
  }
  const std::string& s_;
  std::size_t pos_ = 0;
};

inline bool write_all(int fd, const char* p, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  return true;
}

inline bool read_all(int fd, char* p, std::size_t n) {
  while (n > 0) {
    const ssize_t r = ::read(fd, p, n);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    n -= static_cast<std::size_t>(r);
  }
  return true;
}

inline bool write_frame(int fd, const std::string& payload) {
  const std::uint64_t n = payload.size();
  return write_all(fd, reinterpret_cast<const char*>(&n), sizeof(n)) &&
         write_all(fd, payload.data(), payload.size());
}

inline bool read_frame(int fd, std::string& payload) {
  std::uint64_t n = 0;
  if (!read_all(fd, reinterpret_cast<char*>(&n), sizeof(n))) return false;
  if (n > (1ULL << 31)) return false;
  payload.resize(n);
  return read_all(fd, payload.data(), n);
}

}  // namespace ds
