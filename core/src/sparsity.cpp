#include "diffusolve/sparsity.hpp"

#include <algorithm>
#include <string>

#include "diffusolve/types.hpp"

namespace ds {

ColumnColouring colour_columns(int cols, const SparsityPattern& pattern) {
  ColumnColouring out;
  out.colour.assign(static_cast<std::size_t>(std::max(cols, 0)), -1);
  if (pattern.empty()) return out;
  int rows = 0;
  for (const auto& [r, c] : pattern) {
    if (r < 0 || c < 0 || c >= cols)
      throw InvalidInput("colour_columns: entry (" + std::to_string(r) + ", " + std::to_string(c) +
                         ") outside the " + std::to_string(cols) + " columns");
    rows = std::max(rows, r + 1);
  }
  // Row lists (CSR) and column lists (CSC) of the pattern.
  std::vector<int> rptr(rows + 1, 0), cptr(cols + 1, 0);
  for (const auto& [r, c] : pattern) {
    ++rptr[r + 1];
    ++cptr[c + 1];
  }
  for (int r = 0; r < rows; ++r) rptr[r + 1] += rptr[r];
  for (int c = 0; c < cols; ++c) cptr[c + 1] += cptr[c];
  std::vector<int> rcol(pattern.size()), crow(pattern.size());
  {
    std::vector<int> rfill(rptr.begin(), rptr.end() - 1), cfill(cptr.begin(), cptr.end() - 1);
    for (const auto& [r, c] : pattern) {
      rcol[rfill[r]++] = c;
      crow[cfill[c]++] = r;
    }
  }
  // forbidden[k] == c: colour k is used by a neighbour of column c.
  std::vector<int> forbidden;
  for (int c = 0; c < cols; ++c) {
    if (cptr[c] == cptr[c + 1]) continue;
    for (int k = cptr[c]; k < cptr[c + 1]; ++k) {
      const int r = crow[k];
      for (int q = rptr[r]; q < rptr[r + 1]; ++q) {
        const int other = out.colour[rcol[q]];
        if (other >= 0) forbidden[other] = c;
      }
    }
    int pick = 0;
    while (pick < static_cast<int>(forbidden.size()) && forbidden[pick] == c) ++pick;
    if (pick == static_cast<int>(forbidden.size())) forbidden.push_back(-1);
    out.colour[c] = pick;
    out.count = std::max(out.count, pick + 1);
  }
  return out;
}

bool is_valid_colouring(const SparsityPattern& pattern, const std::vector<int>& colour) {
  SparsityPattern sorted = pattern;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t i = 0; i < sorted.size();) {
    std::size_t j = i;
    std::vector<int> seen;
    while (j < sorted.size() && sorted[j].first == sorted[i].first) {
      const int c = sorted[j].second;
      if (c < 0 || c >= static_cast<int>(colour.size()) || colour[c] < 0) return false;
      seen.push_back(colour[c]);
      ++j;
    }
    std::sort(seen.begin(), seen.end());
    if (std::adjacent_find(seen.begin(), seen.end()) != seen.end()) {
      // Two columns of one colour in this row (a duplicate entry counts only if distinct
      // columns share the colour).
      std::vector<std::pair<int, int>> cc;
      for (std::size_t k = i; k < j; ++k)
        cc.emplace_back(colour[sorted[k].second], sorted[k].second);
      std::sort(cc.begin(), cc.end());
      for (std::size_t k = 1; k < cc.size(); ++k)
        if (cc[k].first == cc[k - 1].first && cc[k].second != cc[k - 1].second) return false;
    }
    i = j;
  }
  return true;
}

SparsityPattern symmetric_from_lower(const SparsityPattern& lower) {
  SparsityPattern full;
  full.reserve(2 * lower.size());
  for (const auto& [r, c] : lower) {
    full.emplace_back(r, c);
    if (r != c) full.emplace_back(c, r);
  }
  std::sort(full.begin(), full.end());
  full.erase(std::unique(full.begin(), full.end()), full.end());
  return full;
}

std::vector<int> csr_row_pointers(int rows, const SparsityPattern& pattern) {
  std::vector<int> ptr(static_cast<std::size_t>(rows) + 1, 0);
  for (const auto& e : pattern)
    if (e.first >= 0 && e.first < rows) ++ptr[e.first + 1];
  for (int r = 0; r < rows; ++r) ptr[r + 1] += ptr[r];
  return ptr;
}

void check_pattern(const SparsityPattern& pattern, int rows, int cols, bool lower_triangle,
                   const char* what) {
  for (std::size_t k = 0; k < pattern.size(); ++k) {
    const auto [r, c] = pattern[k];
    const std::string at = std::string(what) + " entry " + std::to_string(k) + " (" +
                           std::to_string(r) + ", " + std::to_string(c) + ")";
    if (r < 0 || r >= rows || c < 0 || c >= cols)
      throw InvalidInput(at + " is outside the " + std::to_string(rows) + " x " +
                         std::to_string(cols) + " matrix");
    if (lower_triangle && c > r) throw InvalidInput(at + " is not in the lower triangle");
    if (k > 0 && !(pattern[k - 1] < pattern[k]))
      throw InvalidInput(at + " is not after entry " + std::to_string(k - 1) +
                         ": expected unique entries in row-major order");
  }
}

}  // namespace ds
