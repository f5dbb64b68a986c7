#pragma once
/// \file
/// Getting the model's C++ out of its reply. Models answer in Markdown with prose around one or
/// more fenced blocks; the rules, in order:
///
/// 1. Line endings are normalised, a byte-order mark dropped, and `<think>...</think>` sections
///    (reasoning models draft code there before the answer) removed.
/// 2. Fenced blocks are found: three or more backticks or tildes, possibly indented (inside a
///    list), closed by the same fence character at least as long; an unterminated block (a
///    truncated reply) runs to the end. A block counts as C++ when its info string is empty or
///    names C or C++ (`cpp`, `c++`, `cxx`, `cc`, `c`, `h`, `hpp`, `cpp20`, `{.cpp}` ...).
/// 3. Of the C++ blocks that *define* the contract's function (`compute_feature(...) {`), the
///    last one is taken: when a model revises its code in one reply, the last version is the one
///    it means.
/// 4. Earlier C++ blocks that define no such function but do define a helper (a function or
///    constant) that the chosen block uses and does not define itself are prepended, in reply
///    order ("here is a helper ... and here is the feature function").
/// 5. A reply without any fence is taken whole only when it is bare source (its first
///    non-blank line is a preprocessor line, a comment or the start of a declaration, and it
///    defines the function): a `.cpp` file given to `elemental features check` is such a reply.
///
/// Failures are diagnostics for the re-prompt, never exceptions: no code block, no block that
/// defines the function, the function only in a block of another language, a reply too large.
#include <elemental/features/contract.hpp>
#include <elemental/features/diagnostic.hpp>
#include <elemental/features/source_scan.hpp>

#include <cstddef>
#include <string>
#include <string_view>
#include <unordered_set>
#include <vector>

