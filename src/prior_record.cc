#include "prior_record.h"

#include <fmt/core.h>

#include "chamber/text_encoding.h"

namespace thermocal::cli {

using nlohmann::json;

json ToJson(const PriorRecord& r) {
  json channels = json::object();
  for (const PriorChannelRecord& c : r.channels)
    channels[std::string(chamber::ColumnName(c.channel))] = {
        {"names", c.names},
        {"prior_weight", c.prior_weight},
        {"sample_sigma", c.sample_sigma},
        {"noise_iterations", c.noise_iterations}};
  json names = json::array();
  for (const std::string& n : r.unit_names) names.push_back(chamber::ValidUtf8(n));
  return {{"path", chamber::ValidUtf8(r.path)},
          {"sha256", r.sha256},
          {"units", r.units},
          {"unit_names", names},
          {"range_c", {r.range_c[0], r.range_c[1]}},
          {"range_tolerance_c", r.range_tolerance_c},
          {"channels", channels}};
}

PriorRecord PriorRecordFromJson(const chamber::JsonField& j) {
  j.OnlyKeys({"path", "sha256", "units", "unit_names", "range_c", "range_tolerance_c", "channels"});
  PriorRecord r;
  r.path = j["path"].String();
  r.sha256 = j["sha256"].String();
  r.units = j["units"].Count();
  r.unit_names = j["unit_names"].Strings();
  const std::vector<double> range = j["range_c"].Numbers();
  if (range.size() != 2 || !(range[0] < range[1]))
    j["range_c"].Fail("expected [lo, hi] with lo < hi");
  r.range_c = {range[0], range[1]};
  r.range_tolerance_c = j["range_tolerance_c"].Number();
  const chamber::JsonField ch = j["channels"];
  ch.ExpectObject();
  for (const std::string& key : ch.Keys()) {
    const auto col = chamber::ColumnFromName(key);
    const chamber::JsonField c = ch[key];
    if (!col || !chamber::IsSensorChannel(*col))
      c.Fail(fmt::format("\"{}\" is not a sensor channel name", chamber::ValidUtf8(key)));
    c.OnlyKeys({"names", "prior_weight", "sample_sigma", "noise_iterations"});
    PriorChannelRecord rec;
    rec.channel = *col;
    rec.names = c["names"].Strings();
    rec.prior_weight = c["prior_weight"].Numbers();
    if (rec.prior_weight.size() != rec.names.size())
      c["prior_weight"].Fail(
          fmt::format("{} weights for {} names", rec.prior_weight.size(), rec.names.size()));
    for (double w : rec.prior_weight)
      if (!(w >= 0 && w <= 1)) c["prior_weight"].Fail("weights must be in [0, 1]");
    rec.sample_sigma = c["sample_sigma"].Number();
    rec.noise_iterations = static_cast<int>(c["noise_iterations"].Int(0, 1000));
    r.channels.push_back(std::move(rec));
  }
  return r;
}

}  // namespace thermocal::cli
