// Small helpers every layer uses: argument checks, case-folding of names, trimming messages,
// enums' names.
#pragma once

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <utility>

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

// The names of an enum's values, one table for both directions so that they cannot disagree:
//   constexpr std::pair<Mode, const char*> kModeNames[] = {{Mode::kA, "a"}, {Mode::kB, "b"}};
// parse_name throws std::invalid_argument("unknown WHAT 'NAME' (use a or b)"), listing the table.
template <class E, size_t N>
E parse_name(const std::string& name, const char* what, const std::pair<E, const char*> (&names)[N]) {
  std::string choices;
  for (size_t k = 0; k < N; ++k) {
    if (name == names[k].second) return names[k].first;
    choices += (k == 0 ? "" : k + 1 == N ? " or " : ", ") + std::string(names[k].second);
  }
  throw std::invalid_argument("unknown " + std::string(what) + " '" + name + "' (use " + choices + ")");
}

template <class E, size_t N>
std::string name_of(E value, const std::pair<E, const char*> (&names)[N]) {
  for (const auto& [v, name] : names)
    if (v == value) return name;
  return "?";
}

}  // namespace posefree
