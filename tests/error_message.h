// The message of the std::invalid_argument that `f` throws, or "no error", for tests that check
// what a user is told about bad input.
#pragma once

#include <stdexcept>
#include <string>

namespace posefree::testing {

template <typename F>
std::string invalid_argument_message(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace posefree::testing
