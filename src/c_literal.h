#pragma once
/// \file c_literal.h
/// \brief A C float literal for the generated headers (lut's C header, the triad's and the gyro
/// g-sensitivity's constants): the nearest float of v in 9 significant digits (reads back to the
/// same float), with a point or exponent so the f suffix is valid C ("0.0f", "1.5e-03f"; "0f"
/// would be an integer literal with an invalid suffix).

#include <fmt/core.h>

#include <string>

namespace thermocal::cli {

inline std::string CFloatLiteral(double v) {
  std::string s = fmt::format("{:.9g}", static_cast<double>(static_cast<float>(v)));
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s + "f";
}

}  // namespace thermocal::cli
