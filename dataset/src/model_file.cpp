#include "diffusolve/model_file.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <numeric>

#include "diffusolve/files.hpp"
#include "diffusolve/seal.hpp"
#include "diffusolve/types.hpp"
#include "hdf5_util.hpp"

namespace ds {
namespace {

using hdf5::Id;

std::string escape(const std::string& name) {  // '/' would make groups
  std::string s = name;
  for (char& c : s)
    if (c == '/') c = '|';
  return s;
}
std::string unescape(const std::string& name) {
  std::string s = name;
  for (char& c : s)
    if (c == '|') c = '/';
  return s;
}

}  // namespace

const std::string& ModelFile::attr(const std::string& key) const {
  const auto it = attrs.find(key);
  if (it == attrs.end()) throw InvalidInput("model file: missing attribute '" + key + "'");
  return it->second;
}

const ModelArray* ModelFile::find(const std::string& name) const {
  for (const auto& a : arrays)
    if (a.name == name) return &a;
  return nullptr;
}

void write_model_file(const std::string& path, const ModelFile& m) {
  hdf5::quiet_hdf5();
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  const auto fail = [&](const std::string& what) {
    ::unlink(tmp.c_str());
    throw InvalidInput("cannot write model file " + path + ": " + what);
  };
  {
    Id fcpl{H5Pcreate(H5P_FILE_CREATE), H5Pclose};
    if (fcpl < 0 || H5Pset_userblock(fcpl, kSealBytes) < 0) fail("HDF5 user block");
    Id f{H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, fcpl, H5P_DEFAULT), H5Fclose};
    if (f < 0) fail("cannot create " + tmp);
    std::map<std::string, std::string> attrs = m.attrs;
    attrs["schema"] = "diffusolve-model";
    attrs["schema_version"] = std::to_string(kModelSchemaVersion);
    for (const auto& [k, v] : attrs) {
      Id t{H5Tcopy(H5T_C_S1), H5Tclose};
      H5Tset_size(t, std::max<std::size_t>(1, v.size()));
      Id sp{H5Screate(H5S_SCALAR), H5Sclose};
      Id a{H5Acreate2(f, k.c_str(), t, sp, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
      std::string buf = v;
      buf.resize(std::max<std::size_t>(1, v.size()), '\0');
      if (a < 0 || H5Awrite(a, t, buf.data()) < 0) fail("attribute " + k);
    }
    Id g{H5Gcreate2(f, "params", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
    if (g < 0) fail("group params");
    for (const auto& arr : m.arrays) {
      const auto count =
          std::accumulate(arr.shape.begin(), arr.shape.end(), std::int64_t{1}, std::multiplies<>());
      if (count != static_cast<std::int64_t>(arr.data.size()))
        fail("array " + arr.name + " has " + std::to_string(arr.data.size()) +
             " values for its shape");
      std::vector<hsize_t> dims(arr.shape.begin(), arr.shape.end());
      if (dims.empty()) dims.push_back(1);
      Id sp{H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose};
      Id d{H5Dcreate2(g, escape(arr.name).c_str(), H5T_IEEE_F32LE, sp, H5P_DEFAULT, H5P_DEFAULT,
                      H5P_DEFAULT),
           H5Dclose};
      if (d < 0 || (count > 0 && H5Dwrite(d, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                                          arr.data.data()) < 0))
        fail("array " + arr.name);
    }
    if (H5Fflush(f, H5F_SCOPE_GLOBAL) < 0) fail("flush");
  }
  const auto attr = [&](const char* key) {
    const auto it = m.attrs.find(key);
    return it == m.attrs.end() ? std::string() : it->second;
  };
  try {
    write_seal(tmp, Seal{"model", kModelSchemaVersion, attr("task"), attr("generator"), 0, ""});
  } catch (const InvalidInput& e) {
    fail(e.what());
  }
  replace_file(tmp, path);  // fsync + atomic rename
}

namespace {

ModelFile read_unchecked(const std::string& path, bool sealed,
                         const std::string& expected_generator, const std::string& expected_task) {
  hdf5::quiet_hdf5();
  const auto fail = [&](const std::string& what) -> InvalidInput {
    return InvalidInput("model file " + path + ": " + what);
  };
  if (::access(path.c_str(), R_OK) != 0)
    throw fail(std::string("cannot read the file (") + std::strerror(errno) + ")");
  if (sealed) {  // before HDF5 reads a byte (seal.hpp)
    const Seal s = check_seal(path, "model file " + path, "model", kModelSchemaVersion);
    if (!expected_generator.empty() && s.generator != expected_generator)
      throw InvalidInput("model file " + path + " is a '" + s.generator + "' model, expected a '" +
                         expected_generator + "' model");
    if (!expected_task.empty() && s.task != expected_task)
      throw InvalidInput("model file " + path + " was trained for task '" + s.task +
                         "', not for task '" + expected_task + "'");
  }
  if (H5Fis_hdf5(path.c_str()) <= 0) throw fail("not an HDF5 file (corrupt or truncated?)");
  Id f{H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  if (f < 0) throw fail("cannot open as HDF5 (corrupt or truncated?)");
  ModelFile m;
  H5O_info_t oinfo;
  if (H5Oget_info(f, &oinfo) < 0) throw fail("cannot read the root object");
  for (hsize_t i = 0; i < oinfo.num_attrs; ++i) {
    Id a{H5Aopen_by_idx(f, ".", H5_INDEX_NAME, H5_ITER_INC, i, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
    if (a < 0) throw fail("cannot read attribute " + std::to_string(i));
    char name[256] = {0};
    H5Aget_name(a, sizeof name - 1, name);
    Id t{H5Aget_type(a), H5Tclose};
    if (H5Tget_class(t) != H5T_STRING || H5Tis_variable_str(t) > 0) continue;
    const std::size_t size = H5Tget_size(t);
    if (size > (1u << 24)) throw fail(std::string("attribute ") + name + " is too large");
    Id mem{H5Tcopy(H5T_C_S1), H5Tclose};
    H5Tset_size(mem, size + 1);
    std::string v(size + 1, '\0');
    if (H5Aread(a, mem, v.data()) < 0) throw fail(std::string("attribute ") + name);
    v.resize(std::strlen(v.c_str()));
    m.attrs[name] = v;
  }
  if (m.attrs["schema"] != "diffusolve-model")
    throw fail("not a diffusolve model file (attribute schema != 'diffusolve-model')");
  if (m.attrs["schema_version"] != std::to_string(kModelSchemaVersion))
    throw fail("schema version " + m.attrs["schema_version"] + ", this diffusolve reads version " +
               std::to_string(kModelSchemaVersion));
  Id g{H5Gopen2(f, "params", H5P_DEFAULT), H5Gclose};
  if (g < 0) throw fail("missing group 'params'");
  H5G_info_t ginfo;
  if (H5Gget_info(g, &ginfo) < 0) throw fail("cannot list 'params'");
  for (hsize_t i = 0; i < ginfo.nlinks; ++i) {
    char name[512] = {0};
    if (H5Lget_name_by_idx(g, ".", H5_INDEX_NAME, H5_ITER_INC, i, name, sizeof name - 1,
                           H5P_DEFAULT) < 0)
      throw fail("cannot list 'params'");
    Id d{H5Dopen2(g, name, H5P_DEFAULT), H5Dclose};
    if (d < 0) throw fail(std::string("cannot open array ") + name);
    Id sp{H5Dget_space(d), H5Sclose};
    const int rank = H5Sget_simple_extent_ndims(sp);
    if (rank < 1 || rank > 8) throw fail(std::string("array ") + name + " has a bad rank");
    std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
    H5Sget_simple_extent_dims(sp, dims.data(), nullptr);
    ModelArray arr;
    arr.name = unescape(name);
    std::uint64_t count = 1;
    for (hsize_t dd : dims) {
      if (dd > (1u << 30) || count * dd > (std::uint64_t{1} << 31))
        throw fail(std::string("array ") + name + " claims an absurd size (corrupt?)");
      count *= dd;
      arr.shape.push_back(static_cast<std::int64_t>(dd));
    }
    arr.data.resize(count);
    if (count > 0 &&
        H5Dread(d, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, arr.data.data()) < 0)
      throw fail(std::string("array ") + name + " cannot be read (truncated or corrupt)");
    m.arrays.push_back(std::move(arr));
  }
  return m;
}

}  // namespace

ModelFile read_model_file(const std::string& path, const std::string& expected_generator,
                          const std::string& expected_task) {
  ModelFile m;
  try {
    m = read_unchecked(path, true, expected_generator, expected_task);
  } catch (const InvalidInput&) {
    throw;
  } catch (const std::exception& e) {
    throw InvalidInput("model file " + path + ": cannot be read (" + e.what() + "; corrupt?)");
  }
  if (!expected_generator.empty() && m.attrs["generator"] != expected_generator)
    throw InvalidInput("model file " + path + " is a '" + m.attrs["generator"] +
                       "' model, expected a '" + expected_generator + "' model");
  if (!expected_task.empty() && m.attrs["task"] != expected_task)
    throw InvalidInput("model file " + path + " was trained for task '" + m.attrs["task"] +
                       "', not for task '" + expected_task + "'");
  return m;
}

ModelFile read_model_file_unsealed(const std::string& path) {
  try {
    return read_unchecked(path, false, {}, {});
  } catch (const InvalidInput&) {
    throw;
  } catch (const std::exception& e) {
    throw InvalidInput("model file " + path + ": cannot be read (" + e.what() + "; corrupt?)");
  }
}

}  // namespace ds
