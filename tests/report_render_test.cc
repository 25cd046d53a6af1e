// The HTML report renders in a browser: `thermocal validate` on a simulated run, then
// scripts/check-report.sh opens DIR/report.html in headless Chromium (Debian package chromium)
// and checks the rendered DOM (--dump-dom: the 10 <svg> plots with drawn paths, the verdict) and a
// screenshot (--screenshot: a non-trivial PNG). Skipped when Chromium is not installed (the
// script's exit code 77). THERMOCAL_KEEP_SCREENSHOT=path keeps the screenshot for a look.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "cli_test_util.h"
#include "validate_test_data.h"

namespace thermocal {
namespace {

namespace fs = std::filesystem;

TEST(ReportRender, OpensInHeadlessChromiumWithItsPlots) {
  const fs::path dir =
      fs::temp_directory_path() / ("thermocal-report-render-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  WriteValidateTestData(dir, 1);
  const fs::path rep = dir / "report";
  const std::string validate = std::string(THERMOCAL_BINARY) + " -q validate " +
                               (dir / "model.json").string() + " " + (dir / "run0.csv").string() +
                               " --report " + rep.string() + " > " +
                               (dir / "validate.out").string() + " 2>&1";
  ASSERT_EQ(testing::ShellExitCode(validate), 0);
  const char* keep = std::getenv("THERMOCAL_KEEP_SCREENSHOT");
  const std::string shot = keep && *keep ? std::string(keep) : (dir / "shot.png").string();
  // 2 channels x (offset/temperature, hysteresis per bin, residual/time, Allan deviation, model
  // band) = 10 plots.
  const std::string check = std::string(THERMOCAL_SOURCE_DIR) + "/scripts/check-report.sh " +
                            rep.string() + " 10 " + shot + " > " + (dir / "check.out").string() +
                            " 2>&1";
  const int rc = testing::ShellExitCode(check);
  std::string out;
  {
    std::ifstream in(dir / "check.out");
    out.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  fs::remove_all(dir);
  if (rc == 77) GTEST_SKIP() << "Chromium not installed: " << out;
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("check-report: ok"), std::string::npos) << out;
}

}  // namespace
}  // namespace thermocal
