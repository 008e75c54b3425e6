#include "diffusolve/loader.hpp"

#include <dirent.h>
#include <dlfcn.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <climits>
#include <cstdlib>
#include <cstring>
#include <set>
#include <string>
#include <utility>
#include <vector>

#ifndef DS_INSTALL_PLUGIN_DIR
#define DS_INSTALL_PLUGIN_DIR ""
#endif

namespace ds {

std::string_view to_string(ds_plugin_kind kind) {
  switch (kind) {
    case DS_PLUGIN_TASK:
      return "task";
    case DS_PLUGIN_SOLVER:
      return "solver";
    case DS_PLUGIN_GENERATOR:
      return "generator";
  }
  return "unknown";
}

namespace {

// Only a string with a '/' is a path (like dlopen): a bare "libx.so" is a file name looked up
// on the search path, never in the current directory.
bool is_path(const std::string& s) {
  return s.find('/') != std::string::npos;
}

bool is_file_name(const std::string& s) {
  return s.size() > 3 && s.compare(s.size() - 3, 3, ".so") == 0;
}

bool is_file(const std::string& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

bool is_dir(const std::string& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

std::string real_path(const std::string& p) {
  char buf[PATH_MAX];
  if (::realpath(p.c_str(), buf) != nullptr) return buf;
  return p;
}

std::string exe_dir() {
  char buf[PATH_MAX];
  const ssize_t len = ::readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  if (len <= 0) return {};
  buf[len] = '\0';
  std::string s(buf);
  const auto slash = s.rfind('/');
  return slash == std::string::npos ? std::string() : s.substr(0, slash);
}

std::string_view kind_prefix(std::uint32_t kind) {
  switch (kind) {
    case DS_PLUGIN_SOLVER:
      return "solver_";
    case DS_PLUGIN_GENERATOR:
      return "generator_";
    default:
      return "";
  }
}

std::string kind_name(std::uint32_t kind) {
  const std::string_view known = to_string(static_cast<ds_plugin_kind>(kind));
  return known == "unknown" ? "unknown kind " + std::to_string(kind) : std::string(known);
}

}  // namespace

// The keys of two ABI guards (DS_PLUGIN_ABI_GUARD, "key=value;...") that differ, as
// "key VALUE (this diffusolve: VALUE)", comma-separated; header hashes shortened to 12 digits.
std::string abi_guard_differences(const std::string& plugin, const std::string& host) {
  using Pairs = std::vector<std::pair<std::string, std::string>>;
  auto parse = [](const std::string& g) {
    Pairs kv;
    for (std::size_t start = 0; start < g.size();) {
      const std::size_t end = std::min(g.find(';', start), g.size());
      const std::string item = g.substr(start, end - start);
      const std::size_t eq = item.find('=');
      if (!item.empty())
        kv.emplace_back(item.substr(0, eq), eq == std::string::npos ? "" : item.substr(eq + 1));
      start = end + 1;
    }
    return kv;
  };
  auto value = [](const Pairs& kv, const std::string& key) -> std::string {
    for (const auto& [k, v] : kv)
      if (k == key) return k == "headers" ? v.substr(0, 12) : v;
    return "(none)";
  };
  const Pairs a = parse(plugin), b = parse(host);
  std::set<std::string> keys;
  for (const auto& kv : {a, b})
    for (const auto& [k, v] : kv) keys.insert(k);
  std::string out;
  for (const auto& k : keys) {
    const std::string va = value(a, k), vb = value(b, k);
    if (va == vb) continue;
    if (!out.empty()) out += ", ";
    out += k + " " + va + " (this diffusolve: " + vb + ")";
  }
  return out.empty() ? "the guards differ" : out;
}

void check_plugin_file_safety(const std::string& path) {
  const char* allow = std::getenv("DIFFUSOLVE_ALLOW_UNSAFE_PLUGINS");
  if (allow != nullptr && std::string(allow) == "1") return;
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return;
  if ((st.st_mode & S_IWOTH) != 0)
    throw PluginError(PluginErrorCode::kUnsafeFile,
                      "refusing plugin " + path +
                          ": the file is world-writable (chmod o-w it, or set "
                          "DIFFUSOLVE_ALLOW_UNSAFE_PLUGINS=1 if you trust it)");
  if (st.st_uid != ::geteuid() && st.st_uid != 0)
    throw PluginError(PluginErrorCode::kUnsafeFile,
                      "refusing plugin " + path + ": it is owned by user id " +
                          std::to_string(st.st_uid) +
                          ", neither you nor root (set DIFFUSOLVE_ALLOW_UNSAFE_PLUGINS=1 if you "
                          "trust it)");
}

namespace {

struct OpenPlugin {
  std::shared_ptr<void> handle;
  ds_plugin_info info{};
  std::string path;
};

OpenPlugin open_plugin(const std::string& name_or_path, std::uint32_t kind) {
  OpenPlugin p;
  p.path = real_path(
      resolve_plugin(name_or_path, static_cast<ds_plugin_kind>(kind == 0 ? DS_PLUGIN_TASK : kind)));
  check_plugin_file_safety(p.path);
  ::dlerror();
  // RTLD_NODELETE: a plugin's code stays mapped for the life of the process. Unmapping it (and
  // the libraries it pulled in: Ipopt, MUMPS, a threaded BLAS) while their threads or static
  // destructors are still live crashes at exit; keeping it is what CasADi and others do too.
  void* h = ::dlopen(p.path.c_str(), RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
  if (h == nullptr) {
    const char* err = ::dlerror();
    throw PluginError(PluginErrorCode::kNotLoadable, "cannot load plugin " + p.path +
                                                         " (not a loadable shared library?): " +
                                                         (err ? err : "unknown dlopen error"));
  }
  p.handle = std::shared_ptr<void>(h, [](void* hh) { ::dlclose(hh); });
  ::dlerror();
  void* sym = ::dlsym(h, DS_PLUGIN_ENTRY_SYMBOL);
  if (sym == nullptr)
    throw PluginError(PluginErrorCode::kNoEntry,
                      "plugin " + p.path +
                          " has no entry symbol '" DS_PLUGIN_ENTRY_SYMBOL
                          "' (is it a diffusolve plugin? build it with DS_TASK_PLUGIN, "
                          "DS_SOLVER_PLUGIN or DS_GENERATOR_PLUGIN)");
  auto entry = reinterpret_cast<ds_plugin_entry_fn>(sym);
  std::memset(&p.info, 0, sizeof(p.info));
  if (entry(&p.info) != 0)
    throw PluginError(PluginErrorCode::kNoEntry, "plugin " + p.path +
                                                     ": entry point '" DS_PLUGIN_ENTRY_SYMBOL
                                                     "' reported failure");
  if (p.info.abi_version != DS_PLUGIN_ABI_VERSION)
    throw PluginError(
        PluginErrorCode::kAbiMismatch,
        "plugin " + p.path + " was built for diffusolve plugin ABI version " +
            std::to_string(p.info.abi_version) + ", but this diffusolve uses ABI version " +
            std::to_string(DS_PLUGIN_ABI_VERSION) + "; rebuild the plugin against this diffusolve");
  const std::string host_guard = DS_PLUGIN_ABI_GUARD;
  const std::string plugin_guard = p.info.abi_guard == nullptr ? "" : p.info.abi_guard;
  if (plugin_guard != host_guard)
    throw PluginError(PluginErrorCode::kAbiMismatch,
                      "plugin " + p.path +
                          " was built against other diffusolve headers or another toolchain: " +
                          abi_guard_differences(plugin_guard, host_guard) +
                          "; rebuild the plugin against this diffusolve");
  if (p.info.name == nullptr || p.info.create == nullptr || p.info.destroy == nullptr)
    throw PluginError(PluginErrorCode::kNoEntry,
                      "plugin " + p.path + ": entry point filled an incomplete info struct");
  if (kind != 0 && p.info.kind != kind)
    throw PluginError(PluginErrorCode::kWrongKind,
                      "plugin " + p.path + " is a " + kind_name(p.info.kind) + " plugin ('" +
                          p.info.name + "'), but a " + kind_name(kind) + " plugin was expected");
  return p;
}

PluginDescription to_description(const OpenPlugin& p) {
  PluginDescription d;
  d.path = p.path;
  d.kind = static_cast<ds_plugin_kind>(p.info.kind);
  d.name = p.info.name;
  d.description = p.info.description ? p.info.description : "";
  return d;
}

template <class T>
std::shared_ptr<T> load(const std::string& name_or_path, std::uint32_t kind,
                        PluginDescription* description) {
  OpenPlugin p = open_plugin(name_or_path, kind);
  char error[1024] = {0};
  void* obj = p.info.create(error, sizeof(error));
  if (obj == nullptr)
    throw PluginError(PluginErrorCode::kCreateFailed, "plugin " + p.path + " ('" + p.info.name +
                                                          "') failed to create its " +
                                                          kind_name(kind) + ": " + error);
  if (description != nullptr) *description = to_description(p);
  auto destroy = p.info.destroy;
  auto handle = p.handle;
  return std::shared_ptr<T>(static_cast<T*>(obj), [destroy, handle](T* o) {
    destroy(static_cast<void*>(o));
    (void)handle;  // keeps the library loaded until the object is gone
  });
}

}  // namespace

namespace {
void split_path_env(const char* var, std::vector<std::string>& dirs) {
  if (const char* env = std::getenv(var)) {
    std::string s(env);
    std::size_t start = 0;
    while (start <= s.size()) {
      const auto colon = s.find(':', start);
      const std::string d =
          s.substr(start, colon == std::string::npos ? std::string::npos : colon - start);
      if (!d.empty()) dirs.push_back(d);  // empty entries would mean "." : never implied
      if (colon == std::string::npos) break;
      start = colon + 1;
    }
  }
}

std::vector<std::string> existing_unique(const std::vector<std::string>& dirs) {
  std::vector<std::string> out;
  std::set<std::string> seen;
  for (const auto& d : dirs) {
    if (!is_dir(d)) continue;
    const std::string r = real_path(d);
    if (seen.insert(r).second) out.push_back(r);
  }
  return out;
}
}  // namespace

std::vector<std::string> plugin_search_path() {
  std::vector<std::string> dirs;
  split_path_env("DIFFUSOLVE_PLUGIN_PATH", dirs);
  const std::string exe = exe_dir();
  if (!exe.empty()) {
    dirs.push_back(exe + "/plugins");
    dirs.push_back(exe + "/../plugins");
  }
  const std::string install = DS_INSTALL_PLUGIN_DIR;
  if (!install.empty()) dirs.push_back(install);
  return existing_unique(dirs);
}

std::vector<std::string> data_search_path() {
  std::vector<std::string> dirs;
  split_path_env("DIFFUSOLVE_DATA_PATH", dirs);
  const std::string exe = exe_dir();
  if (!exe.empty()) {
    dirs.push_back(exe + "/data");
    dirs.push_back(exe + "/../data");
    dirs.push_back(exe + "/../share/diffusolve/data");
  }
  dirs.push_back(DS_INSTALL_DATA_DIR);
  dirs.push_back(DS_SOURCE_DATA_DIR);
  return existing_unique(dirs);
}

std::string find_data_file(const std::string& relative) {
  for (const auto& d : data_search_path()) {
    const std::string p = d + "/" + relative;
    if (::access(p.c_str(), R_OK) == 0) return p;
  }
  return {};
}

std::string resolve_plugin(const std::string& name_or_path, ds_plugin_kind kind) {
  if (name_or_path.empty()) throw PluginError(PluginErrorCode::kNotFound, "empty plugin name");
  if (is_path(name_or_path)) {
    if (is_file(name_or_path)) return name_or_path;
    throw PluginError(PluginErrorCode::kNotFound, "plugin file not found: " + name_or_path +
                                                      " (tried: " + real_path(name_or_path) + ")");
  }
  std::vector<std::string> tried;
  const bool file_name = is_file_name(name_or_path);
  const std::string prefixed =
      file_name ? name_or_path : "lib" + std::string(kind_prefix(kind)) + name_or_path + ".so";
  const std::string plain = file_name ? name_or_path : "lib" + name_or_path + ".so";
  for (const auto& dir : plugin_search_path()) {
    for (const auto& file : {prefixed, plain}) {
      const std::string p = dir + "/" + file;
      if (std::find(tried.begin(), tried.end(), p) != tried.end()) continue;
      tried.push_back(p);
      if (is_file(p)) return p;
    }
  }
  std::string msg = "no " + kind_name(kind) + " plugin named '" + name_or_path + "'; tried:";
  if (tried.empty()) msg += " (no plugin directory exists)";
  for (const auto& t : tried) msg += "\n  " + t;
  msg +=
      "\n(search path: $DIFFUSOLVE_PLUGIN_PATH, plugins/ beside the executable, ../plugins, "
      "the install directory; never the current directory: give ./" +
      (file_name ? name_or_path : plain) +
      " for a plugin there; run `dsrun list` to see what is available)";
  throw PluginError(PluginErrorCode::kNotFound, msg);
}

PluginDescription describe_plugin(const std::string& name_or_path, std::uint32_t kind) {
  return to_description(open_plugin(name_or_path, kind));
}

std::vector<PluginDescription> discover_plugins(std::vector<std::string>* errors) {
  std::vector<PluginDescription> out;
  std::set<std::string> seen;
  for (const auto& dir : plugin_search_path()) {
    DIR* d = ::opendir(dir.c_str());
    if (d == nullptr) continue;
    std::vector<std::string> files;
    while (dirent* e = ::readdir(d)) {
      const std::string f = e->d_name;
      const bool companion = f.size() > 9 && f.compare(f.size() - 9, 9, ".torch.so") == 0;
      if (!companion && f.size() > 6 && f.rfind("lib", 0) == 0 &&
          f.compare(f.size() - 3, 3, ".so") == 0)
        files.push_back(dir + "/" + f);
    }
    ::closedir(d);
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      if (!seen.insert(real_path(f)).second) continue;
      try {
        out.push_back(describe_plugin(f, 0));
      } catch (const std::exception& e) {
        if (errors != nullptr) errors->push_back(e.what());
      }
    }
  }
  return out;
}

std::shared_ptr<Task> load_task(const std::string& s, PluginDescription* d) {
  return load<Task>(s, DS_PLUGIN_TASK, d);
}
std::shared_ptr<Solver> load_solver(const std::string& s, PluginDescription* d) {
  return load<Solver>(s, DS_PLUGIN_SOLVER, d);
}
std::shared_ptr<Generator> load_generator(const std::string& s, PluginDescription* d) {
  return load<Generator>(s, DS_PLUGIN_GENERATOR, d);
}

}  // namespace ds
