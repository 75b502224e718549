// The message of the std::invalid_argument (or other `Error`) that `f` throws, or "no error", for
// tests that check what a user is told about bad input.
#pragma once

#include <stdexcept>
#include <string>
#include <utility>

namespace posefree::testing {

template <typename Error, typename F>
std::string error_message(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

template <typename F>
std::string invalid_argument_message(F&& f) {
  return error_message<std::invalid_argument>(std::forward<F>(f));
}

}  // namespace posefree::testing
