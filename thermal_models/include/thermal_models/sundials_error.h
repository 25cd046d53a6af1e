#pragma once
/// \file sundials_error.h
/// \brief The typed exception for a failed SUNDIALS call (no SUNDIALS headers needed to catch it).
///
/// Thrown by the checked-call helpers of sundials_raii.h when a SUNDIALS function returns a
/// negative flag: the message names the call, the numeric flag and its symbolic name
/// (CVodeGetReturnFlagName / CVodeGetLinReturnFlagName), e.g.
/// `CVode failed with flag -1 (CV_TOO_MUCH_WORK) at t = 12.5 s`.

#include <stdexcept>
#include <string>

namespace thermocal::models {

class SundialsError : public std::runtime_error {
 public:
  SundialsError(std::string call, int flag, std::string flag_name, const std::string& detail = {})
      : std::runtime_error(Format(call, flag, flag_name, detail)),
        call_(std::move(call)),
        flag_(flag),
        flag_name_(std::move(flag_name)) {}

  const std::string& call() const { return call_; }            ///< e.g. "CVode"
  int flag() const { return flag_; }                           ///< the negative return flag
  const std::string& flag_name() const { return flag_name_; }  ///< e.g. "CV_TOO_MUCH_WORK"

 private:
  static std::string Format(const std::string& call, int flag, const std::string& name,
                            const std::string& detail) {
    std::string s = call + " failed with flag " + std::to_string(flag) + " (" + name + ")";
    if (!detail.empty()) s += " " + detail;
    return s;
  }
  std::string call_;
  int flag_ = 0;
  std::string flag_name_;
};

}  // namespace thermocal::models
