#pragma once
// Private helpers for the JSON inputs of the chamber library (profiles, sensor descriptions):
// reading a file and typed field access that throws InputError naming the file and the field
// (parsing with positions: chamber/json_parse.h).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>

#include "chamber/input_error.h"
#include "chamber/json_parse.h"

namespace thermocal::chamber::detail {

using nlohmann::json;

inline std::string ReadTextFile(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, std::string("cannot open ") + what + ": " + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw InputError(path, std::string("cannot read ") + what);
  return ss.str();
}

/// Checks "format" and "version".
inline void CheckFormat(const json& j, const std::string& source, std::string_view format,
                        int version) {
  if (!j.is_object()) throw InputError(source, "expected a JSON object at the top level");
  if (!j.contains("format") || !j["format"].is_string() || j["format"].get<std::string>() != format)
    throw InputError(source, "\"format\" must be \"" + std::string(format) + "\"" +
                                 (j.contains("format") ? ", got " + j["format"].dump() : ""));
  if (!j.contains("version") || !j["version"].is_number_integer() ||
      j["version"].get<int>() != version)
    throw InputError(source, "\"version\" must be " + std::to_string(version) +
                                 (j.contains("version") ? ", got " + j["version"].dump() : ""));
}

/// Field access with messages "file: <where>: \"key\" ...".
class Fields {
 public:
  Fields(const json& obj, std::string source, std::string where)
      : obj_(obj), source_(std::move(source)), where_(std::move(where)) {
    if (!obj_.is_object()) Fail("expected an object, got " + obj_.dump());
  }

  [[noreturn]] void Fail(const std::string& what) const {
    throw InputError(source_, where_.empty() ? what : where_ + ": " + what);
  }
  bool Has(const char* key) const { return obj_.contains(key); }
  const json& Get(const char* key) const {
    if (!obj_.contains(key)) Fail(std::string("missing \"") + key + "\"");
    return obj_[key];
  }
  double Number(const char* key) const {
    const json& v = Get(key);
    if (!v.is_number()) Fail(std::string("\"") + key + "\" must be a number, got " + v.dump());
    const double d = v.get<double>();
    if (!std::isfinite(d)) Fail(std::string("\"") + key + "\" is not finite");
    return d;
  }
  double Number(const char* key, double def) const { return Has(key) ? Number(key) : def; }
  /// A number with a range check [lo, hi].
  double NumberIn(const char* key, double lo, double hi, std::optional<double> def = {}) const {
    if (def && !Has(key)) return *def;
    const double d = Number(key);
    if (d < lo || d > hi)
      Fail(std::string("\"") + key + "\" = " + Dump(d) + " outside [" + Dump(lo) + ", " + Dump(hi) +
           "]");
    return d;
  }
  bool Bool(const char* key, bool def) const {
    if (!Has(key)) return def;
    const json& v = obj_[key];
    if (!v.is_boolean())
      Fail(std::string("\"") + key + "\" must be true or false, got " + v.dump());
    return v.get<bool>();
  }
  std::string String(const char* key, const std::string& def) const {
    if (!Has(key)) return def;
    const json& v = obj_[key];
    if (!v.is_string()) Fail(std::string("\"") + key + "\" must be a string, got " + v.dump());
    return v.get<std::string>();
  }
  std::vector<double> Numbers(const char* key) const {
    std::vector<double> out;
    if (!Has(key)) return out;
    const json& v = obj_[key];
    if (!v.is_array()) Fail(std::string("\"") + key + "\" must be an array of numbers");
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_number() || !std::isfinite(v[i].get<double>()))
        Fail(std::string("\"") + key + "\"[" + std::to_string(i) +
             "] must be a finite number, got " + v[i].dump());
      out.push_back(v[i].get<double>());
    }
    return out;
  }
  /// Fails on keys not in `allowed` (catches typos such as "rate_c_per_mn").
  void OnlyKeys(std::initializer_list<std::string_view> allowed) const {
    for (auto it = obj_.begin(); it != obj_.end(); ++it) {
      bool ok = false;
      for (std::string_view a : allowed) ok = ok || it.key() == a;
      if (!ok) Fail("unknown key \"" + it.key() + "\"");
    }
  }
  const std::string& source() const { return source_; }
  const std::string& where() const { return where_; }

 private:
  static std::string Dump(double d) { return json(d).dump(); }
  const json& obj_;
  std::string source_, where_;
};

inline std::string FileStem(const std::string& path) {
  const auto slash = path.find_last_of('/');
  std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  const auto dot = base.find_last_of('.');
  return dot == std::string::npos || dot == 0 ? base : base.substr(0, dot);
}

}  // namespace thermocal::chamber::detail
