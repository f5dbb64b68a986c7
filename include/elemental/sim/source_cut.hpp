#pragma once
/// \file
/// The observation code shown to the VLM is the task's real observation function, cut from its
/// own header between `// <elemental:observation>` and `// </elemental:observation>` markers,
/// so the prompt cannot drift from the code that runs. A task passes `__FILE__`.
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/error.hpp>

#include <map>
#include <mutex>
#include <string>
#include <string_view>

namespace elemental {

inline std::string cut_marked_source(const std::string& file, const std::string& marker = "elemental:observation") {
    const std::string text = read_file(file);
    const std::string open = "// <" + marker + ">", close = "// </" + marker + ">";
    const auto b = text.find(open);
    const auto e = text.find(close);
    if (b == std::string::npos || e == std::string::npos || e < b)
        throw io_error("elemental.io.markers", file + " has no " + open + " ... " + close + " block");
    auto start = text.find('\n', b);
    std::string body = text.substr(start + 1, e - start - 1);
    // Drop the indentation of the closing marker's line.
    while (!body.empty() && (body.back() == ' ' || body.back() == '\t')) body.pop_back();
    return body;
}

/// `cut_marked_source(file)`, cut once per file and kept for the program's life, so a World's
/// `observation_source()` can be one line: `return cut_marked_source_once(__FILE__);`.
inline std::string_view cut_marked_source_once(const char* file) {
    static std::mutex mu;
    static std::map<std::string, std::string> cut;  // nodes never move: the views stay valid
    std::lock_guard lock(mu);
    auto [it, fresh] = cut.try_emplace(file);
    if (fresh) {
        try {
            it->second = cut_marked_source(file);
        } catch (...) {
            cut.erase(it);
            throw;
        }
    }
    return it->second;
}

} // namespace elemental