namespace elemental {

/// The most bytes of reply the extractor reads (a reply beyond this is refused).
inline constexpr std::size_t max_reply_bytes = 1u << 20;

/// One fenced block of a reply.
struct code_block {
    std::string info;      ///< the fence's info string, lowercased first word ("cpp", "" ...)
    std::string text;      ///< the content, indentation of the fence removed
    int first_line = 0;    ///< 1-based line of the reply where the content starts
    bool closed = true;    ///< false when the reply ended inside the block
    [[nodiscard]] bool is_cpp() const {
        const std::string& s = info;
        if (s.empty()) return true;
        for (std::string_view k : {"cpp", "c++", "cxx", "cc", "c", "h", "hpp", "hxx", "h++", "cplusplus", "cuda"})
            if (s == k) return true;
        return s.rfind("cpp", 0) == 0 || s.rfind("c++", 0) == 0;
    }
};

/// What the extractor found: `source` to compile, or a diagnostic.
struct extracted_code {
    std::string source;
    diagnostic diag;
    std::string note; ///< how the source was chosen, for the run log ("block 2 of 3", ...)
    [[nodiscard]] bool ok() const noexcept { return diag.ok(); }
};

namespace detail {

inline std::string normalise_reply(std::string_view reply) {
    std::string s;
    s.reserve(reply.size());
    std::size_t i = 0;
    if (reply.substr(0, 3) == "\xEF\xBB\xBF") i = 3;
    for (; i < reply.size(); ++i) {
        const char c = reply[i];
        if (c == '\r') {
            s.push_back('\n');
            if (i + 1 < reply.size() && reply[i + 1] == '\n') ++i;
        } else if (c == '\0') {
            s.push_back(' ');
        } else {
            s.push_back(c);
        }
    }
    // <think> ... </think>: dropped when closed (an unclosed one may be the whole answer). The
    // newlines inside are kept, so block line numbers still point into the original reply.
    if (s.find("<think>") == std::string::npos) return s;
    std::string o;
    o.reserve(s.size());
    std::size_t pos = 0;
    for (;;) {
        const std::size_t b = s.find("<think>", pos);
        const std::size_t e = b == std::string::npos ? b : s.find("</think>", b);
        if (e == std::string::npos) {
            o.append(s, pos, std::string::npos);
            break;
        }
        o.append(s, pos, b - pos);
        for (std::size_t k = b; k < e; ++k)
            if (s[k] == '\n') o.push_back('\n');
        pos = e + 8;
    }
    return o;
}

inline std::string lower(std::string_view s) {
    std::string o(s);
    for (auto& c : o)
        if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
    return o;
}

/// The fence opening a line (indent, char, length, info), if the line is one.
struct fence {
    std::size_t indent = 0;
    char ch = 0;
    std::size_t len = 0;
    std::string info;
};
inline bool parse_fence(std::string_view line, fence& f) {
    std::size_t i = 0;
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (i >= line.size() || (line[i] != '`' && line[i] != '~')) return false;
    const char ch = line[i];
    std::size_t j = i;
    while (j < line.size() && line[j] == ch) ++j;
    if (j - i < 3) return false;
    f.indent = i;
    f.ch = ch;
    f.len = j - i;
    std::string_view rest = line.substr(j);
    if (ch == '`' && rest.find('`') != std::string_view::npos) return false; // inline code, not a fence
    std::size_t a = 0;
    while (a < rest.size() && (rest[a] == ' ' || rest[a] == '\t' || rest[a] == '{' || rest[a] == '.')) ++a;
    std::size_t b = a;
    while (b < rest.size() && rest[b] != ' ' && rest[b] != '\t' && rest[b] != '}' && rest[b] != ',' && rest[b] != ':')
        ++b;
    f.info = lower(rest.substr(a, b - a));
    return true;
}
inline bool closes(std::string_view line, const fence& open) {
    std::size_t i = 0;
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::size_t j = i;
    while (j < line.size() && line[j] == open.ch) ++j;
    if (j - i < open.len) return false;
    for (std::size_t k = j; k < line.size(); ++k)
        if (line[k] != ' ' && line[k] != '\t') return false;
    return true;
}

/// Does the first non-blank line look like the start of C++ source (not prose)?
inline bool looks_like_bare_source(std::string_view s) {
    std::size_t i = skip_space(s, 0);
    if (i >= s.size()) return false;
    const std::string_view rest = s.substr(i);
    if (rest[0] == '#' || rest.substr(0, 2) == "//" || rest.substr(0, 2) == "/*") return true;
    for (std::string_view k : {"void", "float", "double", "int", "inline", "static", "constexpr", "namespace", "using",
                               "auto", "const", "template", "struct"})
        if (rest.substr(0, k.size()) == k && (rest.size() == k.size() || !is_ident_char(rest[k.size()]))) return true;
    return false;
}

} // namespace detail

/// The fenced blocks of a reply, in order.
inline std::vector<code_block> find_code_blocks(std::string_view reply_normalised) {
    std::vector<code_block> blocks;
    const std::string_view s = reply_normalised;
    std::size_t pos = 0;
    int line_no = 1;
    bool in_block = false;
    detail::fence open;
    code_block cur;
    while (pos < s.size()) {
        std::size_t end = s.find('\n', pos);
        if (end == std::string_view::npos) end = s.size();
        const std::string_view line = s.substr(pos, end - pos);
        if (!in_block) {
            if (detail::parse_fence(line, open)) {
                in_block = true;
                cur = code_block{};
                cur.info = open.info;
                cur.first_line = line_no + 1;
            }
        } else if (detail::closes(line, open)) {
            in_block = false;
            blocks.push_back(std::move(cur));
        } else {
            // Drop up to the fence's indentation (CommonMark).
            std::size_t k = 0;
            while (k < open.indent && k < line.size() && (line[k] == ' ' || line[k] == '\t')) ++k;
            cur.text.append(line.substr(k));
            cur.text.push_back('\n');
        }
        if (end == s.size()) break;
        pos = end + 1;
        ++line_no;
    }
    if (in_block) {
        cur.closed = false;
        blocks.push_back(std::move(cur));
    }
    return blocks;
}

/// Extracts the source of the contract's function from a model reply (rules in the file comment).
inline extracted_code extract_code(std::string_view reply, const contract& c = feature_contract()) {
    extracted_code r;
    const std::string fn(c.function_name);
    const std::string sig(c.signature);
    if (reply.size() > max_reply_bytes) {
        r.diag = make_diagnostic("elemental.extract.too_large",
                                 "the reply is " + std::to_string(reply.size()) + " bytes; answer with one ```cpp block of at most " +
                                     std::to_string(max_reply_bytes / 1024) + " KiB that defines " + sig + ".");
        return r;
    }
    const std::string text = detail::normalise_reply(reply);
    const auto blocks = find_code_blocks(text);

    std::vector<std::string> blanked(blocks.size());
    for (std::size_t i = 0; i < blocks.size(); ++i) blanked[i] = detail::blank_comments_and_literals(blocks[i].text);
    int chosen = -1, cpp_blocks = 0;
    std::string other_language;
    for (std::size_t i = 0; i < blocks.size(); ++i) {
        const bool defines = detail::find_definition(blanked[i], fn) != std::string::npos;
        if (blocks[i].is_cpp()) {
            ++cpp_blocks;
            if (defines) chosen = static_cast<int>(i);
        } else if (defines && other_language.empty()) {
            other_language = blocks[i].info;
        }
    }

    if (blocks.empty()) {
        const std::string blank = detail::blank_comments_and_literals(text);
        if (detail::find_definition(blank, fn) != std::string::npos && detail::looks_like_bare_source(text)) {
            r.source = text;
            r.note = "bare source (no fenced block)";
            return r;
        }
        r.diag = make_diagnostic("elemental.extract.no_code_block",
                                 "the reply has no fenced code block. Answer with the whole C++ function in one "
                                 "```cpp block: " +
                                     sig + " { ... }");
        return r;
    }
    if (chosen < 0) {
        if (!other_language.empty())
            r.diag = make_diagnostic("elemental.extract.language",
                                     "the block that defines " + fn + " is marked ```" + other_language +
                                         "; the function must be C++ in a ```cpp block: " + sig + " { ... }");
        else
            r.diag = make_diagnostic("elemental.extract.no_function",
                                     "none of the reply's " + std::to_string(cpp_blocks) +
                                         " C++ code block(s) defines the function " + sig +
                                         " { ... }. Write the whole function, with that exact name and signature.");
        return r;
    }

    // Rule 4: earlier helper blocks whose definitions the chosen block needs.
    const std::string& main_code = blanked[static_cast<std::size_t>(chosen)];
    const auto main_list = detail::defined_names(main_code);
    const std::unordered_set<std::string> main_defs(main_list.begin(), main_list.end());
    const auto main_uses = detail::identifiers(main_code);
    std::string prefix;
    std::string used_blocks;
    for (int i = 0; i < chosen; ++i) {
        const auto ui = static_cast<std::size_t>(i);
        if (!blocks[ui].is_cpp() || detail::find_definition(blanked[ui], fn) != std::string::npos) continue;
        bool needed = false;
        for (const auto& d : detail::defined_names(blanked[ui]))
            if (main_defs.count(d) == 0 && main_uses.count(d) != 0) needed = true;
        if (needed) {
            prefix += blocks[ui].text;
            used_blocks += std::to_string(i + 1) + "+";
        }
    }
    r.source = prefix + blocks[static_cast<std::size_t>(chosen)].text;
    r.note = (used_blocks.empty() ? "block " : "blocks " + used_blocks) + std::to_string(chosen + 1) + " of " +
             std::to_string(blocks.size()) + (blocks[static_cast<std::size_t>(chosen)].closed ? "" : " (unterminated)");
    return r;
}

} // namespace elemental
