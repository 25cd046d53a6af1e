#include "chamber/simulator.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "chamber/input_error.h"
#include "chamber/json_fields.h"
#include "chamber/text_encoding.h"
#include "random_stream.h"
#include "simulator_triad.h"

namespace thermocal::chamber {

using internal::AccelAxesJson;
using internal::CheckTriadErrors;
using internal::ParseAccelAxes;
using internal::Polynomial;
using internal::TriadTruthJson;

// ---------------------------------------------------------------------------------------------
// Models of the description (the accelerometer triad's: src/simulator_triad.cc)

double ThermometerSpec::Apply(double true_c, double standard_normal) const {
  double v = true_c + noise_c * standard_normal;
  if (quantisation_c > 0.0) v = std::round(v / quantisation_c) * quantisation_c;
  return v;
}

double ChannelSpec::TemperatureOffset(double temp_c) const {
  double v = Polynomial(offset_coefficients, temp_c - reference_c);
  for (const GaussianBump& b : bumps) {
    const double z = (temp_c - b.centre_c) / b.sigma_c;
    v += b.amplitude * std::exp(-0.5 * z * z);
  }
  for (const OffsetStep& st : steps)
    if (temp_c >= st.temperature_c) v += st.height;
  return v;
}

double ChannelSpec::RateCoefficient(double temp_c) const {
  return Polynomial(rate_coefficients, temp_c - reference_c);
}

double ChannelSpec::NoiseFree(double temp_c, double rate_c_per_s, double t_s) const {
  return TemperatureOffset(temp_c) + RateCoefficient(temp_c) * rate_c_per_s + turn_on_offset +
         drift_per_hour * t_s / 3600.0;
}

// ---------------------------------------------------------------------------------------------
// Parsing

namespace {

constexpr double kMaxTauS = 1e6;

double TauOr0(const JsonField& f, std::string_view key) {
  const auto v = f.Find(key);
  return v ? v->NumberIn(0.0, kMaxTauS) : 0.0;
}

ThermometerSpec ParseThermometer(const JsonField& f) {
  f.OnlyKeys({"present", "noise_c", "quantisation_c", "comment"});
  ThermometerSpec t;
  t.present = f.BoolOr("present", true);
  if (const auto v = f.Find("noise_c")) t.noise_c = v->NumberIn(0.0, 100.0);
  if (const auto v = f.Find("quantisation_c")) t.quantisation_c = v->NumberIn(0.0, 100.0);
  return t;
}

ChannelSpec ParseChannel(const JsonField& f) {
  f.OnlyKeys({"reference_c", "offset_coefficients", "rate_coefficients", "bumps", "offset_steps",
              "turn_on_offset", "noise_sigma", "spikes", "drift_per_hour",
              "scale_error_coefficients", "comment"});
  ChannelSpec c;
  if (const auto v = f.Find("reference_c")) c.reference_c = v->NumberIn(-100.0, 200.0);
  if (const auto v = f.Find("offset_coefficients")) c.offset_coefficients = v->Numbers();
  if (const auto v = f.Find("rate_coefficients"))
    c.rate_coefficients = v->IsNumber() ? std::vector<double>{v->Number()} : v->Numbers();
  if (const auto bumps = f.Find("bumps")) {
    for (std::size_t i = 0; i < bumps->Size(); ++i) {
      const JsonField b = bumps->At(i);
      b.OnlyKeys({"amplitude", "centre_c", "sigma_c", "comment"});
      GaussianBump g;
      g.amplitude = b["amplitude"].Number();
      g.centre_c = b["centre_c"].NumberIn(-100.0, 200.0);
      g.sigma_c = b["sigma_c"].Number();
      if (!(g.sigma_c > 0.0)) b["sigma_c"].Fail("must be > 0");
      c.bumps.push_back(g);
    }
  }
  if (const auto steps = f.Find("offset_steps")) {
    for (std::size_t i = 0; i < steps->Size(); ++i) {
      const JsonField st = steps->At(i);
      st.OnlyKeys({"temperature_c", "height", "comment"});
      c.steps.push_back({st["temperature_c"].NumberIn(-100.0, 200.0), st["height"].Number()});
    }
  }
  c.turn_on_offset = f.NumberOr("turn_on_offset", 0.0);
  if (const auto v = f.Find("noise_sigma"))
    c.noise_sigma = v->NumberIn(0.0, std::numeric_limits<double>::max());
  if (const auto s = f.Find("spikes")) {
    s->OnlyKeys({"probability", "amplitude_sigma", "comment"});
    c.spike_probability = (*s)["probability"].NumberIn(0.0, 1.0);
    c.spike_amplitude_sigma = (*s)["amplitude_sigma"].NumberIn(0.0, 1e6);
  }
  c.drift_per_hour = f.NumberOr("drift_per_hour", 0.0);
  if (const auto v = f.Find("scale_error_coefficients")) c.scale_error_coefficients = v->Numbers();
  return c;
}

}  // namespace

SensorDescription ParseSensor(const JsonField& top) {
  CheckFormat(top, kSensorFormat, kSensorVersion);
  top.OnlyKeys({"format", "version", "name", "description", "thermal", "thermometers", "channels",
                "accelerometer_axes", "gyro_g_sensitivity", "gyro_axes"});
  SensorDescription s;
  s.source = top.source().name;
  s.name = top.StringOr("name", ValidUtf8(FileStem(s.source)));
  if (const auto d = top.Find("description")) (void)d->String();

  const JsonField th = top["thermal"];
  th.OnlyKeys({"chamber_air_tau_s", "case_tau_s", "die_tau_s", "structure_tau_s", "self_heating_c",
               "comment"});
  s.thermal.chamber_air_tau_s = TauOr0(th, "chamber_air_tau_s");
  s.thermal.case_tau_s = TauOr0(th, "case_tau_s");
  s.thermal.die_tau_s = TauOr0(th, "die_tau_s");
  s.thermal.structure_tau_s = TauOr0(th, "structure_tau_s");
  if (const auto v = th.Find("self_heating_c")) s.thermal.self_heating_c = v->NumberIn(-50.0, 50.0);

  const JsonField tm = top["thermometers"];
  tm.OnlyKeys({"sensor", "case", "chamber", "comment"});
  s.sensor_thermometer = ParseThermometer(tm["sensor"]);
  if (const auto v = tm.Find("case")) s.case_thermometer = ParseThermometer(*v);
  if (const auto v = tm.Find("chamber")) s.chamber_thermometer = ParseThermometer(*v);
  if (!s.sensor_thermometer.present && !s.case_thermometer.present &&
      !s.chamber_thermometer.present)
    tm.Fail("at least one thermometer must be present (a log needs a temperature column)");

  const JsonField channels = top["channels"];
  if (!channels.IsObject() || channels.Keys().empty())
    channels.Fail(
        "must be a non-empty object keyed by canonical channel names (gyro_x_rad_s ... "
        "accel_z_m_s2)");
  for (const std::string& key : channels.Keys()) {
    const std::optional<Column> col = ColumnFromName(key);
    if (!col || !IsSensorChannel(*col))
      channels[key].Fail(
          "not a sensor channel (gyro_x_rad_s, gyro_y_rad_s, gyro_z_rad_s, accel_x_m_s2, "
          "accel_y_m_s2, accel_z_m_s2)");
    const int index = static_cast<int>(*col) - static_cast<int>(Column::kGyroX);
    s.channels[index] = ParseChannel(channels[key]);
  }
  if (const auto v = top.Find("accelerometer_axes")) s.accel_axes = ParseAccelAxes(*v);
  if (const auto v = top.Find("gyro_g_sensitivity"))
    s.gyro_g_sensitivity = internal::ParseGyroGSensitivity(*v, s);
  if (const auto v = top.Find("gyro_axes")) s.gyro_axes = internal::ParseGyroAxes(*v);
  CheckTriadErrors(top, s);
  internal::CheckGyroScaleErrors(top, s);
  return s;
}

SensorDescription ParseSensor(std::string_view json_text, const std::string& source) {
  const JsonDocument doc = JsonDocument::Parse(std::string(json_text), source);
  return ParseSensor(doc.Root());
}

SensorDescription LoadSensor(const std::string& path) {
  const JsonDocument doc = JsonDocument::Load(path, "sensor description");
  return ParseSensor(doc.Root());
}

bool SimulationOptions::IsValid(std::string* why) const {
  auto fail = [&](std::string msg) {
    if (why) *why = std::move(msg);
    return false;
  };
  if (!(std::isfinite(rate_hz) && rate_hz > 0.0 && rate_hz <= 100000.0))
    return fail(fmt::format("rate_hz = {} must be in (0, 100000]", rate_hz));
  // The truth grid has (span / step) points: at most ~350 000 over the profile's range.
  if (!(truth_grid_step_c >= 1e-3 && truth_grid_step_c <= 1e3))
    return fail(fmt::format("truth_grid_step_c = {} must be in [0.001, 1000]", truth_grid_step_c));
  std::string chain_why;
  if (!chain.IsValid(&chain_why)) return fail("chain: " + chain_why);
  return true;
}

// ---------------------------------------------------------------------------------------------
// Simulation

namespace {

using internal::Stream;
using nlohmann::json;

// Stream ids (fixed: adding a column or a spike never changes another column's noise).
constexpr std::uint64_t kChamberStream = 0, kCaseStream = 1, kSensorStream = 2;
constexpr std::uint64_t kChannelStream = 10, kSpikeStream = 20;

constexpr std::array<const char*, 4> kPositionNames = {"chamber_air", "case", "die", "structure"};
constexpr int kDiePosition = 2;

json ChannelJson(const ChannelSpec& c) {
  json bumps = json::array();
  for (const GaussianBump& b : c.bumps)
    bumps.push_back({{"amplitude", b.amplitude}, {"centre_c", b.centre_c}, {"sigma_c", b.sigma_c}});
  json j = {{"reference_c", c.reference_c},
            {"offset_coefficients", c.offset_coefficients},
            {"rate_coefficients", c.rate_coefficients},
            {"bumps", bumps},
            {"turn_on_offset", c.turn_on_offset},
            {"noise_sigma", c.noise_sigma},
            {"spikes",
             {{"probability", c.spike_probability}, {"amplitude_sigma", c.spike_amplitude_sigma}}},
            {"drift_per_hour", c.drift_per_hour}};
  // Only when present: descriptions and truths without triad errors stay as they were.
  if (!c.scale_error_coefficients.empty())
    j["scale_error_coefficients"] = c.scale_error_coefficients;
  if (!c.steps.empty()) {
    json steps = json::array();
    for (const OffsetStep& st : c.steps)
      steps.push_back({{"temperature_c", st.temperature_c}, {"height", st.height}});
    j["offset_steps"] = steps;
  }
  return j;
}

json UpJson(const Attitude& a) {
  const Eigen::Vector3d u = a.Up();
  return json::array({u.x(), u.y(), u.z()});
}

// The attitude history: the start and every turn (its interval and the "up" direction after it).
json AttitudeJson(const Profile& p) {
  json turns = json::array();
  double t = 0.0;
  for (std::size_t i = 0; i < p.steps.size(); ++i) {
    const ProfileStep& s = p.steps[i];
    if (s.kind == ProfileStep::Kind::kTurn)
      turns.push_back({{"step", i + 1},
                       {"start_s", t},
                       {"end_s", t + s.duration_s},
                       {"up", UpJson(s.attitude)}});
    t += s.duration_s;
  }
  json out = {{"reference", "sensor z up: the accelerometer offsets include g on +z"},
              {"gravity_m_s2", kStandardGravity},
              {"start_up", UpJson(p.start_attitude)},
              {"turns", turns}};
  // Only with rate-table spins: the truths of other profiles stay as they were.
  if (json spins = internal::SpinsJson(p); !spins.empty()) out["spins"] = std::move(spins);
  return out;
}

json ThermometerJson(const ThermometerSpec& t) {
  return {{"present", t.present}, {"noise_c", t.noise_c}, {"quantisation_c", t.quantisation_c}};
}

}  // namespace

nlohmann::json ToJson(const SensorDescription& s) {
  json channels = json::object();
  for (int ch = 0; ch < kNumSensorChannels; ++ch)
    if (s.channels[ch])
      channels[std::string(ColumnName(SensorChannel(ch)))] = ChannelJson(*s.channels[ch]);
  json j = {{"format", kSensorFormat},
            {"version", kSensorVersion},
            {"name", ValidUtf8(s.name)},
            {"thermal",
             {{"chamber_air_tau_s", s.thermal.chamber_air_tau_s},
              {"case_tau_s", s.thermal.case_tau_s},
              {"die_tau_s", s.thermal.die_tau_s},
              {"structure_tau_s", s.thermal.structure_tau_s},
              {"self_heating_c", s.thermal.self_heating_c}}},
            {"thermometers",
             {{"sensor", ThermometerJson(s.sensor_thermometer)},
              {"case", ThermometerJson(s.case_thermometer)},
              {"chamber", ThermometerJson(s.chamber_thermometer)}}},
            {"channels", channels}};
  if (!s.accel_axes.empty()) j["accelerometer_axes"] = AccelAxesJson(s.accel_axes);
  if (s.HasGyroGSensitivity())
    j["gyro_g_sensitivity"] = internal::GyroGSensitivityJson(s.gyro_g_sensitivity);
  if (!s.gyro_axes.empty()) j["gyro_axes"] = internal::GyroAxesJson(s.gyro_axes);
  return j;
}

namespace {

/// The sample times k / rate_hz over the profile (the last clamped to its end). Throws
/// InputError when the profile would need more than 5e8 samples.
std::vector<double> SampleTimes(const Profile& profile, const SimulationOptions& options) {
  const double duration = profile.duration_s();
  const double samples_d = std::floor(duration * options.rate_hz + 1e-9) + 1.0;
  if (!(samples_d <= 5e8))
    throw InputError(
        profile.source,
        fmt::format("the profile lasts {:.6g} s: at {} Hz that is {:.6g} samples, more "
                    "than the simulator's limit of 5e8",
                    duration, options.rate_hz, samples_d));
  const auto n = static_cast<std::size_t>(samples_d);
  std::vector<double> t(n);
  for (std::size_t k = 0; k < n; ++k)
    t[k] = std::min(static_cast<double>(k) / options.rate_hz, duration);
  return t;
}

/// The chamber setpoint (the piecewise-linear drive) and its slope at every sample time.
void SampleSetpoint(const models::DriveSignal& drive, const std::vector<double>& t,
                    std::vector<double>* setpoint_c, std::vector<double>* setpoint_rate) {
  const std::size_t n = t.size();
  setpoint_c->resize(n);
  setpoint_rate->resize(n);
  std::size_t seg = 0;
  for (std::size_t k = 0; k < n; ++k) {
    while (seg + 2 < drive.time_s.size() && t[k] >= drive.time_s[seg + 1]) ++seg;
    const double dt = drive.time_s[seg + 1] - drive.time_s[seg];
    const double slope = (drive.temp_c[seg + 1] - drive.temp_c[seg]) / dt;
    (*setpoint_c)[k] = drive.temp_c[seg] + slope * (t[k] - drive.time_s[seg]);
    (*setpoint_rate)[k] = slope;
  }
}

/// The thermal chain over the positions chamber air -> case -> die -> structure that are present
/// (tau > 0); absent positions follow the one before them instantly.
struct PositionChain {
  models::ThermalChainParams params;
  std::array<int, 4> node_of{-1, -1, -1, -1};  ///< chain node of each position, -1 if absent
  bool q_in_chain = false;  ///< q enters a node (else it is added at the die position)
  int last_present = -1;    ///< last present position, -1 if none
};

PositionChain ChainOfPositions(const SensorDescription& sensor) {
  const std::array<double, 4> taus = {sensor.thermal.chamber_air_tau_s, sensor.thermal.case_tau_s,
                                      sensor.thermal.die_tau_s, sensor.thermal.structure_tau_s};
  PositionChain c;
  for (int pos = 0; pos < 4; ++pos) {
    if (taus[pos] <= 0.0) continue;
    c.node_of[pos] = c.params.num_nodes();
    c.params.tau_s.push_back(taus[pos]);
  }
  // q enters the first present node at or after the die position; if there is none, it is added
  // algebraically at the die position (equivalent, since absent nodes follow instantly).
  for (int pos = kDiePosition; pos < 4 && !c.q_in_chain; ++pos)
    if (c.node_of[pos] >= 0) {
      c.params.self_heating_node = c.node_of[pos];
      c.params.self_heating_c = sensor.thermal.self_heating_c;
      c.q_in_chain = true;
    }
  for (int pos = 0; pos < 4; ++pos)
    if (c.node_of[pos] >= 0) c.last_present = pos;
  return c;
}

/// The noise-free temperature of every position and the structure's rate at every sample, from
/// the chain (integrated here) and the setpoint.
void SimulatePositions(const models::DriveSignal& drive, const PositionChain& pc, double q_c,
                       const std::vector<double>& t, const std::vector<double>& setpoint_rate,
                       const SimulationOptions& options, SimulationResult* res) {
  const std::size_t n = t.size();
  std::array<std::vector<double>*, 4> position_values = {&res->chamber_air_c, &res->case_c,
                                                         &res->die_c, &res->structure_c};
  for (auto* v : position_values) v->resize(n);
  res->structure_rate_c_per_s.resize(n);
  models::ThermalChainResult chain;
  if (pc.params.num_nodes() > 0) {
    models::ThermalChainOptions chain_options = options.chain;
    chain_options.sensitivities = false;
    chain = models::SimulateThermalChain(drive, pc.params, t, chain_options);
    res->chain_summary = chain.summary;
  }
  for (std::size_t k = 0; k < n; ++k) {
    for (int pos = 0; pos < 4; ++pos) {
      double v;
      if (pc.node_of[pos] >= 0) {
        v = chain.temp_c(static_cast<Eigen::Index>(k), pc.node_of[pos]);
      } else {
        v = pos == 0 ? res->setpoint_c[k] : (*position_values[pos - 1])[k];
        if (pos == kDiePosition && !pc.q_in_chain) v += q_c;
      }
      (*position_values[pos])[k] = v;
    }
    // The structure follows the last present node instantly when absent: same rate.
    res->structure_rate_c_per_s[k] =
        pc.last_present >= 0
            ? chain.Rate(drive, pc.params, k, pc.node_of[pc.last_present], options.chain.gap_policy)
            : setpoint_rate[k];
  }
}

/// The thermometer columns of the log: each present thermometer applied to its position's truth,
/// with its own random stream.
void SimulateThermometers(const SensorDescription& sensor, const SimulationOptions& options,
                          SimulationResult* res) {
  struct Thermo {
    Column column;
    const ThermometerSpec* spec;
    const std::vector<double>* truth;
    std::uint64_t stream;
  };
  const std::array<Thermo, 3> thermometers = {
      Thermo{Column::kChamberTemp, &sensor.chamber_thermometer, &res->chamber_air_c,
             kChamberStream},
      Thermo{Column::kCaseTemp, &sensor.case_thermometer, &res->case_c, kCaseStream},
      Thermo{Column::kSensorTemp, &sensor.sensor_thermometer, &res->die_c, kSensorStream}};
  const std::size_t n = res->die_c.size();
  for (const Thermo& th : thermometers) {
    if (!th.spec->present) continue;
    Stream rng(options.seed, th.stream);
    std::vector<double>& col = res->log[th.column];
    col.resize(n);
    for (std::size_t k = 0; k < n; ++k) col[k] = th.spec->Apply((*th.truth)[k], rng.Normal());
  }
}

/// The sensor channels: the offset model at the structure temperature and rate, the attitude's
/// specific force g Up() on the accelerometers (the description's accelerometer offsets hold
/// standard gravity on +z: the reference pose) and the body rate on the gyros, white noise and
/// spikes (counted in res->spikes).
void SimulateChannels(const Profile& profile, const SensorDescription& sensor,
                      const SimulationOptions& options, const std::vector<double>& t,
                      SimulationResult* res) {
  const std::size_t n = t.size();
  const bool turns = profile.HasAttitudeChanges();
  const bool triad = sensor.HasAccelTriadErrors();
  const bool gsens = sensor.HasGyroGSensitivity();
  const bool gscale = sensor.HasGyroScaleErrors();
  std::vector<Eigen::Vector3d> up, body_rate;
  std::vector<Eigen::Matrix3d> axes;  // M(T_s) per sample, with triad errors
  if (turns || triad || gsens) {
    up.resize(n);
    body_rate.resize(n);
    for (std::size_t k = 0; k < n; ++k) up[k] = profile.AttitudeAt(t[k], &body_rate[k]).Up();
    // The gyros see S(T) omega (scale factors and misalignment at the structure temperature).
    if (gscale)
      for (std::size_t k = 0; k < n; ++k)
        body_rate[k] = sensor.GyroScaleMatrix(res->structure_c[k]) * body_rate[k];
  }
  if (triad) {
    axes.resize(n);
    for (std::size_t k = 0; k < n; ++k) axes[k] = sensor.AccelAxesMatrix(res->structure_c[k]);
  }
  // Without triad errors the old expression, so that such outputs stay bit-identical.
  auto attitude_term = [&](int ch, std::size_t k) {
    if (ch < 3 && gsens)
      return body_rate[k][ch] +
             sensor.gyro_g_sensitivity.row(ch).dot(up[k] - Eigen::Vector3d::UnitZ());
    if (ch < 3) return turns ? body_rate[k][ch] : 0.0;
    const double on_z = ch == 5 ? 1.0 : 0.0;
    if (triad) return kStandardGravity * (axes[k].row(ch - 3).dot(up[k]) - on_z);
    if (!turns) return 0.0;
    return kStandardGravity * (up[k][ch - 3] - on_z);
  };
  for (int ch = 0; ch < kNumSensorChannels; ++ch) {
    if (!sensor.channels[ch]) continue;
    const ChannelSpec& spec = *sensor.channels[ch];
    Stream noise(options.seed, kChannelStream + static_cast<std::uint64_t>(ch));
    Stream spikes(options.seed, kSpikeStream + static_cast<std::uint64_t>(ch));
    std::vector<double>& truth = res->noise_free[ch];
    std::vector<double>& col = res->log[SensorChannel(ch)];
    truth.resize(n);
    col.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      truth[k] = spec.NoiseFree(res->structure_c[k], res->structure_rate_c_per_s[k], t[k]);
      if (turns || triad || gsens) truth[k] += attitude_term(ch, k);
      double y = truth[k] + spec.noise_sigma * noise.Normal();
      const double u = spikes.Uniform(), sign = spikes.Uniform();
      if (u < spec.spike_probability) {
        y += (sign < 0.5 ? -1.0 : 1.0) * spec.spike_amplitude_sigma * spec.noise_sigma;
        ++res->spikes[ch];
      }
      col[k] = y;
    }
  }
}

/// The log's metadata and read report.
void DescribeLog(const Profile& profile, const SensorDescription& sensor,
                 const SimulationOptions& options, ChamberLog* log) {
  const std::size_t n = log->time().size();
  log->metadata["sensor"] = ValidUtf8(sensor.name);
  log->metadata["profile"] = ValidUtf8(profile.name);
  log->metadata["seed"] = std::to_string(options.seed);
  log->metadata["rate_hz"] = json(options.rate_hz).dump();
  log->metadata["unit_id"] = fmt::format("{}-sim-{}", ValidUtf8(sensor.name), options.seed);
  log->metadata["generator"] = "thermocal simulator (noise-free truth in the truth JSON)";
  log->report.path = "(simulated)";
  log->report.rows_read = n;
  log->report.median_dt_s = n > 1 ? 1.0 / options.rate_hz : 0.0;
}

/// The truth's temperature grid: multiples of `step` covering [lo, hi].
std::vector<double> TruthGrid(double lo, double hi, double step) {
  const double g0 = std::floor(lo / step) * step, g1 = std::ceil(hi / step) * step;
  std::vector<double> grid;
  for (long i = 0;; ++i) {
    const double g = g0 + static_cast<double>(i) * step;
    if (g > g1 + 1e-9 * step) break;
    grid.push_back(g);
  }
  return grid;
}

/// The truth JSON: the description's thermal and channel parameters, the steady-state offset and
/// rate coefficient of every channel on a grid over the simulated structure temperatures.
json TruthJson(const Profile& profile, const SensorDescription& sensor,
               const SimulationOptions& options, const PositionChain& pc,
               const SimulationResult& res) {
  const auto [tmin_it, tmax_it] =
      std::minmax_element(res.structure_c.begin(), res.structure_c.end());
  const double step = options.truth_grid_step_c;
  const std::vector<double> grid = TruthGrid(*tmin_it, *tmax_it, step);
  json thermal = {{"chamber_air_tau_s", sensor.thermal.chamber_air_tau_s},
                  {"case_tau_s", sensor.thermal.case_tau_s},
                  {"die_tau_s", sensor.thermal.die_tau_s},
                  {"structure_tau_s", sensor.thermal.structure_tau_s},
                  {"self_heating_c", sensor.thermal.self_heating_c},
                  {"self_heating_enters", "die"},
                  {"nodes", json::array()}};
  for (int pos = 0; pos < 4; ++pos)
    if (pc.node_of[pos] >= 0) thermal["nodes"].push_back(kPositionNames[pos]);
  json channels = json::object();
  for (int ch = 0; ch < kNumSensorChannels; ++ch) {
    if (!sensor.channels[ch]) continue;
    const ChannelSpec& spec = *sensor.channels[ch];
    std::vector<double> offset(grid.size()), rate(grid.size());
    for (std::size_t i = 0; i < grid.size(); ++i) {
      offset[i] = spec.SteadyStateOffset(grid[i]);
      rate[i] = spec.RateCoefficient(grid[i]);
    }
    channels[std::string(ColumnName(SensorChannel(ch)))] = {{"parameters", ChannelJson(spec)},
                                                            {"spikes_injected", res.spikes[ch]},
                                                            {"steady_state_offset", offset},
                                                            {"rate_coefficient_per_c_per_s", rate}};
  }
  json out = {{"format", "thermocal.truth"},
              {"version", 1},
              {"sensor", ValidUtf8(sensor.name)},
              {"sensor_file", ValidUtf8(sensor.source)},
              {"profile", ValidUtf8(profile.name)},
              {"profile_file", ValidUtf8(profile.source)},
              {"seed", options.seed},
              {"rate_hz", options.rate_hz},
              {"samples", res.log.time().size()},
              {"duration_s", profile.duration_s()},
              {"thermal", thermal},
              {"thermometers",
               {{"sensor", ThermometerJson(sensor.sensor_thermometer)},
                {"case", ThermometerJson(sensor.case_thermometer)},
                {"chamber", ThermometerJson(sensor.chamber_thermometer)}}},
              {"offset_temperature", "structure"},
              {"structure_temp_range_c", {*tmin_it, *tmax_it}},
              {"grid_step_c", step},
              {"grid_c", grid},
              {"channels", channels},
              {"attitude", AttitudeJson(profile)},
              {"integrator", res.chain_summary.BriefReport()}};
  if (sensor.HasAccelTriadErrors()) out["accelerometer_triad"] = TriadTruthJson(sensor, grid);
  if (sensor.HasGyroGSensitivity())
    out["gyro_g_sensitivity"] = internal::GyroGTruthJson(sensor, grid);
  if (sensor.HasGyroScaleErrors()) out["gyro_scale"] = internal::GyroScaleTruthJson(sensor, grid);
  return out;
}

}  // namespace

// Sample times -> setpoint -> the chain over the positions -> thermometers -> sensor channels ->
// log metadata -> truth.
SimulationResult Simulate(const Profile& profile, const SensorDescription& sensor,
                          const SimulationOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("simulation options: " + why);
  if (profile.steps.empty()) throw InputError(profile.source, "profile has no steps");
  SimulationResult res;
  const std::vector<double> t = SampleTimes(profile, options);

  // Chamber setpoint: the piecewise-linear drive of the chain.
  models::DriveSignal drive;
  profile.Knots(&drive.time_s, &drive.temp_c);
  std::vector<double> setpoint_rate;
  SampleSetpoint(drive, t, &res.setpoint_c, &setpoint_rate);
  const PositionChain chain = ChainOfPositions(sensor);
  SimulatePositions(drive, chain, sensor.thermal.self_heating_c, t, setpoint_rate, options, &res);

  res.log[Column::kTime] = t;
  SimulateThermometers(sensor, options, &res);
  SimulateChannels(profile, sensor, options, t, &res);
  DescribeLog(profile, sensor, options, &res.log);
  res.truth = TruthJson(profile, sensor, options, chain, res);
  return res;
}

}  // namespace thermocal::chamber
