#pragma once
/// \file output_guard.h
/// \brief Refusing, before anything is read, an output that would destroy one of the inputs.
///
/// Every command calls RefuseOutputsOverInputs with what it reads and what it writes, first:
///   RefuseOutputsOverInputs({{"log", log_path}, {"model", model_path}},
///                           {{"--out", out_path}});
/// Files are compared by identity (device and inode, after following symbolic links), so a
/// symbolic link or a hard link to an input is that input. Refused, with one InputError naming
/// the output and the input:
///  - an output file that is an input;
///  - "-" (standard output) when standard output is a regular file that is an input (e.g. the
///    shell's `>> log.csv`);
///  - two outputs that are the same file (or the same new path);
///  - an output directory (validate --report, replaced as a whole) that is an input, or that holds
///    an input: by path (the input lies below the directory) or by identity (a file in the
///    directory tree is a hard link to an input);
///  - one stream (a pipe or FIFO: standard input as `-` or /dev/stdin) named as two inputs: it
///    can be read once, so the second would read nothing (InputError naming the second).
/// Character devices are never data to protect (/dev/null as input and output is fine). Paths
/// that do not exist are not inputs (reading them fails later with its own message).

#include <string>
#include <vector>

namespace thermocal::chamber {

/// A path with the role it plays, for the message ("log", "model", "--out", "--report").
struct RolePath {
  std::string role;
  std::string path;
};

/// Throws InputError (file = the output) when an output would overwrite or remove an input; see
/// the file comment. "-" as an output means standard output.
void RefuseOutputsOverInputs(const std::vector<RolePath>& inputs,
                             const std::vector<RolePath>& outputs,
                             const std::vector<RolePath>& output_directories = {});

}  // namespace thermocal::chamber
