#pragma once
// Private to the chamber library: the IMUs of a PX4 ULog or ArduPilot DataFlash file and their
// samples (flight_log_source.cc, over ulog.h and dataflash.h), from which flight_log.cc builds the
// one time base, the ChamberLog and the selection of flight_log.h.

#include <cmath>
#include <cstddef>
#include <functional>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/flight_log.h"
#include "chamber/log.h"

namespace thermocal::chamber::detail {

struct Sample {
  double t_s;
  float x, y, z, temp_c;
};

// One sensor's samples, time-ordered; bad samples counted, not kept.
struct Stream {
  std::vector<Sample> samples;
  std::size_t nonfinite = 0, out_of_order = 0;
  void Add(const Sample& s) {
    if (!std::isfinite(s.t_s) || !std::isfinite(s.x) || !std::isfinite(s.y) ||
        !std::isfinite(s.z)) {
      ++nonfinite;
    } else if (!samples.empty() && !(s.t_s > samples.back().t_s)) {
      ++out_of_order;
    } else {
      samples.push_back(s);
    }
  }
};

struct ImuData {
  ImuInfo info;
  Stream gyro, accel;
  bool combined = false;  // DataFlash: gyro and accel in the same messages
};

// What a format-specific reader hands over.
struct Source {
  FlightLogFormat format = FlightLogFormat::kULog;
  std::vector<ImuInfo> imus;
  std::vector<ImuData> data;  // the IMUs asked for, with samples
  std::map<std::string, std::string> metadata;
  FlightLogReport damage;  // truncated, skipped_bytes, unknown_messages
};

// Which IMU instances to collect, given the IMUs of the log.
using Chooser = std::function<std::vector<int>(const std::vector<ImuInfo>&)>;

/// The IMUs of a ULog or DataFlash file (`bytes`, read from `path`) and the samples of those
/// `choose` picks (an empty Chooser: the list only). Throws InputError naming the file for a file
/// of neither format or a corrupt one; every message is valid UTF-8.
Source ReadFlightLogSource(const std::string& path, std::string_view bytes, const Chooser& choose);

}  // namespace thermocal::chamber::detail
