/// \file prior_io.cc
/// \brief prior.json (prior_io.h): the sensor type, learning from units' models, writing, reading
/// and the checks of `fit --prior`.
#include "prior_io.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>

#include "chamber/input_error.h"
#include "chamber/output_file.h"
#include "chamber/text_encoding.h"
#include "thermal_models/offset_fit.h"
#include "thermocal_version.h"

namespace thermocal::cli {

using chamber::InputError;
using chamber::JsonField;
using nlohmann::json;

namespace {

std::optional<int> DevType(const std::optional<std::uint32_t>& id) {
  if (!id) return std::nullopt;
  return static_cast<int>((*id >> 16) & 0xffu);
}

std::string TypeName(const std::optional<int>& t) {
  return t ? fmt::format("0x{:02x}", *t) : std::string("unknown");
}

// Both known and different.
bool Differ(const std::optional<int>& a, const std::optional<int>& b) { return a && b && *a != *b; }

// Why `b` is not the sensor type of `a` ("" when it is).
std::string TypeMismatch(const SensorType& a, const SensorType& b) {
  if (a.source_format != b.source_format)
    return fmt::format("log format \"{}\" against \"{}\"", b.source_format, a.source_format);
  if (Differ(a.gyro_devtype, b.gyro_devtype))
    return fmt::format("gyro device type {} against {}", TypeName(b.gyro_devtype),
                       TypeName(a.gyro_devtype));
  if (Differ(a.accel_devtype, b.accel_devtype))
    return fmt::format("accelerometer device type {} against {}", TypeName(b.accel_devtype),
                       TypeName(a.accel_devtype));
  return "";
}

std::string ChannelList(const ModelFile& m) {
  std::string s;
  for (const ChannelModel& c : m.channels)
    s += (s.empty() ? "" : ", ") + std::string(chamber::ColumnName(c.channel));
  return s;
}

// Refuses `u` unless it is the sensor type of `ref` (channels, sources, format, device types).
void RequireSameType(const FleetUnit& ref, const FleetUnit& u) {
  auto fail = [&](const std::string& why) {
    throw InputError(u.path, fmt::format("unit \"{}\" is not the sensor type of unit \"{}\" ({}): "
                                         "{}; a prior is learned from units of one type",
                                         u.name, ref.name, ref.path, why));
  };
  if (ChannelList(u.model) != ChannelList(ref.model))
    fail(fmt::format("channels {} against {}", ChannelList(u.model), ChannelList(ref.model)));
  for (std::size_t c = 0; c < u.model.channels.size(); ++c) {
    const ChannelModel &a = ref.model.channels[c], &b = u.model.channels[c];
    if (a.temperature_source != b.temperature_source)
      fail(fmt::format("{} is a function of the {} temperature, not the {} temperature",
                       chamber::ColumnName(b.channel), ToString(b.temperature_source),
                       ToString(a.temperature_source)));
  }
  const std::string why = TypeMismatch(SensorTypeOf(ref.model), SensorTypeOf(u.model));
  if (!why.empty()) fail(why);
}

// The overlap of every unit's calibrated ranges.
models::TemperatureScale CommonRange(const std::vector<FleetUnit>& units) {
  models::TemperatureScale r{-1e300, 1e300};
  for (const FleetUnit& u : units)
    for (const ChannelModel& c : u.model.channels) {
      r.t_min_c = std::max(r.t_min_c, c.model.scale().t_min_c);
      r.t_max_c = std::min(r.t_max_c, c.model.scale().t_max_c);
    }
  if (!(r.t_max_c - r.t_min_c >= 1.0)) {
    std::string ranges;
    for (const FleetUnit& u : units)
      ranges += fmt::format("{}{} [{:.1f}, {:.1f}]", ranges.empty() ? "" : ", ", u.name,
                            u.model.channels.front().model.scale().t_min_c,
                            u.model.channels.front().model.scale().t_max_c);
    throw InputError(units.front().path,
                     fmt::format("the units' calibrated ranges overlap by less than 1 degC ({}): "
                                 "there is no common range to learn a prior on",
                                 ranges));
  }
  return r;
}

}  // namespace

std::string SensorType::Describe() const {
  return fmt::format("{}, gyro device type {}, accelerometer device type {}",
                     source_format.empty() ? std::string("text logs") : source_format,
                     TypeName(gyro_devtype), TypeName(accel_devtype));
}

SensorType SensorTypeOf(const ModelFile& m) {
  SensorType t;
  if (!m.sensor) return t;
  t.source_format = m.sensor->source_format;
  t.gyro_devtype = DevType(m.sensor->gyro_device_id);
  t.accel_devtype = DevType(m.sensor->accel_device_id);
  return t;
}

const PriorChannel* PriorFile::Find(chamber::Column c) const {
  for (const PriorChannel& p : channels)
    if (p.channel == c) return &p;
  return nullptr;
}

bool FleetOptions::IsValid(std::string* why) const {
  models::PriorBasis b;
  b.poly_order = poly_order;
  b.dtdt_order = dtdt_order;
  return b.IsValid(why);
}

PriorFile LearnPrior(const std::vector<FleetUnit>& units, const FleetOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  if (units.size() < models::kMinPriorUnits)
    throw InputError(units.empty() ? std::string("fleet") : units.front().path,
                     fmt::format("{} units are too few to learn a population prior (at least {})",
                                 units.size(), models::kMinPriorUnits));
  for (const FleetUnit& u : units) {
    RequireSameType(units.front(), u);
    for (const ChannelModel& c : u.model.channels)
      if (c.temperature_source == TemperatureSource::kLag)
        throw InputError(u.path, fmt::format("{} of unit \"{}\" is a function of a lag-predicted "
                                             "temperature (its own lag model): not pooled",
                                             chamber::ColumnName(c.channel), u.name));
  }
  PriorFile p;
  p.tool_version = THERMOCAL_VERSION;
  p.created_utc = UtcNow();
  p.sensor_type = SensorTypeOf(units.front().model);
  for (const FleetUnit& u : units) {  // device types known on any unit
    const SensorType t = SensorTypeOf(u.model);
    if (!p.sensor_type.gyro_devtype) p.sensor_type.gyro_devtype = t.gyro_devtype;
    if (!p.sensor_type.accel_devtype) p.sensor_type.accel_devtype = t.accel_devtype;
    p.units.push_back({u.name, u.path, u.sha256});
  }
  p.range = CommonRange(units);
  p.poly_order = options.poly_order;
  p.dtdt_order = options.dtdt_order;
  const models::PriorBasis basis{p.range, p.poly_order, p.dtdt_order};
  for (std::size_t c = 0; c < units.front().model.channels.size(); ++c) {
    const ChannelModel& ref = units.front().model.channels[c];
    std::vector<Eigen::VectorXd> thetas;
    for (const FleetUnit& u : units) {
      const ChannelModel& cm = u.model.channels[c];
      thetas.push_back(models::ProjectOntoBasis(cm.model, cm.structure_tau_s, basis));
    }
    p.channels.push_back(
        {ref.channel, ref.temperature_source,
         models::LearnChannelPrior(thetas, basis, std::string(chamber::ColumnName(ref.channel)))});
  }
  return p;
}

namespace {

json Matrix(const Eigen::MatrixXd& m) {
  json rows = json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    json r = json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) r.push_back(m(i, j));
    rows.push_back(r);
  }
  return rows;
}

