// gnuplot for report.html (gnuplot.h): the temporary directory, the script, fork/exec of
// gnuplot with its messages captured, the SVGs made inline-ready; quoting for gnuplot and HTML.
#include "gnuplot.h"

#include <fmt/core.h>
#include <fmt/format.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "chamber/output_file.h"
#include "chamber/text_encoding.h"

namespace thermocal::cli {
namespace fs = std::filesystem;

std::string HtmlEscape(std::string_view raw) {
  const std::string s = chamber::ValidUtf8(raw);
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        if ((static_cast<unsigned char>(c) < 0x20 && c != '\t' && c != '\n') || c == 0x7F)
          out += chamber::ValidUtf8Line(std::string_view(&c, 1));
        else
          out += c;
    }
  }
  return out;
}

std::string GpQuote(std::string_view s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'')
      out += "''";
    else
      out += c;
  }
  return out + "'";
}

std::string GpText(std::string_view s) { return GpQuote(chamber::ValidUtf8Line(s)); }

// ---------------------------------------------------------------------------------------------
// PlotBatch

/// A temporary directory removed on destruction.
class PlotBatch::TempDir {
 public:
  TempDir() {
    std::string tmpl = (fs::temp_directory_path() / "thermocal-plot-XXXXXX").string();
    std::vector<char> buf(tmpl.begin(), tmpl.end());
    buf.push_back('\0');
    if (!::mkdtemp(buf.data()))
      throw std::runtime_error(std::string("cannot create a temporary directory: ") +
                               std::strerror(errno));
    path_ = buf.data();
    removal_ = std::make_unique<chamber::RemoveOnSignal>(path_.string(), true);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
  std::unique_ptr<chamber::RemoveOnSignal> removal_;  // SIGINT while plotting: removed too
};

namespace {

/// Runs `program script` with stdout and stderr to `log_path`; returns the wait status.
int RunProgram(const std::string& program, const fs::path& script_path, const fs::path& log_path) {
  const pid_t pid = ::fork();
  if (pid < 0)
    throw std::runtime_error(std::string("cannot start gnuplot: ") + std::strerror(errno));
  if (pid == 0) {
    // Child: stdout and stderr to the log file, SIGPIPE back to its default (thermocal's main
    // ignores it; an ignored signal would stay ignored across exec), then exec.
    ::signal(SIGPIPE, SIG_DFL);
    FILE* f = std::fopen(log_path.c_str(), "w");
    if (f) {
      ::dup2(fileno(f), STDOUT_FILENO);
      ::dup2(fileno(f), STDERR_FILENO);
    }
    const std::string sp = script_path.string();
    ::execlp(program.c_str(), program.c_str(), sp.c_str(), static_cast<char*>(nullptr));
    std::fprintf(stderr, "exec %s: %s\n", program.c_str(), std::strerror(errno));
    ::_exit(127);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) throw std::runtime_error(std::string("waitpid: ") + std::strerror(errno));
  }
  return status;
}

/// Prefixes every id (and its references) so that several SVGs can share a page; replaces the
/// generic title.
std::string MakeInline(const std::string& svg, const std::string& prefix,
                       const std::string& title) {
  std::string s = svg;
  for (const char* pat : {"id='", "id=\"", "href='#", "href=\"#", "url(#"}) {
    const std::string p = pat;
    std::size_t pos = 0;
    while ((pos = s.find(p, pos)) != std::string::npos) {
      s.insert(pos + p.size(), prefix);
      pos += p.size() + prefix.size();
    }
  }
  const std::string gt = "<title>Gnuplot</title>";
  if (auto pos = s.find(gt); pos != std::string::npos)
    s.replace(pos, gt.size(), "<title>" + HtmlEscape(title) + "</title>");
  return s;
}

}  // namespace

PlotBatch::PlotBatch() : dir_(std::make_unique<TempDir>()) {}
PlotBatch::~PlotBatch() = default;

