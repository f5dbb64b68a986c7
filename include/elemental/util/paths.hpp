#pragma once
/// \file
/// Where elemental's data lives: tasks/ (configs, experts, descriptions) and prompts/.
///
/// `$ELEMENTAL_HOME` when set; otherwise found from this header's own location, so that it
/// holds wherever the tree or the installed package sits: in a source tree this header is
/// `<tree>/include/elemental/util/paths.hpp` and the data is `<tree>`; in an installed package
/// it is `<prefix>/include/elemental/util/paths.hpp` and the data is `<prefix>/share/elemental`
/// (whatever the prefix, also after the package was moved).
#include <cstdlib>
#include <filesystem>

namespace elemental {

inline std::filesystem::path data_root() {
    if (const char* h = std::getenv("ELEMENTAL_HOME"); h && *h) return h;
    namespace fs = std::filesystem;
    // <top>/include/elemental/util/paths.hpp -> <top>
    const fs::path top = fs::path(__FILE__).parent_path().parent_path().parent_path().parent_path();
    if (fs::exists(top / "prompts" / "system.txt")) return top;
    return top / "share" / "elemental";
}

} // namespace elemental
