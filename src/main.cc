// thermocal — thermal calibration of inertial sensors. The command line: parse, dispatch to the
// pipeline step, map failures to exit codes (0 ok, 1 validation failed, 2 error). A write error on
// standard output (a closed pipe, a full disk) is an error too: SIGPIPE is ignored so that it
// comes back as EPIPE, and the final flush of stdout is checked.
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <exception>
#if defined(__GLIBC__)  // set by the C library's headers above
#include <malloc.h>
#endif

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

namespace {

// glibc's malloc hands a freed block back to the kernel when it was mmapped (above a threshold
// that starts at 128 KiB) or when the top of a heap has more than 128 KiB free; the next block
// then comes as fresh pages, one page fault each (and zeroed by the kernel). The streamed commands
// free and allocate chunk-sized blocks all along (the parse's chunks, the replay's pieces, the
// analyses' samples), on several threads: on the 24 h 100 Hz log that was 60-110 thousand faults
// and a quarter of the CPU time in the kernel. With blocks under 32 MiB kept in the heaps and the
// heaps trimmed only above 256 MiB free, validate of it took 0.4 s less and fit 0.3 s; the peak
// RSS of the whole reads stayed within 1 %, a streamed one's rose by at most 40 MB
// (docs/performance.md "Allocator").
void TuneAllocator() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
#endif
}

}  // namespace

int main(int argc, char** argv) {
  using namespace thermocal::cli;
  TuneAllocator();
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