std::string PlotBatch::Data(const std::vector<std::vector<double>>& rows) {
  const fs::path p = dir_->path() / fmt::format("d{}.dat", files_++);
  fmt::memory_buffer text;  // formatted in place: no string per number
  for (const auto& r : rows) {
    for (std::size_t i = 0; i < r.size(); ++i) {
      if (i > 0) text.push_back(' ');
      fmt::format_to(fmt::appender(text), "{:.10g}", r[i]);
    }
    text.push_back('\n');
  }
  std::ofstream out(p, std::ios::binary);
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.close();
  if (!out) throw std::runtime_error("cannot write plot data file " + p.string());
  return p.string();
}

std::size_t PlotBatch::Add(const std::string& title, const std::string& body) {
  const std::size_t i = plots_.size();
  plots_.push_back({title, body});
  return i;
}

std::string PlotBatch::Script() const {
  std::string script =
      "set encoding utf8\n"
      "set terminal svg size 900,420 noenhanced font 'Helvetica,11' background '#ffffff'\n";
  for (std::size_t i = 0; i < plots_.size(); ++i) {
    script += "reset\n";
    script += "set output " + GpQuote((dir_->path() / fmt::format("p{}.svg", i)).string()) + "\n";
    script += "set grid lc rgb '#e0e0e0'\nset key outside right top box opaque\n";
    script += plots_[i].body;
    script += "\nunset output\n";
  }
  return script;
}

std::vector<std::string> PlotBatch::ReadSvgs() const {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < plots_.size(); ++i) {
    const fs::path p = dir_->path() / fmt::format("p{}.svg", i);
    // One sized read (an istreambuf_iterator copy of the ~60 kB files cost 4 % of a fleet unit's
    // validate).
    std::ifstream in(p, std::ios::binary | std::ios::ate);
    if (!in) throw std::runtime_error("gnuplot wrote no " + p.string());
    std::string svg(static_cast<std::size_t>(std::max<std::streamoff>(0, in.tellg())), '\0');
    in.seekg(0);
    in.read(svg.data(), static_cast<std::streamsize>(svg.size()));
    if (!in && !svg.empty())
      throw std::runtime_error("gnuplot output " + p.string() + " unreadable");
    const auto start = svg.find("<svg");
    if (start == std::string::npos)
      throw std::runtime_error("gnuplot output " + p.string() + " is not SVG");
    svg.erase(0, start);  // the XML prolog (and any DOCTYPE) is not allowed inline
    out.push_back(MakeInline(svg, fmt::format("f{}_", i), plots_[i].title));
  }
  return out;
}

std::vector<std::string> PlotBatch::Run() {
  if (plots_.empty()) return {};
  const fs::path script_path = dir_->path() / "plots.gp";
  const fs::path log_path = dir_->path() / "gnuplot.log";
  {
    std::ofstream s(script_path);
    s << Script();
    s.close();
    if (!s) throw std::runtime_error("cannot write the gnuplot script " + script_path.string());
  }
  const char* env = std::getenv("THERMOCAL_GNUPLOT");
  const std::string program = env && *env ? env : "gnuplot";
  const int status = RunProgram(program, script_path, log_path);
  std::string messages;
  {
    std::ifstream l(log_path);
    messages.assign(std::istreambuf_iterator<char>(l), std::istreambuf_iterator<char>());
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    if (code == 127)
      throw std::runtime_error("cannot run '" + program +
                               "' for the HTML report (install the Debian package gnuplot-nox, "
                               "set THERMOCAL_GNUPLOT, or use --no-html): " +
                               messages);
    throw std::runtime_error(fmt::format("gnuplot failed (exit status {}): {}", code, messages));
  }
  return ReadSvgs();
}

// ---------------------------------------------------------------------------------------------
// PlotCommand

void PlotCommand::Add(const std::string& file, const std::string& spec, bool has_data) {
  if (!has_data) return;
  parts_.push_back(GpQuote(file) + " " + spec);
}

std::string PlotCommand::Str() const {
  if (parts_.empty())
    return "set label 1 'no data' at graph 0.5, graph 0.5 center\nplot [0:1][0:1] -1 notitle\n";
  std::string s = "plot ";
  for (std::size_t i = 0; i < parts_.size(); ++i) s += (i ? ", \\\n  " : "") + parts_[i];
  return s + "\n";
}

}  // namespace thermocal::cli
