#include "chamber/atomic_file.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "chamber/input_error.h"

namespace thermocal::chamber {

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)) {
  tmp_path_ = path_ + ".tmp." + std::to_string(::getpid());
  out_.open(tmp_path_, std::ios::binary | std::ios::trunc);
  if (!out_)
    throw InputError(path_, std::string("cannot open for writing: ") + std::strerror(errno));
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    out_.close();
    std::error_code ec;
    std::filesystem::remove(tmp_path_, ec);
  }
}

void AtomicFile::Commit() {
  out_.flush();
  if (!out_) throw InputError(path_, "write failed (disk full?)");
  out_.close();
  if (std::rename(tmp_path_.c_str(), path_.c_str()) != 0)
    throw InputError(path_, std::string("cannot rename temporary file: ") + std::strerror(errno));
  committed_ = true;
}

void WriteFileAtomically(const std::string& path, const std::string& content) {
  AtomicFile f(path);
  f.stream() << content;
  f.Commit();
}

}  // namespace thermocal::chamber
