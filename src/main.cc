// thermocal — thermal calibration of inertial sensors. The command line: parse, dispatch to the
// pipeline step, map failures to exit codes (0 ok, 1 validation failed, 2 error). A write error on
// standard output (a closed pipe, a full disk) is an error too: SIGPIPE is ignored so that it
// comes back as EPIPE, and the final flush of stdout is checked.
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <exception>

#include <fmt/core.h>

#include "commands.h"
#include "thermocal_version.h"

namespace {

/// Flushes stdout; false (with the message on stderr) when that fails.
bool FlushStandardOutput() {
  errno = 0;
  if (std::fflush(stdout) == 0 && !std::ferror(stdout)) return true;
  const int e = errno;
  fmt::print(stderr, "thermocal: error: standard output: cannot write: {}\n",
             e != 0 ? std::strerror(e) : "write error");
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace thermocal::cli;
  std::signal(SIGPIPE, SIG_IGN);
  CLI::App app{"thermocal " THERMOCAL_VERSION
               " — thermal calibration of gyroscopes and accelerometers from chamber logs"};
  app.set_version_flag("--version", std::string(THERMOCAL_VERSION));
  app.require_subcommand(1);
  GlobalOptions global;
  app.add_flag("-v,--verbose", global.verbose, "More diagnostics on stderr");
  app.add_flag("-q,--quiet", global.quiet, "No progress messages");

  CommandTable table;
  // Each pipeline step adds one line here (declared in commands.h).
  RegisterCheck(app, global, table);
  RegisterSegment(app, global, table);
  RegisterSimulate(app, global, table);
  RegisterFit(app, global, table);
  RegisterCompensate(app, global, table);
  RegisterLut(app, global, table);
  RegisterExport(app, global, table);
  RegisterValidate(app, global, table);
  RegisterLag(app, global, table);
  RegisterBatch(app, global, table);
  RegisterFleet(app, global, table);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? kExitOk : kExitError;
  }
  int rc = kExitError;
  try {
    for (auto& [sub, run] : table)
      if (sub->parsed()) {
        rc = run();
        break;
      }
  } catch (const std::exception& e) {
    std::fflush(stdout);
    std::clearerr(stdout);
    fmt::print(stderr, "thermocal: error: {}\n", e.what());
    return kExitError;
  }
  if (!FlushStandardOutput()) return kExitError;
  return rc;
}