json OptionalInt(const std::optional<int>& v) { return v ? json(*v) : json(nullptr); }

std::optional<int> OptionalIntFrom(const JsonField& f) {
  if (f.IsNull()) return std::nullopt;
  return static_cast<int>(f.Int(0, 255));
}

}  // namespace

json ToJson(const PriorFile& p) {
  json units = json::array();
  for (const PriorUnit& u : p.units)
    units.push_back({{"name", chamber::ValidUtf8(u.name)},
                     {"model", chamber::ValidUtf8(u.model)},
                     {"sha256", u.sha256}});
  json channels = json::object();
  const models::ParameterLayout layout(
      models::PriorBasis{p.range, p.poly_order, p.dtdt_order}.Terms());
  for (const PriorChannel& c : p.channels) {
    std::vector<std::string> names;
    for (int k = 0; k < layout.size(); ++k) names.push_back(layout.Name(k));
    channels[std::string(chamber::ColumnName(c.channel))] = {
        {"unit", std::string(chamber::ColumnUnit(c.channel))},
        {"temperature_source", std::string(ToString(c.temperature_source))},
        {"names", names},
        {"mean",
         std::vector<double>(c.prior.mean.data(), c.prior.mean.data() + c.prior.mean.size())},
        {"covariance", Matrix(c.prior.covariance)},
        {"shrinkage", c.prior.shrinkage},
        {"units", c.prior.units}};
  }
  return {{"format", std::string(kPriorFormat)},
          {"version", kPriorVersion},
          {"provenance",
           {{"tool_version", chamber::ValidUtf8(p.tool_version)},
            {"command_line", chamber::ValidUtf8(p.command_line)},
            {"created_utc", p.created_utc}}},
          {"sensor_type",
           {{"source_format", chamber::ValidUtf8(p.sensor_type.source_format)},
            {"gyro_devtype", OptionalInt(p.sensor_type.gyro_devtype)},
            {"accel_devtype", OptionalInt(p.sensor_type.accel_devtype)}}},
          {"range_c", {p.range.t_min_c, p.range.t_max_c}},
          {"basis", "chebyshev"},
          {"poly_order", p.poly_order},
          {"dtdt_order", p.dtdt_order},
          {"units", units},
          {"channels", channels}};
}

