// diffusolve/sparsity.hpp — sparsity patterns and column colouring for compressed derivatives.
//
// A pattern is a list of structurally non-zero (row, col) entries, sorted row-major and unique
// (the form of Task::jacobian_sparsity() and Task::hessian_sparsity()). Values in a pattern are
// a Vec of the same length, entry k holding the derivative at pattern[k] (triplet form; CSR is
// pattern's row pointers plus the column indices, see csr_row_pointers).
//
// Column colouring (Curtis, Powell and Reid 1974): columns that share no row may be perturbed
// together. A forward-mode pass seeded with one direction per colour then gives every entry of
// the Jacobian directly: entry (r, c) is derivative component colour[c] of row r. A banded or
// block pattern needs about as many colours as the widest group of coupled columns, whatever n
// is: a trapezoidal collocation of 5 variables per node needs 10 colours at n = 500 and at
// n = 50,000.
//
// Example:
//   std::vector<std::pair<int, int>> nz = {{0, 0}, {0, 1}, {1, 1}, {1, 2}};  // 2 x 3, banded
//   ds::ColumnColouring cc = ds::colour_columns(3, nz);  // cc.colour = {0, 1, 0}, cc.count = 2
//   assert(ds::is_valid_colouring(nz, cc.colour));
#pragma once

#include <utility>
#include <vector>

namespace ds {

using SparsityPattern = std::vector<std::pair<int, int>>;

/// One colour per column (-1 for a column with no entry) and the number of colours.
struct ColumnColouring {
  std::vector<int> colour;
  int count = 0;
};

/// Greedy distance-2 colouring of the columns of `pattern` (columns 0 .. cols-1): columns that
/// share a row get different colours; columns are coloured in index order with the smallest free
/// colour, which is optimal for banded patterns. O(sum over rows of row length squared) time,
/// O(nnz) memory. Entries need not be sorted. Throws ds::InvalidInput on an entry out of range.
ColumnColouring colour_columns(int cols, const SparsityPattern& pattern);

/// True when no two columns of one colour share a row of `pattern` (and every column with an
/// entry has a colour >= 0).
bool is_valid_colouring(const SparsityPattern& pattern, const std::vector<int>& colour);

/// The full symmetric pattern (both triangles) of a lower-triangle pattern, sorted row-major.
SparsityPattern symmetric_from_lower(const SparsityPattern& lower);

/// CSR row pointers of a row-major sorted pattern with `rows` rows: entries of row r are
/// pattern[ptr[r] .. ptr[r + 1]).
std::vector<int> csr_row_pointers(int rows, const SparsityPattern& pattern);

/// Throws ds::InvalidInput naming `what` unless pattern is sorted row-major, unique, inside
/// rows x cols and (lower_triangle) has row >= col everywhere.
void check_pattern(const SparsityPattern& pattern, int rows, int cols, bool lower_triangle,
                   const char* what);

}  // namespace ds
