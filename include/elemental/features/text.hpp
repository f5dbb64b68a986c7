#pragma once
/// \file
/// Small text helpers for diagnostics: no host path and no control character reaches a model.
#include <string>
#include <string_view>
#include <vector>

namespace elemental::detail {

/// Replaces every absolute path in `line` by its last component, after deleting the prefixes
/// in `hide` (private build and include directories), so no host path reaches a model or a log.
inline std::string strip_paths(std::string_view line, const std::vector<std::string>& hide = {}) {
    std::string s(line);
    for (const auto& h : hide) {
        if (h.empty()) continue;
        for (std::size_t p = s.find(h); p != std::string::npos; p = s.find(h, p)) s.erase(p, h.size());
    }
    std::string out;
    out.reserve(s.size());
    for (std::size_t i = 0; i < s.size();) {
        const bool start = i == 0 || s[i - 1] == ' ' || s[i - 1] == '\'' || s[i - 1] == '"' || s[i - 1] == '(' ||
                           s[i - 1] == '`' || s[i - 1] == '\t';
        if (s[i] == '/' && start) {
            std::size_t e = i;
            while (e < s.size() && s[e] != ' ' && s[e] != ':' && s[e] != '\'' && s[e] != '"' && s[e] != ')' &&
                   s[e] != '\t')
                ++e;
            const std::string_view tok = std::string_view(s).substr(i, e - i);
            const std::size_t slash = tok.rfind('/');
            if (slash != std::string_view::npos && tok.find('/', 1) != std::string_view::npos) {
                out.append(tok.substr(slash + 1));
                i = e;
                continue;
            }
        }
        out.push_back(s[i]);
        ++i;
    }
    return out;
}

/// `s` with control and non-ASCII bytes shown as \xNN, cut to 80 characters.
inline std::string printable(std::string_view s) {
    static constexpr char hex[] = "0123456789abcdef";
    std::string o;
    for (char ch : s.substr(0, 80)) {
        const auto u = static_cast<unsigned char>(ch);
        if (u < 0x20 || u > 0x7e || ch == '\\' || ch == '"') {
            o += "\\x";
            o.push_back(hex[u >> 4]);
            o.push_back(hex[u & 15]);
        } else {
            o.push_back(ch);
        }
    }
    return o;
}

} // namespace elemental::detail
