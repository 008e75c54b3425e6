#include "diffusolve/dataset.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <functional>

#include "diffusolve/files.hpp"
#include "diffusolve/seal.hpp"
#include "hdf5_util.hpp"

namespace ds {
namespace {

using hdf5::hdf5_error;
using hdf5::Id;
using hdf5::quiet_hdf5;

struct Reader {
  std::string path;
  hid_t file;
  [[noreturn]] void fail(const std::string& what) const {
    throw InvalidInput("dataset " + path + ": " + what);
  }
  bool has_attr(const char* name) const { return H5Aexists(file, name) > 0; }
  std::string str_attr(const char* name) const {
    if (!has_attr(name)) fail(std::string("missing attribute '") + name + "'");
    Id a(H5Aopen(file, name, H5P_DEFAULT), H5Aclose);
    Id t(H5Aget_type(a), H5Tclose);
    if (!a.ok() || !t.ok() || H5Tget_class(t) != H5T_STRING)
      fail(std::string("attribute '") + name + "' is not a string");
    Id mem(H5Tcopy(H5T_C_S1), H5Tclose);
    if (H5Tis_variable_str(t) > 0) {
      H5Tset_size(mem, H5T_VARIABLE);
      char* s = nullptr;
      if (H5Aread(a, mem, &s) < 0) fail(std::string("cannot read attribute '") + name + "'");
      std::string out = s ? s : "";
      H5free_memory(s);
      return out;
    }
    const std::size_t size = H5Tget_size(t);
    H5Tset_size(mem, size + 1);
    std::string out(size + 1, '\0');
    if (H5Aread(a, mem, out.data()) < 0) fail(std::string("cannot read attribute '") + name + "'");
    out.resize(std::strlen(out.c_str()));
    return out;
  }
  template <typename T>
  T num_attr(const char* name, hid_t mem) const {
    if (!has_attr(name)) fail(std::string("missing attribute '") + name + "'");
    Id a(H5Aopen(file, name, H5P_DEFAULT), H5Aclose);
    Id sp(H5Aget_space(a), H5Sclose);
    T v{};
    if (!a.ok() || H5Sget_simple_extent_npoints(sp) != 1 || H5Aread(a, mem, &v) < 0)
      fail(std::string("attribute '") + name + "' is not a number");
    return v;
  }
  // Reads a 1-D or 2-D dataset into `out`; returns its dimensions (rows, cols; cols = 1 for 1-D).
  template <typename T>
  std::pair<hsize_t, hsize_t> read(const char* name, hid_t mem, std::vector<T>& out) const {
    if (H5Lexists(file, name, H5P_DEFAULT) <= 0)
      fail(std::string("missing dataset '") + name + "'");
    Id d(H5Dopen2(file, name, H5P_DEFAULT), H5Dclose);
    if (!d.ok()) fail(std::string("cannot open dataset '") + name + "': " + hdf5_error());
    Id sp(H5Dget_space(d), H5Sclose);
    const int rank = H5Sget_simple_extent_ndims(sp);
    if (rank < 1 || rank > 2)
      fail(std::string("dataset '") + name + "' has rank " + std::to_string(rank));
    hsize_t dims[2] = {0, 1};
    H5Sget_simple_extent_dims(sp, dims, nullptr);
    if (dims[1] != 0 && dims[0] > (hsize_t{1} << 34) / dims[1])
      fail(std::string("dataset '") + name + "' claims " + std::to_string(dims[0]) + " x " +
           std::to_string(dims[1]) + " entries (corrupt?)");
    out.resize(static_cast<std::size_t>(dims[0] * dims[1]));
    if (!out.empty() && H5Dread(d, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0)
      fail(std::string("dataset '") + name +
           "' cannot be read (truncated or corrupt: " + hdf5_error() + ")");
    return {dims[0], dims[1]};
  }
  Vec read_vec(const char* name, std::size_t expected) const {
    std::vector<double> v;
    read(name, H5T_NATIVE_DOUBLE, v);
    if (v.size() != expected)
      fail(std::string("dataset '") + name + "' has " + std::to_string(v.size()) +
           " entries, expected " + std::to_string(expected));
    return Eigen::Map<Vec>(v.data(), static_cast<Eigen::Index>(v.size()));
  }
};

// The seal is checked before HDF5 reads a byte (seal.hpp); `sealed` = false only for
// read_dataset_unsealed.
Id open_file(const std::string& path, bool sealed, const std::string& expected_task = {}) {
  quiet_hdf5();
  if (::access(path.c_str(), R_OK) != 0)
    throw InvalidInput("dataset " + path + ": cannot read the file (" + std::strerror(errno) + ")");
  if (sealed) {
    const Seal seal = check_seal(path, "dataset " + path, "dataset", kDatasetSchemaVersion);
    if (!expected_task.empty() && seal.task != expected_task)
      throw InvalidInput("dataset " + path + ": dataset of task '" + seal.task +
                         "', expected task '" + expected_task + "'");
  }
  if (H5Fis_hdf5(path.c_str()) <= 0)
    throw InvalidInput("dataset " + path + ": not an HDF5 file (corrupt or truncated?)");
  Id f(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!f.ok())
    throw InvalidInput("dataset " + path + ": cannot open as HDF5 (" + hdf5_error() +
                       "; corrupt or truncated?)");
  return f;
}

DatasetInfo read_info(const Reader& r) {
  if (!r.has_attr("schema") || r.str_attr("schema") != "diffusolve-dataset")
    r.fail("not a diffusolve dataset (attribute schema != 'diffusolve-dataset')");
  const int version = r.num_attr<int>("schema_version", H5T_NATIVE_INT);
  if (version != kDatasetSchemaVersion)
    r.fail("schema version " + std::to_string(version) + ", this diffusolve reads version " +
           std::to_string(kDatasetSchemaVersion));
  DatasetInfo i;
  i.task = r.str_attr("task");
  i.num_variables = r.num_attr<int>("num_variables", H5T_NATIVE_INT);
  i.num_conditions = r.num_attr<int>("num_conditions", H5T_NATIVE_INT);
  if (i.num_variables < 1 || i.num_conditions < 0)
    r.fail("bad dimensions n = " + std::to_string(i.num_variables) +
           ", k = " + std::to_string(i.num_conditions));
  i.kind = r.str_attr("kind");
  i.seed = r.num_attr<std::uint64_t>("seed", H5T_NATIVE_UINT64);
  i.guesses_per_condition = r.num_attr<int>("guesses_per_condition", H5T_NATIVE_INT);
  i.solver = r.str_attr("solver");
  i.generator = r.str_attr("generator");
  i.solver_options = r.str_attr("solver_options");
  i.task_options = r.str_attr("task_options");
  i.generator_options = r.str_attr("generator_options");
  i.collection_key = r.str_attr("collection_key");
  i.git_revision = r.str_attr("git_revision");
  i.created_utc = r.str_attr("created_utc");
  i.command = r.str_attr("command");
  i.machine = r.str_attr("machine");
  i.filter = r.str_attr("filter");
  i.source_sha256 = r.str_attr("source_sha256");
  i.shard_index = r.num_attr<int>("shard_index", H5T_NATIVE_INT);
  i.shard_count = r.num_attr<int>("shard_count", H5T_NATIVE_INT);
  i.time_limit_s = r.num_attr<double>("time_limit_s", H5T_NATIVE_DOUBLE);
  i.feas_tol = r.num_attr<double>("feas_tol", H5T_NATIVE_DOUBLE);
  const auto n = static_cast<std::size_t>(i.num_variables);
  const auto k = static_cast<std::size_t>(i.num_conditions);
  i.lower = r.read_vec("bounds/lower", n);
  i.upper = r.read_vec("bounds/upper", n);
  i.condition_lower = r.read_vec("bounds/condition_lower", k);
  i.condition_upper = r.read_vec("bounds/condition_upper", k);
  return i;
}

// ---- writing ----

struct Writer {
  std::string path;
  hid_t file;
  WriteOptions opt;
  [[noreturn]] void fail(const std::string& what) const {
    throw InvalidInput("cannot write dataset " + path + ": " + what + " (" + hdf5_error() + ")");
  }
  void str_attr(const char* name, const std::string& value) const {
    Id t(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(t, std::max<std::size_t>(1, value.size()));
    H5Tset_strpad(t, H5T_STR_NULLTERM);
    Id sp(H5Screate(H5S_SCALAR), H5Sclose);
    Id a(H5Acreate2(file, name, t, sp, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    std::string buf = value;
    buf.resize(std::max<std::size_t>(1, value.size()), '\0');
    if (!a.ok() || H5Awrite(a, t, buf.data()) < 0) fail(std::string("attribute ") + name);
  }
  template <typename T>
  void num_attr(const char* name, hid_t file_type, hid_t mem, T v) const {
    Id sp(H5Screate(H5S_SCALAR), H5Sclose);
    Id a(H5Acreate2(file, name, file_type, sp, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    if (!a.ok() || H5Awrite(a, mem, &v) < 0) fail(std::string("attribute ") + name);
  }
  void group(const char* name) const {
    Id g(H5Gcreate2(file, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    if (!g.ok()) fail(std::string("group ") + name);
  }
  template <typename T>
  void write(const char* name, hid_t file_type, hid_t mem, const std::vector<T>& data, hsize_t rows,
             hsize_t cols) const {
    const int rank = cols == 0 ? 1 : 2;
    const hsize_t dims[2] = {rows, cols};
    Id sp(H5Screate_simple(rank, dims, nullptr), H5Sclose);
    Id plist(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    if (opt.compression > 0 && rows > 0) {
      const hsize_t chunk_rows = std::min<hsize_t>(
          rows, std::max<hsize_t>(1, (1u << 18) / (sizeof(T) * std::max<hsize_t>(cols, 1))));
      const hsize_t chunk[2] = {chunk_rows, cols};
      H5Pset_chunk(plist, rank, chunk);
      H5Pset_shuffle(plist);
      H5Pset_deflate(plist, static_cast<unsigned>(std::clamp(opt.compression, 0, 9)));
    }
    Id d(H5Dcreate2(file, name, file_type, sp, H5P_DEFAULT, plist, H5P_DEFAULT), H5Dclose);
    if (!d.ok()) fail(std::string("dataset ") + name);
    if (!data.empty() && H5Dwrite(d, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0)
      fail(std::string("dataset ") + name);
  }
  void vec(const char* name, const Vec& v) const {
    write(name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
          std::vector<double>(v.data(), v.data() + v.size()), static_cast<hsize_t>(v.size()), 0);
  }
};

}  // namespace

std::size_t Dataset::verified_count() const {
  return static_cast<std::size_t>(
      std::count_if(attempts.begin(), attempts.end(), [](const Attempt& a) { return a.verified; }));
}

void check_dataset_dims(const DatasetInfo& d, const std::string& task, int n, int k,
                        const std::string& what) {
  if (!task.empty() && d.task != task)
    throw InvalidInput(what + ": dataset of task '" + d.task + "', expected task '" + task + "'");
  if (d.num_variables != n || d.num_conditions != k)
    throw InvalidInput(what + ": dataset dimensions n = " + std::to_string(d.num_variables) +
                       ", k = " + std::to_string(d.num_conditions) + ", task '" + d.task +
                       "' expects n = " + std::to_string(n) + ", k = " + std::to_string(k));
}

DatasetInfo read_dataset_info(const std::string& path) {
  try {
    Id f = open_file(path, true);
    return read_info(Reader{path, f});
  } catch (const InvalidInput&) {
    throw;
  } catch (const std::exception& e) {
    throw InvalidInput("dataset " + path + ": cannot be read (" + e.what() + "; corrupt?)");
  }
}

Dataset read_dataset_unchecked(const std::string& path, const std::string& expected_task,
                               bool sealed);

Dataset read_dataset_unsealed(const std::string& path) {
  try {
    return read_dataset_unchecked(path, {}, false);
  } catch (const InvalidInput&) {
    throw;
  } catch (const std::exception& e) {
    throw InvalidInput("dataset " + path + ": cannot be read (" + e.what() + "; corrupt?)");
  }
}

Dataset read_dataset(const std::string& path, const std::string& expected_task) {
  // Whatever a corrupt file makes go wrong (absurd sizes included) is bad input naming the file.
  try {
    return read_dataset_unchecked(path, expected_task, true);
  } catch (const InvalidInput&) {
    throw;
  } catch (const std::exception& e) {
    throw InvalidInput("dataset " + path + ": cannot be read (" + e.what() + "; corrupt?)");
  }
}

Dataset read_dataset_unchecked(const std::string& path, const std::string& expected_task,
                               bool sealed) {
  Id f = open_file(path, sealed, expected_task);
  Reader r{path, f};
  Dataset d;
  d.info = read_info(r);
  if (!expected_task.empty() && d.info.task != expected_task)
    r.fail("dataset of task '" + d.info.task + "', expected task '" + expected_task + "'");
  const auto n = static_cast<std::size_t>(d.info.num_variables);
  const auto k = static_cast<std::size_t>(d.info.num_conditions);

  std::vector<double> conds;
  const auto [nc, ck] = r.read("conditions", H5T_NATIVE_DOUBLE, conds);
  if (nc > 0 && ck != std::max<std::size_t>(k, 1))
    r.fail("conditions has " + std::to_string(ck) + " columns, expected k = " + std::to_string(k));
  for (hsize_t c = 0; c < nc; ++c)
    d.conditions.push_back(Eigen::Map<Vec>(conds.data() + c * k, static_cast<Eigen::Index>(k)));

  std::vector<std::uint64_t> job, seed;
  std::vector<std::int32_t> cond, guess, iters;
  std::vector<double> x, obj, viol, time;
  std::vector<std::int8_t> status;
  std::vector<std::uint8_t> verified;
  const auto [rows, nx] = r.read("attempts/x", H5T_NATIVE_DOUBLE, x);
  const std::size_t na = rows;  // a plain variable: lambdas below capture it
  if (na > 0 && nx != n)
    r.fail("attempts/x has " + std::to_string(nx) + " columns, expected n = " + std::to_string(n));
  const auto expect = [&](const char* name, std::size_t size) {
    if (size != na)
      r.fail(std::string("dataset '") + name + "' has " + std::to_string(size) +
             " rows, attempts/x has " + std::to_string(na));
  };
  r.read("attempts/job", H5T_NATIVE_UINT64, job), expect("attempts/job", job.size());
  r.read("attempts/condition", H5T_NATIVE_INT32, cond), expect("attempts/condition", cond.size());
  r.read("attempts/guess", H5T_NATIVE_INT32, guess), expect("attempts/guess", guess.size());
  r.read("attempts/guess_seed", H5T_NATIVE_UINT64, seed),
      expect("attempts/guess_seed", seed.size());
  r.read("attempts/objective", H5T_NATIVE_DOUBLE, obj), expect("attempts/objective", obj.size());
  r.read("attempts/max_violation", H5T_NATIVE_DOUBLE, viol),
      expect("attempts/max_violation", viol.size());
  r.read("attempts/status", H5T_NATIVE_INT8, status), expect("attempts/status", status.size());
  r.read("attempts/iterations", H5T_NATIVE_INT32, iters),
      expect("attempts/iterations", iters.size());
  r.read("attempts/time_s", H5T_NATIVE_DOUBLE, time), expect("attempts/time_s", time.size());
  r.read("attempts/verified", H5T_NATIVE_UINT8, verified),
      expect("attempts/verified", verified.size());
  std::vector<std::int8_t> proposer;  // optional (files before mixtures have none: all 0)
  if (H5Lexists(r.file, "attempts/proposer", H5P_DEFAULT) > 0)
    r.read("attempts/proposer", H5T_NATIVE_INT8, proposer),
        expect("attempts/proposer", proposer.size());
  d.attempts.resize(na);
  for (std::size_t i = 0; i < na; ++i) {
    Attempt& a = d.attempts[i];
    a.job = job[i];
    a.condition = cond[i];
    if (a.condition < 0 || static_cast<std::size_t>(a.condition) >= d.conditions.size())
      r.fail("attempt " + std::to_string(i) + " refers to condition " +
             std::to_string(a.condition) + ", the file has " + std::to_string(d.conditions.size()));
    a.guess = guess[i];
    a.guess_seed = seed[i];
    a.objective = obj[i];
    a.max_violation = viol[i];
    a.status = status[i];
    if (a.status < 0 || a.status > static_cast<int>(SolveStatus::kTimedOut))
      r.fail("attempt " + std::to_string(i) + " has unknown status code " +
             std::to_string(a.status));
    a.iterations = iters[i];
    a.time_s = time[i];
    a.verified = verified[i] != 0;
    a.proposer = proposer.empty() ? std::int8_t{0} : proposer[i];
    if (a.proposer < 0)
      r.fail("attempt " + std::to_string(i) + " has proposer " + std::to_string(a.proposer));
    a.x = Eigen::Map<Vec>(x.data() + i * n, static_cast<Eigen::Index>(n));
  }
  return d;
}

namespace {

// The parts of a dataset file, in the order write_dataset writes them: attributes and bounds,
// conditions, attempts (one HDF5 dataset per field).
void write_info(const Writer& w, const DatasetInfo& i) {
  w.str_attr("schema", "diffusolve-dataset");
  w.num_attr("schema_version", H5T_STD_I32LE, H5T_NATIVE_INT, kDatasetSchemaVersion);
  w.str_attr("task", i.task);
  w.num_attr("num_variables", H5T_STD_I32LE, H5T_NATIVE_INT, i.num_variables);
  w.num_attr("num_conditions", H5T_STD_I32LE, H5T_NATIVE_INT, i.num_conditions);
  w.str_attr("kind", i.kind);
  w.num_attr("seed", H5T_STD_U64LE, H5T_NATIVE_UINT64, i.seed);
  w.num_attr("guesses_per_condition", H5T_STD_I32LE, H5T_NATIVE_INT, i.guesses_per_condition);
  w.str_attr("solver", i.solver);
  w.str_attr("generator", i.generator);
  w.str_attr("solver_options", i.solver_options);
  w.str_attr("task_options", i.task_options);
  w.str_attr("generator_options", i.generator_options);
  w.str_attr("collection_key", i.collection_key);
  w.str_attr("git_revision", i.git_revision);
  w.str_attr("created_utc", i.created_utc);
  w.str_attr("command", i.command);
  w.str_attr("machine", i.machine);
  w.str_attr("filter", i.filter);
  w.str_attr("source_sha256", i.source_sha256);
  w.num_attr("shard_index", H5T_STD_I32LE, H5T_NATIVE_INT, i.shard_index);
  w.num_attr("shard_count", H5T_STD_I32LE, H5T_NATIVE_INT, i.shard_count);
  w.num_attr("time_limit_s", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, i.time_limit_s);
  w.num_attr("feas_tol", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, i.feas_tol);
  w.group("bounds");
  w.vec("bounds/lower", i.lower);
  w.vec("bounds/upper", i.upper);
  w.vec("bounds/condition_lower", i.condition_lower);
  w.vec("bounds/condition_upper", i.condition_upper);
}

void write_conditions(const Writer& w, const Dataset& d, std::size_t k) {
  const std::string& path = w.path;
  std::vector<double> conds;
  conds.reserve(d.conditions.size() * k);
  for (const Vec& y : d.conditions) {
    if (static_cast<std::size_t>(y.size()) != k)
      throw InvalidInput("cannot write dataset " + path + ": a condition does not have k entries");
    conds.insert(conds.end(), y.data(), y.data() + y.size());
  }
  w.write("conditions", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, conds, d.conditions.size(),
          std::max<std::size_t>(k, 1));
}

void write_attempts(const Writer& w, const Dataset& d, std::size_t n) {
  const std::string& path = w.path;
  const WriteOptions& options = w.opt;
  const std::size_t na = d.attempts.size();
  std::vector<std::uint64_t> job(na), seed(na);
  std::vector<std::int32_t> cond(na), guess(na), iters(na);
  std::vector<double> x(na * n), obj(na), viol(na), time(na);
  std::vector<std::int8_t> status(na), proposer(na);
  std::vector<std::uint8_t> verified(na);
  for (std::size_t a = 0; a < na; ++a) {
    const Attempt& t = d.attempts[a];
    if (static_cast<std::size_t>(t.x.size()) != n)
      throw InvalidInput("cannot write dataset " + path + ": attempt " + std::to_string(a) +
                         " has x of size " + std::to_string(t.x.size()) + ", expected " +
                         std::to_string(n));
    job[a] = t.job, seed[a] = t.guess_seed, cond[a] = t.condition, guess[a] = t.guess;
    iters[a] = t.iterations, obj[a] = t.objective, viol[a] = t.max_violation;
    time[a] = t.time_s, status[a] = t.status, verified[a] = t.verified ? 1 : 0;
    proposer[a] = t.proposer;
    std::copy(t.x.data(), t.x.data() + n, x.begin() + static_cast<std::ptrdiff_t>(a * n));
  }
  w.group("attempts");
  w.write("attempts/x", options.float32 ? H5T_IEEE_F32LE : H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, x, na,
          n);
  w.write("attempts/job", H5T_STD_U64LE, H5T_NATIVE_UINT64, job, na, 0);
  w.write("attempts/condition", H5T_STD_I32LE, H5T_NATIVE_INT32, cond, na, 0);
  w.write("attempts/guess", H5T_STD_I32LE, H5T_NATIVE_INT32, guess, na, 0);
  w.write("attempts/guess_seed", H5T_STD_U64LE, H5T_NATIVE_UINT64, seed, na, 0);
  w.write("attempts/objective", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, obj, na, 0);
  w.write("attempts/max_violation", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, viol, na, 0);
  w.write("attempts/status", H5T_STD_I8LE, H5T_NATIVE_INT8, status, na, 0);
  w.write("attempts/iterations", H5T_STD_I32LE, H5T_NATIVE_INT32, iters, na, 0);
  w.write("attempts/time_s", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, time, na, 0);
  w.write("attempts/verified", H5T_STD_U8LE, H5T_NATIVE_UINT8, verified, na, 0);
  w.write("attempts/proposer", H5T_STD_I8LE, H5T_NATIVE_INT8, proposer, na, 0);
}

}  // namespace

void write_dataset(const std::string& path, const Dataset& d, const WriteOptions& options) {
  quiet_hdf5();
  const DatasetInfo& i = d.info;
  const auto n = static_cast<std::size_t>(i.num_variables);
  const auto k = static_cast<std::size_t>(i.num_conditions);
  if (static_cast<std::size_t>(i.lower.size()) != n ||
      static_cast<std::size_t>(i.upper.size()) != n)
    throw InvalidInput("cannot write dataset " + path + ": bounds do not have n entries");
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  {
    Id fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose);
    if (!fcpl.ok() || H5Pset_userblock(fcpl, kSealBytes) < 0)
      throw InvalidInput("cannot write dataset " + path + ": HDF5 user block (" + hdf5_error() +
                         ")");
    Id f(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, fcpl, H5P_DEFAULT), H5Fclose);
    if (!f.ok())
      throw InvalidInput("cannot write dataset " + path + ": cannot create " + tmp + " (" +
                         hdf5_error() + ")");
    Writer w{path, f, options};
    write_info(w, i);
    write_conditions(w, d, k);
    write_attempts(w, d, n);
    // Status names, so that readers need not know the enum.
    std::string names;
    for (int s = 0; s <= static_cast<int>(SolveStatus::kTimedOut); ++s) {
      if (s > 0) names += ',';
      names += to_string(static_cast<SolveStatus>(s));
    }
    w.str_attr("status_names", names);
    if (H5Fflush(f, H5F_SCOPE_GLOBAL) < 0) w.fail("flush");
  }
  try {
    write_seal(tmp, Seal{"dataset", kDatasetSchemaVersion, i.task, "", 0, ""});
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
  replace_file(tmp, path);  // fsync + atomic rename
}

}  // namespace ds
