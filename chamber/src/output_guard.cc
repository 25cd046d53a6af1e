#include "chamber/output_guard.h"

#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <optional>
#include <system_error>

#include "chamber/input_error.h"

namespace thermocal::chamber {
namespace {

namespace fs = std::filesystem;

/// At most this many entries of an output directory are compared with the inputs (a report
/// directory holds two files; the walk only has to be bounded).
constexpr std::size_t kMaxDirectoryEntries = 100000;

struct Known {
  const RolePath* what;
  struct stat st;
};

std::optional<struct stat> StatOf(const std::string& path) {
  struct stat st {};
  const int rc = path == "-" ? ::fstat(STDOUT_FILENO, &st) : ::stat(path.c_str(), &st);
  if (rc != 0) return std::nullopt;
  return st;
}

bool Same(const struct stat& a, const struct stat& b) {
  return a.st_dev == b.st_dev && a.st_ino == b.st_ino;
}

/// The absolute, normalised path (symbolic links not followed).
std::string Lexical(const std::string& path) {
  std::error_code ec;
  const fs::path p = fs::absolute(path, ec);
  return ec ? path : p.lexically_normal().string();
}

/// The absolute path with the symbolic links of its existing part followed.
std::string Resolved(const std::string& path) {
  std::error_code ec;
  const fs::path p = fs::weakly_canonical(fs::absolute(path, ec), ec);
  return ec ? Lexical(path) : p.string();
}

/// " (through a link)" when the two paths name the file differently.
std::string Through(const std::string& a, const std::string& b) {
  return Lexical(a) == Lexical(b) ? "" : " (through a symbolic or hard link)";
}

std::string OutputName(const RolePath& o) {
  return o.path == "-" ? std::string("standard output") : o.path;
}

void CheckDirectory(const RolePath& dir, const std::vector<Known>& inputs) {
  const auto st = StatOf(dir.path);
  if (!st) return;  // a new directory holds nothing
  for (const Known& in : inputs)
    if (Same(*st, in.st))
      throw InputError(dir.path, fmt::format("the output directory ({}) is the input {} {}; "
                                             "refusing to replace an input (nothing written)",
                                             dir.role, in.what->role, in.what->path));
  if (!S_ISDIR(st->st_mode)) return;  // not a directory: its writer says so
  std::error_code ec;
  const fs::path root = fs::canonical(dir.path, ec);
  if (!ec) {
    const std::string prefix = root.string() + (root.string().ends_with('/') ? "" : "/");
    for (const Known& in : inputs) {
      const fs::path p = fs::canonical(in.what->path, ec);
      if (!ec && p.string().starts_with(prefix))
        throw InputError(dir.path,
                         fmt::format("the output directory ({}) contains the input {} {}, and it "
                                     "is replaced as a whole; refusing (nothing written)",
                                     dir.role, in.what->role, in.what->path));
    }
  }
  std::size_t seen = 0;
  for (fs::recursive_directory_iterator
           it(dir.path, fs::directory_options::skip_permission_denied, ec),
       end;
       !ec && it != end && seen < kMaxDirectoryEntries; it.increment(ec), ++seen) {
    const auto entry = StatOf(it->path().string());
    if (!entry || S_ISDIR(entry->st_mode)) continue;
    for (const Known& in : inputs)
      if (Same(*entry, in.st))
        throw InputError(dir.path,
                         fmt::format("the output directory ({}) holds {}, which is the input {} "
                                     "{} (a hard or symbolic link), and it is replaced as a "
                                     "whole; refusing (nothing written)",
                                     dir.role, it->path().string(), in.what->role, in.what->path));
  }
}

}  // namespace

void RefuseOutputsOverInputs(const std::vector<RolePath>& inputs,
                             const std::vector<RolePath>& outputs,
                             const std::vector<RolePath>& output_directories) {
  std::vector<Known> known;
  for (const RolePath& in : inputs) {
    if (in.path.empty()) continue;
    const auto st = StatOf(in.path);
    if (!st || S_ISCHR(st->st_mode)) continue;
    for (const Known& k : known)
      if (Same(k.st, *st) && (S_ISFIFO(st->st_mode) || S_ISSOCK(st->st_mode)))
        throw InputError(
            in.path,
            in.path == k.what->path
                ? fmt::format("named twice ({} and {}): a stream (a pipe or FIFO) can be read "
                              "only once; name it once",
                              k.what->role, in.role)
                : fmt::format("the same stream as the {} {} (a pipe or FIFO, read only once): "
                              "name it once",
                              k.what->role, k.what->path));
    known.push_back({&in, *st});
  }
  // Standard output takes the summary of every command: refused when it is an input too (unless
  // an output is written there, which is then checked itself).
  std::vector<RolePath> all = outputs;
  const auto stdout_st = StatOf("-");
  bool names_stdout = false;
  for (const RolePath& o : outputs) {
    const auto st = o.path.empty() ? std::nullopt : StatOf(o.path);
    names_stdout = names_stdout || o.path == "-" || (st && stdout_st && Same(*st, *stdout_st));
  }
  if (!names_stdout && stdout_st && S_ISREG(stdout_st->st_mode))
    all.push_back({"standard output", "-"});

  struct Out {
    const RolePath* what;
    std::optional<struct stat> st;
    std::string lexical;
  };
  std::vector<Out> seen;
  for (const RolePath& o : all) {
    if (o.path.empty()) continue;
    Out cur{&o, StatOf(o.path), o.path == "-" ? std::string("-") : Resolved(o.path)};
    if (cur.st && S_ISCHR(cur.st->st_mode)) continue;  // a device: nothing to destroy
    if (cur.st)
      for (const Known& in : known)
        if (Same(*cur.st, in.st))
          throw InputError(
              OutputName(o),
              o.path == "-"
                  ? fmt::format(
                        "{}is the input {} {} (redirected there); refusing to write "
                        "into an input (nothing read or written)",
                        o.role == "standard output" ? "" : o.role + " - writes to it, and it ",
                        in.what->role, in.what->path)
                  : fmt::format("the output ({}) is the same file as the input {} {}{}; refusing "
                                "to overwrite an input (nothing read or written)",
                                o.role, in.what->role, in.what->path,
                                Through(o.path, in.what->path)));
    for (const Out& prev : seen)
      if ((cur.st && prev.st) ? Same(*cur.st, *prev.st) : cur.lexical == prev.lexical)
        throw InputError(OutputName(o),
                         fmt::format("the outputs {} and {} are the same file; refusing (nothing "
                                     "written)",
                                     prev.what->role, o.role));
    seen.push_back(std::move(cur));
  }
  for (const RolePath& d : output_directories)
    if (!d.path.empty()) CheckDirectory(d, known);
}

}  // namespace thermocal::chamber
