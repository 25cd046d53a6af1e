#pragma once
/// \file commands.h
/// \brief Registration of the thermocal subcommands.
///
/// Each pipeline step lives in src/cmd_<name>.cc and exposes one Register function that adds a
/// CLI11 subcommand (with --help) and appends its runner to the table. A runner returns the exit
/// code: 0 ok, 1 validation failed, 2 error. Runners throw chamber::InputError (or another
/// std::exception) for bad input; main() turns that into one message and exit code 2.

#include <CLI/CLI.hpp>

#include <functional>
#include <utility>
#include <vector>

namespace thermocal::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitValidationFailed = 1;
inline constexpr int kExitError = 2;

/// Options every subcommand shares.
struct GlobalOptions {
  bool verbose = false;  ///< extra diagnostics on stderr
  bool quiet = false;    ///< no progress messages
};

using Runner = std::function<int()>;
using CommandTable = std::vector<std::pair<CLI::App*, Runner>>;

// One declaration per pipeline step (src/cmd_<name>.cc):
void RegisterCheck(CLI::App& app, const GlobalOptions& global, CommandTable& table);
void RegisterSegment(CLI::App& app, const GlobalOptions& global, CommandTable& table);
void RegisterSimulate(CLI::App& app, const GlobalOptions& global, CommandTable& table);
void RegisterFit(CLI::App& app, const GlobalOptions& global, CommandTable& table);
void RegisterCompensate(CLI::App& app, const GlobalOptions& global, CommandTable& table);
void RegisterLut(CLI::App& app, const GlobalOptions& global, CommandTable& table);
void RegisterExport(CLI::App& app, const GlobalOptions& global, CommandTable& table);
void RegisterValidate(CLI::App& app, const GlobalOptions& global, CommandTable& table);
void RegisterLag(CLI::App& app, const GlobalOptions& global, CommandTable& table);
void RegisterBatch(CLI::App& app, const GlobalOptions& global, CommandTable& table);
void RegisterFleet(CLI::App& app, const GlobalOptions& global, CommandTable& table);

}  // namespace thermocal::cli
