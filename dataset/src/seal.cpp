#include "diffusolve/seal.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <map>

#include "diffusolve/provenance.hpp"
#include "diffusolve/types.hpp"

namespace ds {
namespace {

constexpr const char* kMagic = "diffusolve-seal 1\n";

bool safe_value(const std::string& v) {
  for (const char c : v)
    if (c == '\n' || c == '\r' || c == '\0' || c == ' ') return false;
  return !v.empty() && v.size() <= 128;
}

std::string read_block(const std::string& path, const std::string& what, std::uint64_t* size) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw InvalidInput(what + ": cannot read the file (" + std::strerror(errno) + ")");
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw InvalidInput(what + ": not a regular file");
  }
  *size = static_cast<std::uint64_t>(st.st_size);
  std::string block(kSealBytes, '\0');
  std::size_t got = 0;
  while (got < kSealBytes) {
    const ssize_t r = ::read(fd, block.data() + got, kSealBytes - got);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) break;
    got += static_cast<std::size_t>(r);
  }
  ::close(fd);
  block.resize(got);
  return block;
}

}  // namespace

Seal parse_seal(const std::string& block, const std::string& what) {
  if (block.rfind(kMagic, 0) != 0) {
    if (block.rfind("\x89HDF\r\n\x1a\n", 0) == 0)
      throw InvalidInput(what +
                         ": an HDF5 file without diffusolve's integrity seal (written by another "
                         "program or by diffusolve before 0.1 sealed its files); if you trust it, "
                         "seal it with `dsrun data seal FILE`");
    throw InvalidInput(what + ": not a diffusolve file (no 'diffusolve-seal' header; corrupt?)");
  }
  std::map<std::string, std::string> fields;
  std::size_t pos = std::strlen(kMagic);
  while (pos < block.size() && block[pos] != '\0') {
    const std::size_t nl = block.find('\n', pos);
    if (nl == std::string::npos) throw InvalidInput(what + ": the seal is cut off (corrupt?)");
    const std::string line = block.substr(pos, nl - pos);
    pos = nl + 1;
    const std::size_t sp = line.find(' ');
    if (sp == std::string::npos || sp == 0)
      throw InvalidInput(what + ": malformed seal line '" + line.substr(0, 60) + "' (corrupt?)");
    const std::string key = line.substr(0, sp), value = line.substr(sp + 1);
    if (!safe_value(value) || !fields.emplace(key, value).second)
      throw InvalidInput(what + ": malformed seal line '" + line.substr(0, 60) + "' (corrupt?)");
  }
  for (std::size_t i = pos; i < block.size(); ++i)
    if (block[i] != '\0') throw InvalidInput(what + ": stray bytes after the seal (corrupt?)");
  const auto need = [&](const char* key) -> const std::string& {
    const auto it = fields.find(key);
    if (it == fields.end())
      throw InvalidInput(what + ": the seal has no '" + key + "' line (corrupt?)");
    return it->second;
  };
  const auto number = [&](const char* key, std::uint64_t max) {
    const std::string& v = need(key);
    std::uint64_t out = 0;
    for (const char c : v) {
      if (c < '0' || c > '9' || out > max / 10)
        throw InvalidInput(what + ": seal field '" + key + "' is not a number: '" + v + "'");
      out = out * 10 + static_cast<std::uint64_t>(c - '0');
    }
    if (out > max) throw InvalidInput(what + ": seal field '" + key + "' is out of range");
    return out;
  };
  Seal s;
  s.kind = need("kind");
  s.schema_version = static_cast<int>(number("schema_version", 1u << 20));
  s.task = need("task") == "-" ? "" : need("task");
  s.generator = need("generator") == "-" ? "" : need("generator");
  s.payload_bytes = number("payload_bytes", std::uint64_t{1} << 50);
  s.payload_sha256 = need("payload_sha256");
  if (s.payload_sha256.size() != 64 ||
      s.payload_sha256.find_first_not_of("0123456789abcdef") != std::string::npos)
    throw InvalidInput(what + ": seal field 'payload_sha256' is not 64 hex characters");
  if (fields.size() != 6)
    throw InvalidInput(what + ": the seal has unknown lines (written by a newer diffusolve?)");
  return s;
}

