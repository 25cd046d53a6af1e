#include "chamber/json_parse.h"

#include <algorithm>
#include <cstddef>

#include "chamber/input_error.h"

namespace thermocal::chamber {

nlohmann::json ParseJsonText(std::string_view text, const std::string& source,
                             std::string_view message) {
  try {
    return nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::parse_error& e) {
    // e.byte is the 1-based byte offset of the error; turn it into line and column.
    std::size_t line = 1, column = 1;
    const std::size_t end = std::min<std::size_t>(e.byte > 0 ? e.byte - 1 : 0, text.size());
    for (std::size_t i = 0; i < end; ++i) {
      if (text[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    std::string detail = e.what();  // "[json.exception.parse_error.101] parse error at ..."
    const auto pos = detail.find("parse error");
    if (pos != std::string::npos) detail = detail.substr(pos);
    throw InputError(source, line, column, std::string(message) + ": " + detail);
  }
}

}  // namespace thermocal::chamber
