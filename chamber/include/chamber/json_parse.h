#pragma once
/// \file json_parse.h
/// \brief Parsing a JSON input file's text so that a syntax error names the file, line and column.

#include <nlohmann/json.hpp>

#include <string>
#include <string_view>

namespace thermocal::chamber {

/// Parses `text` (the contents of `source`). A syntax error becomes
/// InputError(source, line, column, "<message>: parse error ...").
nlohmann::json ParseJsonText(std::string_view text, const std::string& source,
                             std::string_view message = "invalid JSON");

}  // namespace thermocal::chamber
