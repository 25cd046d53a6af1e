#pragma once
/// \file batch_test_util.h
/// \brief For tests that compare a batch's outputs between runs: a unit's file without the lines
/// that hold the time of the run.
#include <sstream>
#include <string>

namespace thermocal::testing {

/// `text` without the lines that hold the time of the run (model.json's created_utc) or a hash of
/// a file that holds it (the model's SHA-256 in the LUT and the parameter file): the rest must be
/// byte for byte the same between two runs of one command.
inline std::string WithoutTimes(const std::string& text) {
  std::string out, line;
  std::istringstream in(text);
  while (std::getline(in, line))
    if (line.find("created_utc") == std::string::npos &&
        line.find("SHA-256") == std::string::npos && line.find("sha256") == std::string::npos)
      out += line + "\n";
  return out;
}

}  // namespace thermocal::testing
