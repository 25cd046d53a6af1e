#include "column_binding.h"

#include <fmt/core.h>

#include <algorithm>

#include "chamber/input_error.h"
#include "log_text.h"

namespace thermocal::chamber::detail {
namespace {

constexpr std::size_t kNamesListed = 20;  // header names listed in a message

// The binding's stages share the layout, the options, the report and the columns bound so far.
class Binder {
 public:
  Binder(const FieldLayout& layout, const BindingOptions& options, ReadReport* report)
      : layout_(layout), opt_(options), rep_(*report), field_used_(layout.n_fields, 0) {}

  ColumnBinding Run() {
    if (opt_.map) BindMapColumns();
    if (layout_.has_header)
      BindHeaderNames();
    else if (!opt_.map)
      Fail(1,
           "the file has no header and no column map names its columns (give a --column-map or "
           "--map)");
    ApplyTimeUnit();
    RequireTemperatureAndSensor();
    RequireOneTimeBase();
    SortTargets();
    return std::move(b_);
  }

 private:
  [[noreturn]] void Fail(std::size_t column, const std::string& what) const {
    throw InputError(opt_.path, layout_.line_no, column, what);
  }

  // A map's source name as the header names are matched: decoded like them.
  std::string DecodeName(const std::string& name) const {
    if (IsValidUtf8(name)) return name;  // given in UTF-8 (a terminal, a JSON map): as it is
    return DecodeText(name, opt_.encoding == TextEncoding::kLatin1 ? TextEncoding::kLatin1
                                                                   : TextEncoding::kWindows1252);
  }

  // The field of a map column given by index.
  std::size_t FieldOfIndex(const ColumnSource& src, Column c) const {
    // Built piecewise: " " + std::string trips a GCC 12 -Wrestrict false positive.
    std::string map_name;
    if (!opt_.map->source.empty()) map_name.append(" ").append(ValidUtf8(opt_.map->source));
    if (*src.index >= layout_.n_fields)
      Fail(1, fmt::format("column map{}: {} is {} but the file has {} fields{}", map_name,
                          ColumnName(c), src.Describe(), layout_.n_fields,
                          layout_.has_header ? "" : " (most common count in the first lines)"));
    return *src.index;
  }

  // The field of a map column given by header name.
  std::size_t FieldOfName(const ColumnSource& src, Column c) const {
    const std::span<const std::string_view> names = layout_.names;
    if (!layout_.has_header)
      Fail(1, fmt::format("column map: {} is given by header name {} but the file has no header "
                          "(use an index)",
                          ColumnName(c), QuoteField(src.name, 60)));
    const std::string wanted = DecodeName(src.name);
    const auto it = std::find(names.begin(), names.end(), wanted);
    if (it == names.end()) {
      std::string list;
      for (std::size_t i = 0; i < names.size() && i < kNamesListed; ++i)
        list += (i ? ", " : "") + QuoteField(names[i]);
      if (names.size() > kNamesListed)
        list += fmt::format(" and {} more", names.size() - kNamesListed);
      Fail(1, fmt::format("column map: {} is {} but the header has no such column (it has {})",
                          ColumnName(c), src.Describe(), list));
    }
    return static_cast<std::size_t>(it - names.begin());
  }

  // The map's columns, by index or header name, with the map's scale, offset and unit.
  void BindMapColumns() {
    for (int ci = 0; ci < kNumColumns; ++ci) {
      if (!opt_.map->columns[ci]) continue;
      const ColumnSource& src = *opt_.map->columns[ci];
      const Column c = static_cast<Column>(ci);
      const std::size_t field = src.index ? FieldOfIndex(src, c) : FieldOfName(src, c);
      b_.by_column[ci] = Target{field, c, src.scale, src.offset, src.unit};
      field_used_[field] = 1;
    }
  }

  // The header's canonical names for the columns the map left; empty and unknown names counted.
  void BindHeaderNames() {
    const std::span<const std::string_view> names = layout_.names;
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (field_used_[i]) continue;
      const auto c = ColumnFromName(names[i]);
      if (c && !b_.by_column[static_cast<int>(*c)]) {
        const Affine a = UnitConversion(CanonicalUnit(*c));
        b_.by_column[static_cast<int>(*c)] = Target{i, *c, a.scale, a.offset};
        field_used_[i] = 1;
      } else if (names[i].empty()) {
        ++rep_.empty_header_fields;
        AddWarning(&rep_, layout_.line_no, layout_.name_cols[i],
                   fmt::format("header field {} has no name: its column is not read", i + 1));
      } else {
        ++rep_.unknown_column_count;
        if (rep_.unknown_columns.size() < kMaxKept)
          rep_.unknown_columns.push_back(std::string(names[i]));
      }
    }
  }

  void ApplyTimeUnit() {
    auto& time = b_.by_column[static_cast<int>(Column::kTime)];
    if (!opt_.time_unit || !time) return;
    const Affine a = UnitConversion(*opt_.time_unit);
    time->scale = a.scale;
    time->offset = a.offset;
    time->unit = *opt_.time_unit;
  }

  void RequireTemperatureAndSensor() const {
    if (std::none_of(kTemperatureColumns.begin(), kTemperatureColumns.end(),
                     [&](Column c) { return b_.by_column[static_cast<int>(c)].has_value(); }))
      Fail(1, "no temperature column (need " + NeededTemperatures() + ")");
    bool any_sensor = false;
    for (int i = 0; i < kNumSensorChannels; ++i)
      any_sensor |= b_.by_column[static_cast<int>(SensorChannel(i))].has_value();
    if (!any_sensor) Fail(1, "no sensor column (need at least one of " + NeededSensors() + ")");
  }

  // A time column or a sample rate, not both; which kind of time the column holds.
  void RequireOneTimeBase() {
    const auto& time = b_.by_column[static_cast<int>(Column::kTime)];
    b_.has_time = time.has_value();
    if (b_.has_time && opt_.rate_hz)
      Fail(time->field < layout_.name_cols.size() ? layout_.name_cols[time->field] : 1,
           fmt::format("the file has a time column and a sample rate ({} Hz) was also given; use "
                       "one",
                       *opt_.rate_hz));
    if (!b_.has_time && !opt_.rate_hz)
      Fail(1, fmt::format("no time column ({}) and no sample rate (--rate-hz)",
                          ColumnName(Column::kTime)));
    rep_.time_synthesised = !b_.has_time;
    b_.clock_time = b_.has_time && IsClockTime(time->unit);
    b_.time_of_day = b_.has_time && time->unit == Unit::kTimeOfDay;
  }

  void SortTargets() {
    for (const auto& t : b_.by_column)
      if (t) b_.targets.push_back(*t);
    std::sort(b_.targets.begin(), b_.targets.end(),
              [](const Target& a, const Target& b) { return a.field < b.field; });
    for (const Target& t : b_.targets)
      if (IsTemperature(t.column)) b_.temperature_targets.push_back(t);
  }

  const FieldLayout& layout_;
  const BindingOptions& opt_;
  ReadReport& rep_;
  std::vector<char> field_used_;
  ColumnBinding b_;
};

}  // namespace

void AddWarning(ReadReport* report, std::size_t line, std::size_t column, std::string message) {
  ++report->warning_count;
  if (report->warnings.size() < kMaxKept)
    report->warnings.push_back({line, column, std::move(message)});
}

ColumnBinding BindColumns(const FieldLayout& layout, const BindingOptions& options,
                          ReadReport* report) {
  return Binder(layout, options, report).Run();
}

}  // namespace thermocal::chamber::detail