namespace {

/// Equality of two hex digests without an early exit and without a comparison that tells how
/// close they are. libFuzzer learns compared values (std::string ==, memcmp) and so forged valid
/// seals, letting malformed payloads reach libhdf5, whose own bugs then crashed
/// (tests/fuzz, fuzz_model: a SEGV in H5A__close); an OR of XORs gives it nothing to learn.
bool same_digest(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned acc = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    acc |=
        static_cast<unsigned>(static_cast<unsigned char>(a[i]) ^ static_cast<unsigned char>(b[i]));
  return acc == 0;
}

}  // namespace

Seal check_seal(const std::string& path, const std::string& what, const std::string& expected_kind,
                int expected_version) {
  std::uint64_t size = 0;
  const std::string block = read_block(path, what, &size);
  if (size < kSealBytes) {
    if (block.rfind(kMagic, 0) != 0 && !block.empty())
      (void)parse_seal(block, what);  // not ours: says what it is instead
    throw InvalidInput(what + " is truncated: " + std::to_string(size) +
                       " bytes, shorter than its own seal (incomplete copy or download?)");
  }
  Seal s = parse_seal(block, what);
  if (s.kind != expected_kind)
    throw InvalidInput(what + " is a diffusolve " + s.kind + " file, not a " + expected_kind +
                       " file");
  if (s.schema_version != expected_version)
    throw InvalidInput(what + ": schema version " + std::to_string(s.schema_version) +
                       ", this diffusolve reads version " + std::to_string(expected_version));
  const std::uint64_t payload = size - kSealBytes;
  if (payload < s.payload_bytes)
    throw InvalidInput(what + " is truncated: " + std::to_string(payload) +
                       " bytes of data, its seal says " + std::to_string(s.payload_bytes) +
                       " (incomplete copy or download?)");
  if (payload > s.payload_bytes)
    throw InvalidInput(what + " has " + std::to_string(payload - s.payload_bytes) +
                       " bytes more than its seal says (appended to or corrupt)");
  std::string sha;
  try {
    sha = sha256_file(path, kSealBytes);
  } catch (const std::exception& e) {
    throw InvalidInput(what + ": " + e.what());
  }
  if (!same_digest(sha, s.payload_sha256))
    throw InvalidInput(what +
                       " is corrupt: its contents do not match the SHA-256 in its seal (damaged "
                       "on disk or in transfer; regenerate it or copy it again)");
  return s;
}

bool has_seal_header(const std::string& path, std::string* kind) {
  std::uint64_t size = 0;
  const std::string block = read_block(path, path, &size);
  if (block.rfind(kMagic, 0) != 0) return false;
  try {
    *kind = parse_seal(block, path).kind;
  } catch (const InvalidInput&) {
    kind->clear();
  }
  return true;
}

void write_seal(const std::string& path, Seal seal) {
  const auto fail = [&](const std::string& why) {
    throw InvalidInput("cannot seal " + path + ": " + why);
  };
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) fail(std::strerror(errno));
  if (static_cast<std::uint64_t>(st.st_size) < kSealBytes) fail("shorter than the user block");
  seal.payload_bytes = static_cast<std::uint64_t>(st.st_size) - kSealBytes;
  seal.payload_sha256 = sha256_file(path, kSealBytes);
  const auto value = [&](const std::string& v, const char* key) {
    const std::string out = v.empty() ? "-" : v;
    if (!safe_value(out)) fail(std::string(key) + " '" + v + "' cannot go into a seal");
    return out;
  };
  std::string text = kMagic;
  text += "kind " + value(seal.kind, "kind") + "\n";
  text += "schema_version " + std::to_string(seal.schema_version) + "\n";
  text += "task " + value(seal.task, "task") + "\n";
  text += "generator " + value(seal.generator, "generator") + "\n";
  text += "payload_bytes " + std::to_string(seal.payload_bytes) + "\n";
  text += "payload_sha256 " + seal.payload_sha256 + "\n";
  if (text.size() > kSealBytes) fail("seal text too long");
  text.resize(kSealBytes, '\0');
  const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) fail(std::strerror(errno));
  const ssize_t w = ::pwrite(fd, text.data(), text.size(), 0);
  const int err = errno;
  ::close(fd);
  if (w != static_cast<ssize_t>(text.size())) fail(std::strerror(err));
}

}  // namespace ds