namespace {

PriorChannel ChannelFrom(const JsonField& n, chamber::Column col, const models::PriorBasis& basis,
                         std::size_t units) {
  n.OnlyKeys({"unit", "temperature_source", "names", "mean", "covariance", "shrinkage", "units"});
  PriorChannel c;
  c.channel = col;
  if (n["unit"].String() != chamber::ColumnUnit(col))
    n["unit"].Fail(fmt::format("expected \"{}\"", chamber::ColumnUnit(col)));
  c.temperature_source =
      n["temperature_source"].Enum<TemperatureSource>({{"sensor", TemperatureSource::kSensor},
                                                       {"case", TemperatureSource::kCase},
                                                       {"chamber", TemperatureSource::kChamber}});
  const models::ParameterLayout layout(basis.Terms());
  const std::vector<std::string> names = n["names"].Strings();
  std::vector<std::string> expected;
  for (int k = 0; k < layout.size(); ++k) expected.push_back(layout.Name(k));
  if (names != expected)
    n["names"].Fail(
        fmt::format("expected the {} parameters of {}", expected.size(), basis.Terms().Label()));
  const Eigen::Index p = layout.size();
  const std::vector<double> mean = n["mean"].Numbers();
  if (static_cast<Eigen::Index>(mean.size()) != p)
    n["mean"].Fail(fmt::format("expected {} numbers", p));
  c.prior.basis = basis;
  c.prior.mean = Eigen::Map<const Eigen::VectorXd>(mean.data(), p);
  const JsonField cov = n["covariance"];
  if (static_cast<Eigen::Index>(cov.Size()) != p) cov.Fail(fmt::format("expected {} rows", p));
  c.prior.covariance.resize(p, p);
  for (Eigen::Index i = 0; i < p; ++i) {
    const std::vector<double> row = cov.At(static_cast<std::size_t>(i)).Numbers();
    if (static_cast<Eigen::Index>(row.size()) != p)
      cov.At(static_cast<std::size_t>(i)).Fail(fmt::format("expected {} numbers", p));
    for (Eigen::Index j = 0; j < p; ++j)
      c.prior.covariance(i, j) = row[static_cast<std::size_t>(j)];
  }
  c.prior.shrinkage = n["shrinkage"].NumberIn(0.0, 1.0);
  c.prior.units = n["units"].Count();
  if (c.prior.units != units)
    n["units"].Fail(fmt::format("{} units, but the file lists {}", c.prior.units, units));
  std::string why;
  if (!c.prior.IsValid(&why)) cov.Fail(why);
  return c;
}

}  // namespace

