#pragma once
/// \file
/// Where elemental's data lives: tasks/ (configs, experts, descriptions) and prompts/.
#include <cstdlib>
#include <filesystem>

namespace elemental {

/// $ELEMENTAL_HOME when set, else the tree elemental was built from (build tree) or installed
/// into (`<prefix>/share/elemental`).
inline std::filesystem::path data_root() {
    if (const char* h = std::getenv("ELEMENTAL_HOME"); h && *h) return h;
    return ELEMENTAL_SOURCE_DIR;
}

} // namespace elemental
