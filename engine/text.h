// Small helpers every layer uses: argument checks, case-folding of names, trimming messages.
#pragma once

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <stdexcept>
#include <string>

namespace posefree {

// Throws std::invalid_argument(message) unless `ok`: the check of a caller's argument.
inline void require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

// `s` in ASCII lower case (names and extensions; not for text in other scripts).
inline std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return s;
}

// The extension of `path` with its dot, lower case: ".ply" for "obj_000001.PLY".
inline std::string lower_extension(const std::filesystem::path& path) { return lower(path.extension().string()); }

// `s` without its trailing white space (a library's message ending in a newline).
inline std::string trimmed(std::string s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
  return s;
}

}  // namespace posefree
