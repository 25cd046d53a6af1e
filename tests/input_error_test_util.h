#pragma once
/// \file input_error_test_util.h
/// \brief ExpectInputError: a call that must throw chamber::InputError with a message containing
/// given pieces (file, JSON pointer, what is wrong).
#include <gtest/gtest.h>

#include <initializer_list>
#include <string>

#include "chamber/input_error.h"

namespace thermocal::testing {

/// Expects `f` to throw InputError whose message contains every needle.
template <typename F>
void ExpectInputError(F&& f, std::initializer_list<std::string> needles) {
  try {
    f();
    ADD_FAILURE() << "expected InputError";
  } catch (const chamber::InputError& e) {
    for (const std::string& n : needles)
      EXPECT_NE(std::string(e.what()).find(n), std::string::npos)
          << "message '" << e.what() << "' lacks '" << n << "'";
  }
}

}  // namespace thermocal::testing
