#pragma once
/// \file atomic_file.h
/// \brief Write-to-temporary-then-rename output files: no partial output on error.
///
/// Usage:
///   AtomicFile out(path);          // creates "<path>.tmp.<pid>" beside the target
///   out.stream() << ...;
///   out.Commit();                  // flush, check, rename over <path>
/// If Commit() is never reached (exception, error), the destructor removes the temporary.

#include <fstream>
#include <string>

namespace thermocal::chamber {

class AtomicFile {
 public:
  explicit AtomicFile(std::string path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  std::ofstream& stream() { return out_; }
  const std::string& path() const { return path_; }
  /// Flushes, checks the stream state and renames onto the target. Throws InputError on failure.
  void Commit();

 private:
  std::string path_, tmp_path_;
  std::ofstream out_;
  bool committed_ = false;
};

/// Convenience: atomically writes `content` to `path`.
void WriteFileAtomically(const std::string& path, const std::string& content);

}  // namespace thermocal::chamber
