// diffusolve/journal.hpp — crash-safe append-only log of solve attempts (the resume state of
// `dsrun collect`).
//
// Every completed attempt is appended as one framed record (length, CRC-32, payload) with a
// single write(2), so a process killed at any instant (SIGKILL included) leaves the journal as a
// sequence of complete records possibly followed by one torn record; opening the journal again
// recovers the complete records and cuts the torn tail. The header holds the collection key, so
// a journal is never resumed by a different collection. Periodic checkpoints fold the journal
// into the HDF5 dataset (atomic rename) and then reset the journal.
//
// Example:
//   std::vector<ds::Attempt> done;
//   ds::AttemptJournal j("out.h5.journal", key, n, &done);  // done: attempts already recorded
//   j.append(attempt);
//   j.sync();                                               // fdatasync (power-loss safety)
#pragma once

#include <string>
#include <vector>

#include "diffusolve/dataset.hpp"

namespace ds {

class AttemptJournal {
 public:
  /// Opens or creates `path`. Complete records already in it are appended to *recovered. Throws
  /// InvalidInput when the file belongs to another collection (key or n differ) or is not a
  /// journal.
  AttemptJournal(std::string path, std::string key, int n, std::vector<Attempt>* recovered);
  ~AttemptJournal();
  AttemptJournal(const AttemptJournal&) = delete;
  AttemptJournal& operator=(const AttemptJournal&) = delete;

  void append(const Attempt& a);
  void sync();
  /// Drops every record (after they were checkpointed into the dataset).
  void reset();
  /// Closes and deletes the journal (the collection is complete).
  void remove();
  const std::string& path() const { return path_; }

 private:
  void write_header();
  std::string path_, key_;
  int n_;
  int fd_ = -1;
};

/// CRC-32 (IEEE 802.3), used by the journal frames.
std::uint32_t crc32(const void* data, std::size_t size);

}  // namespace ds
