// Where the files posefree ships (assets/: the toy figure, the training configurations, the
// policies of assets/policies/) are found, so that `--checkpoint lmo_box` works from any directory
// in a build tree and in an installed one alike.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace posefree::cli {

// The shipped assets' folder, the first of: $POSEFREE_ASSETS; PREFIX/share/posefree for an
// executable installed as PREFIX/bin/posefree (cmake --install); the source tree's assets/ that
// the executable was built from.
std::filesystem::path assets_dir();

// A CLI11 transform for an option naming a file: a path that exists stays as given; otherwise a
// bare name (no folder) is looked up as a shipped file, NAME or NAME + `extension` in each of
// `folders` of assets_dir() in turn ("" is assets_dir() itself), and replaced by its path. The
// error lists the shipped names.
CLI::Validator shipped_file(std::vector<std::string> folders, std::string extension);

}  // namespace posefree::cli
