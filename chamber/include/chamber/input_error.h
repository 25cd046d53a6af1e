#pragma once
/// \file input_error.h
/// \brief Bad user input: a typed exception that says what and where (file:line:column).
///
/// Library code throws; only main() turns it into exit code 2.

#include <cstddef>
#include <stdexcept>
#include <string>

namespace thermocal::chamber {

class InputError : public std::runtime_error {
 public:
  /// line/column are 1-based; 0 means "not applicable" and is left out of the message.
  InputError(std::string file, std::size_t line, std::size_t column, std::string what)
      : std::runtime_error(Format(file, line, column, what)),
        file_(std::move(file)),
        line_(line),
        column_(column),
        message_(std::move(what)) {}
  InputError(std::string file, std::string what)
      : InputError(std::move(file), 0, 0, std::move(what)) {}

  const std::string& file() const { return file_; }
  std::size_t line() const { return line_; }
  std::size_t column() const { return column_; }
  const std::string& message() const { return message_; }

  static std::string Format(const std::string& file, std::size_t line, std::size_t column,
                            const std::string& what) {
    std::string s = file;
    // Appended piecewise: `":" + std::to_string(n)` trips a GCC 12 -Wrestrict false positive.
    if (line > 0) s.append(":").append(std::to_string(line));
    if (line > 0 && column > 0) s.append(":").append(std::to_string(column));
    s.append(": ").append(what);
    return s;
  }

 private:
  std::string file_;
  std::size_t line_ = 0, column_ = 0;
  std::string message_;
};

}  // namespace thermocal::chamber
