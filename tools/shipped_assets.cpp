#include "tools/shipped_assets.h"

#include <algorithm>
#include <cstdlib>
#include <system_error>

#include <fmt/format.h>
#include <fmt/ranges.h>

#ifndef POSEFREE_ASSETS_DIR
#define POSEFREE_ASSETS_DIR "assets"
#endif

namespace posefree::cli {

namespace fs = std::filesystem;

fs::path assets_dir() {
  if (const char* env = std::getenv("POSEFREE_ASSETS"); env && *env) return env;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / "share" / "posefree";
    if (fs::is_regular_file(installed / "toy_figure.ply", ec)) return installed;
  }
  return POSEFREE_ASSETS_DIR;
}

CLI::Validator shipped_file(std::vector<std::string> folders, std::string extension) {
  return CLI::Validator(
      [folders, extension](std::string& value) -> std::string {
        std::error_code ec;
        if (fs::is_regular_file(value, ec)) return {};
        const fs::path given(value);
        const fs::path root = assets_dir();
        if (!given.has_parent_path() && !value.empty())
          for (const std::string& folder : folders)
            for (const std::string& name : {value, value + extension})
              if (const fs::path p = root / folder / name; fs::is_regular_file(p, ec)) {
                value = p.string();
                return {};
              }
        std::vector<std::string> names;
        for (const std::string& folder : folders)
          for (const auto& entry : fs::directory_iterator(root / folder, ec))
            if (entry.path().extension() == extension) names.push_back(entry.path().stem().string());
        std::sort(names.begin(), names.end());
        return fmt::format("no file {}: give a path, or the name of a shipped one ({}; in {})", value,
                           names.empty() ? std::string("none found") : fmt::format("{}", fmt::join(names, ", ")),
                           root.string());
      },
      "FILE or shipped NAME");
}

}  // namespace posefree::cli
