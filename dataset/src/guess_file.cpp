#include "diffusolve/guess_file.hpp"

#include <algorithm>
#include <cmath>

#include "diffusolve/metrics.hpp"
#include "hdf5_util.hpp"

namespace ds {
namespace {

using hdf5::hdf5_error;
using hdf5::Id;

/// A 1-D or 2-D numeric dataset as doubles (HDF5 converts float32); rows x cols.
Mat read_matrix(hid_t file, const std::string& path, const char* name) {
  const std::string who = "guess file " + path + ": dataset '" + name + "'";
  if (H5Lexists(file, name, H5P_DEFAULT) <= 0) throw InvalidInput(who + " is missing");
  Id d(H5Dopen2(file, name, H5P_DEFAULT), H5Dclose);
  if (!d.ok()) throw InvalidInput(who + " cannot be opened: " + hdf5_error());
  Id t(H5Dget_type(d), H5Tclose);
  const H5T_class_t cls = H5Tget_class(t);
  if (cls != H5T_FLOAT && cls != H5T_INTEGER)
    throw InvalidInput(who + " is not numeric (expected float64 or float32)");
  Id sp(H5Dget_space(d), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(sp);
  if (rank < 1 || rank > 2)
    throw InvalidInput(who + " has rank " + std::to_string(rank) + ", expected a matrix");
  hsize_t dims[2] = {0, 1};
  H5Sget_simple_extent_dims(sp, dims, nullptr);
  if (dims[1] != 0 && dims[0] > (hsize_t{1} << 31) / dims[1])
    throw InvalidInput(who + " is too large");
  // HDF5 is row-major: read into a row-major buffer, then copy.
  std::vector<double> buf(static_cast<std::size_t>(dims[0] * dims[1]));
  if (!buf.empty() && H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) < 0)
    throw InvalidInput(who + " cannot be read: " + hdf5_error());
  Mat m(static_cast<Eigen::Index>(dims[0]), static_cast<Eigen::Index>(dims[1]));
  for (hsize_t r = 0; r < dims[0]; ++r)
    for (hsize_t c = 0; c < dims[1]; ++c)
      m(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = buf[r * dims[1] + c];
  if (!m.allFinite()) throw InvalidInput(who + " holds NaN or Inf values");
  return m;
}

}  // namespace

std::vector<Eigen::Index> GuessFile::rows_for(const Vec& cond) const {
  std::vector<Eigen::Index> rows;
  for (Eigen::Index r = 0; r < x0.rows(); ++r)
    if (same_condition(y.row(r).transpose(), cond)) rows.push_back(r);
  return rows;
}

GuessFile read_guess_file(const std::string& path, int n, int k) {
  hdf5::quiet_hdf5();
  if (H5Fis_hdf5(path.c_str()) <= 0)
    throw InvalidInput("guess file " + path +
                       ": not a readable HDF5 file (expected datasets x0 and y, e.g. written "
                       "with h5py)");
  Id f(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!f.ok()) throw InvalidInput("guess file " + path + ": cannot open (" + hdf5_error() + ")");
  GuessFile g;
  g.path = path;
  g.x0 = read_matrix(f, path, "x0");
  if (g.x0.cols() != n)
    throw InvalidInput("guess file " + path + ": x0 has " + std::to_string(g.x0.cols()) +
                       " columns, the task has n = " + std::to_string(n) + " variables");
  if (k == 0) {
    g.y = Mat(g.x0.rows(), 0);
    return g;
  }
  g.y = read_matrix(f, path, "y");
  if (g.y.cols() != k)
    throw InvalidInput("guess file " + path + ": y has " + std::to_string(g.y.cols()) +
                       " columns, the task has k = " + std::to_string(k) + " condition values");
  if (g.y.rows() != g.x0.rows())
    throw InvalidInput("guess file " + path + ": y has " + std::to_string(g.y.rows()) +
                       " rows, x0 has " + std::to_string(g.x0.rows()) +
                       " (row i of y is the condition of guess i)");
  return g;
}

}  // namespace ds