PriorFile PriorFileFromJson(const JsonField& root) {
  chamber::CheckFormat(root, kPriorFormat, kPriorVersion);
  root.OnlyKeys({"format", "version", "provenance", "sensor_type", "range_c", "basis", "poly_order",
                 "dtdt_order", "units", "channels"});
  PriorFile p;
  const JsonField prov = root["provenance"];
  p.tool_version = prov["tool_version"].String();
  p.command_line = prov["command_line"].String();
  p.created_utc = prov["created_utc"].String();
  const JsonField st = root["sensor_type"];
  st.OnlyKeys({"source_format", "gyro_devtype", "accel_devtype"});
  p.sensor_type.source_format = st["source_format"].String();
  p.sensor_type.gyro_devtype = OptionalIntFrom(st["gyro_devtype"]);
  p.sensor_type.accel_devtype = OptionalIntFrom(st["accel_devtype"]);
  const std::vector<double> range = root["range_c"].Numbers();
  if (range.size() != 2 || !(range[0] < range[1]))
    root["range_c"].Fail("expected [lo, hi] with lo < hi");
  p.range = {range[0], range[1]};
  if (root["basis"].String() != "chebyshev") root["basis"].Fail("expected \"chebyshev\"");
  p.poly_order = static_cast<int>(root["poly_order"].Int(0, models::kMaxPolyOrder));
  p.dtdt_order = static_cast<int>(root["dtdt_order"].Int(-1, models::kMaxDtdtOrder));
  const JsonField units = root["units"];
  for (std::size_t i = 0; i < units.Size(); ++i) {
    const JsonField u = units.At(i);
    u.OnlyKeys({"name", "model", "sha256"});
    p.units.push_back({u["name"].String(), u["model"].String(), u["sha256"].String()});
  }
  if (p.units.size() < models::kMinPriorUnits)
    units.Fail(
        fmt::format("{} units; a prior needs at least {}", p.units.size(), models::kMinPriorUnits));
  const models::PriorBasis basis{p.range, p.poly_order, p.dtdt_order};
  const JsonField channels = root["channels"];
  channels.ExpectObject();
  if (channels.Keys().empty()) channels.Fail("no channel");
  for (const std::string& key : channels.Keys()) {
    const auto col = chamber::ColumnFromName(key);
    if (!col || !chamber::IsSensorChannel(*col))
      channels[key].Fail(
          fmt::format("\"{}\" is not a sensor channel name (gyro_x_rad_s ... "
                      "accel_z_m_s2)",
                      chamber::ValidUtf8(key)));
  }
  for (int i = 0; i < chamber::kNumSensorChannels; ++i) {
    const chamber::Column col = chamber::SensorChannel(i);
    if (const auto ch = channels.Find(chamber::ColumnName(col)))
      p.channels.push_back(ChannelFrom(*ch, col, basis, p.units.size()));
  }
  return p;
}

void WritePriorFile(const std::string& path, const PriorFile& p) {
  chamber::WriteOutputFile(path, chamber::DumpJson(ToJson(p), 2) + "\n");
}

PriorFile ReadPriorFile(const std::string& path, std::string* sha256) {
  const chamber::JsonDocument doc = chamber::JsonDocument::Load(path, "thermocal prior file");
  if (sha256) *sha256 = doc.sha256();
  PriorFile p = PriorFileFromJson(doc.Root());
  p.source_path = path;
  p.source_sha256 = doc.sha256();
  return p;
}

void CheckPriorMatches(const PriorFile& prior, const std::string& prior_path,
                       const std::vector<chamber::Column>& channels, TemperatureSource source,
                       const SensorType& type) {
  for (chamber::Column c : channels) {
    const PriorChannel* pc = prior.Find(c);
    if (!pc)
      throw InputError(prior_path, fmt::format("the prior has no {} (it holds the channels of "
                                               "the sensor type it was learned from)",
                                               chamber::ColumnName(c)));
    if (pc->temperature_source != source)
      throw InputError(
          prior_path,
          fmt::format("the prior's {} is a function of the {} temperature, the fit's "
                      "of the {} temperature (--temperature)",
                      chamber::ColumnName(c), ToString(pc->temperature_source), ToString(source)));
  }
  const std::string why = TypeMismatch(prior.sensor_type, type);
  if (!why.empty())
    throw InputError(prior_path, fmt::format("the logs are not of the prior's sensor type ({}): {}",
                                             prior.sensor_type.Describe(), why));
}

}  // namespace thermocal::cli
