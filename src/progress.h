#pragma once
/// \file progress.h
/// \brief Progress messages for long work, on stderr, silenced by --quiet.

#include <fmt/core.h>

#include <cstdio>
#include <string_view>

#include "commands.h"

namespace thermocal::cli {

class Progress {
 public:
  explicit Progress(const GlobalOptions& g) : quiet_(g.quiet) {}
  template <typename... Args>
  void Step(fmt::format_string<Args...> f, Args&&... args) const {
    if (quiet_) return;
    fmt::print(stderr, "[thermocal] ");
    fmt::print(stderr, f, std::forward<Args>(args)...);
    fmt::print(stderr, "\n");
  }

 private:
  bool quiet_;
};

}  // namespace thermocal::cli
