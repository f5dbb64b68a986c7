#pragma once
/// \file
/// A small C++ lexer for model-written code, and the checks that run before the compiler:
/// includes outside the allowed set and constructs the contract forbids. It is a guard against
/// the mistakes a model makes (printing for debugging, reaching for <vector>, declaring libc
/// functions), not a security boundary: the probe's sandbox is the boundary.
///
/// Everything here is linear in the input and never throws on malformed text (unterminated
/// comments, strings, raw strings run to the end), because it sees arbitrary model replies.
#include <elemental/features/contract.hpp>
#include <elemental/features/diagnostic.hpp>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdlib>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_set>
#include <utility>
#include <vector>

namespace elemental {

namespace detail {

inline bool is_ident_char(char c) noexcept {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           static_cast<unsigned char>(c) >= 0x80;
}
inline bool is_ident_start(char c) noexcept { return is_ident_char(c) && !(c >= '0' && c <= '9'); }
inline bool is_space(char c) noexcept { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v'; }

/// Joins lines ending in a backslash (translation phase 2) and maps each output character back
/// to its 1-based source line, so diagnostics name the line the model wrote.
struct spliced_text {
    std::string text;
    std::vector<int> line; ///< line[i] = source line of text[i]
};
inline spliced_text splice_lines(std::string_view s) {
    spliced_text out;
    out.text.reserve(s.size());
    out.line.reserve(s.size());
    int ln = 1;
    for (std::size_t i = 0; i < s.size(); ++i) {
        if (s[i] == '\\' && i + 1 < s.size() && s[i + 1] == '\n') {
            ++ln;
            ++i;
            continue;
        }
        out.text.push_back(s[i]);
        out.line.push_back(ln);
        if (s[i] == '\n') ++ln;
    }
    return out;
}

/// `s` with comments, string and character literals replaced by spaces (newlines kept), so a
/// scan for tokens sees only code. Digit separators (1'000) are not character literals.
inline std::string blank_comments_and_literals(std::string_view s) {
    std::string out(s);
    const std::size_t n = s.size();
    std::size_t i = 0;
    auto blank = [&](std::size_t b, std::size_t e) {
        for (std::size_t k = b; k < e && k < n; ++k)
            if (out[k] != '\n') out[k] = ' ';
    };
    while (i < n) {
        const char c = s[i];
        if (c == '/' && i + 1 < n && s[i + 1] == '/') {
            std::size_t e = s.find('\n', i);
            if (e == std::string_view::npos) e = n;
            blank(i, e);
            i = e;
        } else if (c == '/' && i + 1 < n && s[i + 1] == '*') {
            std::size_t e = s.find("*/", i + 2);
            e = e == std::string_view::npos ? n : e + 2;
            blank(i, e);
            i = e;
        } else if (c == '"' || c == '\'') {
            // The identifier-like run right before the quote: a literal prefix (u8, L, R, uR ...)
            // or, for ', the digits of a number with separators.
            // (The look-back is bounded, so long runs of quotes stay linear.)
            std::size_t b = i;
            while (b > 0 && i - b < 64 &&
                   (is_ident_char(s[b - 1]) || (c == '\'' && (s[b - 1] == '\'' || s[b - 1] == '.'))))
                --b;
            const std::string_view run = s.substr(b, i - b);
            if (c == '\'' && !run.empty() && run[0] >= '0' && run[0] <= '9') {
                ++i; // digit separator
                continue;
            }
            const bool raw = c == '"' && !run.empty() && run.back() == 'R' &&
                             (run == "R" || run == "LR" || run == "uR" || run == "UR" || run == "u8R");
            if (raw) {
                const std::size_t open = s.find('(', i + 1);
                std::size_t e = n;
                if (open != std::string_view::npos && open - i - 1 <= 16) {
                    std::string close = ")";
                    close.append(s.substr(i + 1, open - i - 1));
                    close.push_back('"');
                    const std::size_t f = s.find(close, open + 1);
                    e = f == std::string_view::npos ? n : f + close.size();
                }
                blank(i, e);
                i = e;
                continue;
            }
            std::size_t k = i + 1;
            while (k < n && s[k] != c && s[k] != '\n') k += (s[k] == '\\' && k + 1 < n) ? 2 : 1;
            const std::size_t e = k < n && s[k] == c ? k + 1 : k;
            blank(i, e);
            i = e;
        } else {
            ++i;
        }
    }
    return out;
}

/// Position just past the ')' matching the '(' at `open` (in blanked code), or npos. Only
/// `limit` characters are searched: no parameter list is longer, and the bound keeps scans of
/// pathological replies (deeply nested calls) linear.
inline std::size_t match_paren(std::string_view code, std::size_t open, char o = '(', char c = ')',
                               std::size_t limit = 4096) {
    int depth = 0;
    const std::size_t end = std::min(code.size(), open + limit);
    for (std::size_t i = open; i < end; ++i) {
        if (code[i] == o) ++depth;
        else if (code[i] == c && --depth == 0) return i + 1;
    }
    return std::string_view::npos;
}

inline std::size_t skip_space(std::string_view code, std::size_t i) {
    while (i < code.size() && is_space(code[i])) ++i;
    return i;
}

/// Whether `word` occurs at `i` as a whole identifier.
inline bool word_at(std::string_view code, std::size_t i, std::string_view word) {
    return code.substr(i, word.size()) == word && (i == 0 || !is_ident_char(code[i - 1])) &&
           (i + word.size() >= code.size() || !is_ident_char(code[i + word.size()]));
}

/// Offset of the definition `name(...) [qualifiers] {` in blanked code, or npos (a declaration
/// or a call is not a definition).
inline std::size_t find_definition(std::string_view code, std::string_view name) {
    for (std::size_t p = code.find(name); p != std::string_view::npos; p = code.find(name, p + 1)) {
        if (!word_at(code, p, name)) continue;
        std::size_t q = skip_space(code, p + name.size());
        if (q >= code.size() || code[q] != '(') continue;
        q = match_paren(code, q);
        if (q == std::string_view::npos) continue;
        for (;;) {
            q = skip_space(code, q);
            bool moved = false;
            for (std::string_view kw : {"noexcept", "const", "override", "final"})
                if (word_at(code, q, kw)) {
                    q += kw.size();
                    moved = true;
                }
            if (!moved) break;
        }
        if (q < code.size() && code[q] == '{') return p;
    }
    return std::string_view::npos;
}

/// The identifiers that `code` (blanked) defines at namespace scope: functions (`name(...) {`)
/// and variables/constants (`... name = ...;` or `name[...] = ...`), for combining blocks.
inline std::vector<std::string> defined_names(std::string_view code) {
    static constexpr std::array<std::string_view, 9> not_names = {"if", "for", "while", "switch", "return",
                                                                  "catch", "sizeof", "alignof", "decltype"};
    std::vector<std::string> out;
    int depth = 0;
    for (std::size_t i = 0; i < code.size(); ++i) {
        const char c = code[i];
        if (c == '{') ++depth;
        else if (c == '}') depth = depth > 0 ? depth - 1 : 0;
        if (depth != 0 || !is_ident_start(c) || (i > 0 && is_ident_char(code[i - 1]))) continue;
        std::size_t e = i;
        while (e < code.size() && is_ident_char(code[e])) ++e;
        const std::string_view w = code.substr(i, e - i);
        const std::size_t q = skip_space(code, e);
        bool is_def = false;
        if (q < code.size() && code[q] == '(') {
            bool keyword = false;
            for (auto k : not_names) keyword = keyword || w == k;
            if (!keyword) {
                std::size_t r = match_paren(code, q);
                if (r != std::string_view::npos) {
                    r = skip_space(code, r);
                    while (word_at(code, r, "noexcept") || word_at(code, r, "const")) {
                        r += word_at(code, r, "noexcept") ? 8 : 5;
                        r = skip_space(code, r);
                    }
                    is_def = r < code.size() && code[r] == '{';
                }
            }
        } else if (q < code.size() && (code[q] == '=' || code[q] == '[' || code[q] == '{') &&
                   !(q + 1 < code.size() && code[q] == '=' && code[q + 1] == '=')) {
            is_def = true;
        }
        if (is_def) out.emplace_back(w);
        i = e - 1;
    }
    return out;
}

/// Every identifier in blanked `code` (views into it).
inline std::unordered_set<std::string_view> identifiers(std::string_view code) {
    std::unordered_set<std::string_view> out;
    for (std::size_t i = 0; i < code.size(); ++i) {
        if (!is_ident_start(code[i]) || (i > 0 && is_ident_char(code[i - 1]))) continue;
        std::size_t e = i;
        while (e < code.size() && is_ident_char(code[e])) ++e;
        out.insert(code.substr(i, e - i));
        i = e - 1;
    }
    return out;
}

/// The value of a constant integer expression in blanked code: integer literals (decimal, hex,
/// octal, binary, digit separators, u/l suffixes), unary + and -, + - * / % << >> and
/// parentheses. Anything else (a name, a cast, a float) makes it not a constant: nullopt.
/// Values are kept within +-2^62, so nothing here overflows.
inline std::optional<long long> constant_index(std::string_view e) {
    std::size_t i = 0;
    struct parser {
        std::string_view e;
        std::size_t& i;
        int depth = 0;
        void ws() { i = skip_space(e, i); }
        std::optional<long long> literal() {
            ws();
            if (i >= e.size() || !(e[i] >= '0' && e[i] <= '9')) return std::nullopt;
            int base = 10;
            if (e[i] == '0' && i + 1 < e.size() && (e[i + 1] == 'x' || e[i + 1] == 'X')) base = 16, i += 2;
            else if (e[i] == '0' && i + 1 < e.size() && (e[i + 1] == 'b' || e[i + 1] == 'B')) base = 2, i += 2;
            else if (e[i] == '0') base = 8;
            long long v = 0;
            bool any = base == 8; // "0" alone is a literal
            for (; i < e.size(); ++i) {
                const char c = e[i];
                if (c == '\'') continue;
                int d = -1;
                if (c >= '0' && c <= '9') d = c - '0';
                else if (base == 16 && c >= 'a' && c <= 'f') d = c - 'a' + 10;
                else if (base == 16 && c >= 'A' && c <= 'F') d = c - 'A' + 10;
                if (d < 0 || d >= base) break;
                v = v * base + d;
                any = true;
                if (v >= (1LL << 62)) return std::nullopt;
            }
            while (i < e.size() && (e[i] == 'u' || e[i] == 'U' || e[i] == 'l' || e[i] == 'L')) ++i;
            if (!any || (i < e.size() && (is_ident_char(e[i]) || e[i] == '.'))) return std::nullopt; // 1.5, 1e3, 2f
            return v;
        }
        std::optional<long long> unary() {
            ws();
            if (i < e.size() && (e[i] == '-' || e[i] == '+')) {
                const bool neg = e[i] == '-';
                ++i;
                if (i < e.size() && (e[i] == '-' || e[i] == '+')) return std::nullopt; // -- / ++
                auto v = unary();
                if (!v) return v;
                return neg ? -*v : *v;
            }
            if (i < e.size() && e[i] == '(') {
                if (++depth > 32) return std::nullopt;
                ++i;
                auto v = sum();
                ws();
                if (!v || i >= e.size() || e[i] != ')') return std::nullopt;
                ++i;
                --depth;
                return v;
            }
            return literal();
        }
        std::optional<long long> product() {
            auto v = unary();
            for (;;) {
                ws();
                if (!v || i >= e.size() || (e[i] != '*' && e[i] != '/' && e[i] != '%')) return v;
                const char op = e[i++];
                auto r = unary();
                if (!r) return r;
                if (op == '*') {
                    if (*r != 0 && (std::abs(*v) >= (1LL << 62) / std::abs(*r))) return std::nullopt;
                    v = *v * *r;
                } else {
                    if (*r == 0) return std::nullopt;
                    v = op == '/' ? *v / *r : *v % *r;
                }
            }
        }
        std::optional<long long> sum() {
            auto v = product();
            for (;;) {
                ws();
                if (!v || i >= e.size() || (e[i] != '+' && e[i] != '-')) return v;
                const char op = e[i++];
                auto r = product();
                if (!r) return r;
                v = op == '+' ? *v + *r : *v - *r;
                if (*v <= -(1LL << 62) || *v >= (1LL << 62)) return std::nullopt;
            }
        }
        std::optional<long long> shift() {
            auto v = sum();
            for (;;) {
                ws();
                if (!v || i + 1 >= e.size() || !((e[i] == '<' && e[i + 1] == '<') || (e[i] == '>' && e[i + 1] == '>'))) return v;
                const bool left = e[i] == '<';
                i += 2;
                auto r = sum();
                if (!r || *r < 0 || *r > 61) return std::nullopt;
                if (left) {
                    if (std::abs(*v) >= (1LL << (62 - *r))) return std::nullopt;
                    v = *v * (1LL << *r);
                } else {
                    v = *v >> *r;
                }
            }
        }
    };
    parser ps{e, i};
    auto v = ps.shift();
    i = skip_space(e, i);
    if (!v || i != e.size()) return std::nullopt;
    return v;
}

/// The names of the parameters of the definition of `name` in blanked code (empty strings for
/// unnamed ones), or nothing when there is no definition.
inline std::vector<std::string> parameter_names(std::string_view code, std::string_view name) {
    std::vector<std::string> out;
    const std::size_t p = find_definition(code, name);
    if (p == std::string_view::npos) return out;
    const std::size_t open = skip_space(code, p + name.size());
    const std::size_t close = match_paren(code, open);
    if (close == std::string_view::npos) return out;
    int depth = 0;
    std::size_t b = open + 1;
    auto take = [&](std::size_t e) {
        std::string_view prm = code.substr(b, e - b);
        // Drop a trailing array declarator (`const float obs_buf[]`) and a default argument.
        if (const auto eq = prm.find('='); eq != std::string_view::npos) prm = prm.substr(0, eq);
        while (!prm.empty() && is_space(prm.back())) prm.remove_suffix(1);
        if (!prm.empty() && prm.back() == ']') {
            const auto lb = prm.rfind('[');
            prm = lb == std::string_view::npos ? std::string_view() : prm.substr(0, lb);
            while (!prm.empty() && is_space(prm.back())) prm.remove_suffix(1);
        }
        std::size_t s = prm.size();
        while (s > 0 && is_ident_char(prm[s - 1])) --s;
        const std::string_view id = prm.substr(s);
        // A lone word is a type without a name (`float`), not a name.
        const bool named = !id.empty() && is_ident_start(id[0]) && skip_space(prm, 0) < s;
        out.emplace_back(named ? std::string(id) : std::string());
    };
    for (std::size_t k = open + 1; k + 1 < close; ++k) {
        const char ch = code[k];
        if (ch == '(' || ch == '<' || ch == '[' || ch == '{') ++depth;
        else if (ch == ')' || ch == '>' || ch == ']' || ch == '}') --depth;
        else if (ch == ',' && depth == 0) {
            take(k);
            b = k + 1;
        }
    }
    take(close - 1);
    return out;
}

/// The first read through `array` (a parameter name in blanked code) at a constant index
/// outside [0, size): `array[K]`, `*(array + K)`, or a pointer `array + K` / `array - K` that
/// lies outside the array (past its end + 1, or before its start). Returns the offset of the
/// use and K, or npos.
inline std::pair<std::size_t, long long> constant_out_of_bounds(std::string_view code, std::string_view array, long long size) {
    if (array.empty()) return {std::string_view::npos, 0};
    for (std::size_t p = code.find(array); p != std::string_view::npos; p = code.find(array, p + 1)) {
        if (!word_at(code, p, array)) continue;
        // a member (x.obs_buf, p->obs_buf) or a qualified name is another variable
        std::size_t before = p;
        while (before > 0 && is_space(code[before - 1])) --before;
        if (before > 0 && (code[before - 1] == '.' || (before > 1 && code[before - 1] == '>' && code[before - 2] == '-') ||
                           code[before - 1] == ':'))
            continue;
        const std::size_t q = skip_space(code, p + array.size());
        if (q >= code.size()) break;
        if (code[q] == '[') {
            const std::size_t e = match_paren(code, q, '[', ']', 512);
            if (e == std::string_view::npos) continue;
            const auto k = constant_index(code.substr(q + 1, e - q - 2));
            if (k && (*k < 0 || *k >= size)) return {p, *k};
        } else if (code[q] == '+' || code[q] == '-') {
            if (q + 1 < code.size() && (code[q + 1] == '+' || code[q + 1] == '-' || code[q + 1] == '=')) continue;
            // The offset runs to the end of the enclosing operand: ) , ; ] or another + -.
            std::size_t e = q + 1;
            int depth = 0;
            while (e < code.size() && e - q < 512) {
                const char ch = code[e];
                if (ch == '(' || ch == '[') ++depth;
                else if (ch == ')' || ch == ']') {
                    if (depth == 0) break;
                    --depth;
                } else if (depth == 0 && (ch == ',' || ch == ';' || ch == '+' || ch == '-' || ch == '<' || ch == '>' ||
                                          ch == '?' || ch == ':' || ch == '=' || ch == '{' || ch == '}'))
                    break;
                ++e;
            }
            const auto off = constant_index(code.substr(q + 1, e - q - 1));
            if (!off) continue;
            const long long k = code[q] == '+' ? *off : -*off;
            // Dereferenced right here: *(obs_buf + K) reads element K.
            std::size_t open = before;
            bool deref = false;
            if (open > 0 && code[open - 1] == '(') {
                std::size_t s = open - 1;
                while (s > 0 && is_space(code[s - 1])) --s;
                deref = s > 0 && code[s - 1] == '*' && e < code.size() && code[e] == ')';
            }
            if (deref ? (k < 0 || k >= size) : (k < 0 || k > size)) return {p, k};
        }
    }
    return {std::string_view::npos, 0};
}

} // namespace detail

/// Reads at constant indices outside the observation (or the action) in the model's function:
/// `obs_buf[4]` on a task with NUM_OBS = 4 reads the next observation's numbers in a batch,
/// which no probe of one observation at a time would show as an error. `obs_dim` /
/// `act_dim` <= 0 skip the check.
inline diagnostic check_constant_indices(std::string_view source, const contract& c, int obs_dim, int act_dim = 0) {
    if (obs_dim <= 0 && act_dim <= 0) return {};
    const auto sp = detail::splice_lines(source);
    const std::string code = detail::blank_comments_and_literals(sp.text);
    const auto params = detail::parameter_names(code, c.function_name);
    struct array {
        std::size_t param;
        int size;
        const char* what;
        const char* count_name;
    };
    const array arrays[] = {{0, obs_dim, "observation", "NUM_OBS"}, {1, c.takes_action ? act_dim : 0, "action", "NUM_ACTIONS"}};
    for (const auto& a : arrays) {
        if (a.size <= 0 || a.param >= params.size() || params[a.param].empty()) continue;
        const std::string& name = params[a.param];
        const auto [at, k] = detail::constant_out_of_bounds(code, name, a.size);
        if (at == std::string::npos) continue;
        const int line = at < sp.line.size() ? sp.line[at] : 1;
        const std::string range = name + " has " + a.count_name + " = " + std::to_string(a.size) + " floats, " + name + "[0] .. " +
                                  name + "[" + std::to_string(a.size - 1) + "]";
        return make_diagnostic("elemental.compile.out_of_bounds",
                               "line " + std::to_string(line) + ": " + name + "[" + std::to_string(k) + "] reads " +
                                   (k < 0 ? "before the start" : "past the end") + " of the " + a.what + ": " + range +
                                   ". Out of range it reads another " + a.what +
                                   "'s numbers (or crashes); use an index from the layout above.");
    }
    return {};
}

/// How many times the model's function calls its output object (`f("name") = ...`), counted in
/// the text: a function whose text defines outputs but that returned none stopped early.
inline int output_calls(std::string_view source, const contract& c) {
    const std::string code = detail::blank_comments_and_literals(detail::splice_lines(source).text);
    const auto params = detail::parameter_names(code, c.function_name);
    if (params.empty() || params.back().empty()) return 0;
    const std::string& f = params.back();
    int n = 0;
    for (std::size_t p = code.find(f); p != std::string::npos; p = code.find(f, p + 1)) {
        if (!detail::word_at(code, p, f)) continue;
        const std::size_t q = detail::skip_space(code, p + f.size());
        n += q < code.size() && code[q] == '(';
    }
    return n;
}

/// The headers model code may include (DESIGN.md).
inline const std::vector<std::string>& allowed_includes() {
    static const std::vector<std::string> v = {"cmath", "algorithm", "array", "limits", "elemental/feature_api.hpp"};
    return v;
}

/// Checks `source` against the contract before compiling it: every `#include` names an allowed
/// header; no preprocessor tricks (`#pragma`, `_Pragma`, token pasting, computed includes,
/// `#include_next`, `#line`); no `asm`, `extern` declarations (libc by the back door),
/// `__attribute__`/`[[gnu::...]]` (constructors run at load), compiler builtins, `thread_local`
/// or module imports; with `obs_dim` (and, for the reward contract, `act_dim`) > 0, no read at a
/// constant index outside the observation or the action (check_constant_indices). Returns an
/// empty diagnostic when the source passes.
inline diagnostic check_source(std::string_view source, const contract& c = feature_contract(), int obs_dim = 0,
                               int act_dim = 0) {
    const auto sp = detail::splice_lines(source);
    const std::string code = detail::blank_comments_and_literals(sp.text);
    auto line_of = [&](std::size_t i) { return i < sp.line.size() ? sp.line[i] : (sp.line.empty() ? 1 : sp.line.back()); };
    auto at = [&](std::size_t i) { return "line " + std::to_string(line_of(i)) + ": "; };
    std::string allowed;
    for (const auto& h : allowed_includes()) allowed += (allowed.empty() ? "<" : ", <") + h + ">";
    const std::string rules = " The contract allows only " + allowed + "; no I/O, threads or state.";

    // Preprocessor directives: at the start of a line, '#' or the digraph "%:".
    std::size_t line_start = 0;
    while (line_start < code.size()) {
        std::size_t line_end = code.find('\n', line_start);
        if (line_end == std::string::npos) line_end = code.size();
        std::size_t i = detail::skip_space(std::string_view(code).substr(0, line_end), line_start);
        bool hash = false;
        if (i < line_end && code[i] == '#') {
            hash = true;
            ++i;
        } else if (i + 1 < line_end && code[i] == '%' && code[i + 1] == ':') {
            hash = true;
            i += 2;
        }
        if (hash) {
            while (i < line_end && (code[i] == ' ' || code[i] == '\t')) ++i;
            std::size_t e = i;
            while (e < line_end && detail::is_ident_char(code[e])) ++e;
            const std::string_view dir = std::string_view(code).substr(i, e - i);
            if (dir == "include") {
                // The header name sits in the *unblanked* text ("..." was blanked as a string).
                const std::string_view raw = std::string_view(sp.text).substr(e, line_end - e);
                std::size_t a = 0;
                while (a < raw.size() && (raw[a] == ' ' || raw[a] == '\t')) ++a;
                std::string header;
                bool ok_form = false;
                if (a < raw.size() && (raw[a] == '<' || raw[a] == '"')) {
                    const char close = raw[a] == '<' ? '>' : '"';
                    const std::size_t b = raw.find(close, a + 1);
                    if (b != std::string_view::npos) {
                        header = std::string(raw.substr(a + 1, b - a - 1));
                        ok_form = true;
                    }
                }
                if (!ok_form)
                    return make_diagnostic("elemental.compile.include",
                                           at(i) + "#include" + std::string(raw) +
                                               " is not a plain <header>; computed includes are not allowed." + rules);
                bool allowed_one = false;
                for (const auto& h : allowed_includes()) allowed_one = allowed_one || header == h;
                if (!allowed_one)
                    return make_diagnostic("elemental.compile.include",
                                           at(i) + "#include <" + header + "> is outside the allowed set." + rules);
            } else if (dir == "pragma" || dir == "include_next" || dir == "import" || dir == "line" || dir == "embed" ||
                       dir == "ident" || dir == "assert") {
                return make_diagnostic("elemental.compile.forbidden", at(i) + "#" + std::string(dir) +
                                                                          " is not allowed in a " +
                                                                          std::string(c.output_noun) + " function." + rules);
            }
        }
        line_start = line_end + 1;
    }

    // Forbidden tokens anywhere in the code.
    struct rule {
        std::string_view token;
        std::string_view why;
    };
    static constexpr std::array<rule, 11> words = {{
        {"asm", "inline assembly"},
        {"__asm__", "inline assembly"},
        {"__asm", "inline assembly"},
        {"extern", "extern declarations (library functions are reached only through the allowed headers)"},
        {"__attribute__", "attributes (a constructor would run when the module loads)"},
        {"__declspec", "attributes"},
        {"_Pragma", "pragmas"},
        {"thread_local", "thread-local state"},
        {"__thread", "thread-local state"},
        {"import", "module imports"},
        {"module", "module declarations"},
    }};
    for (std::size_t i = 0; i < code.size(); ++i) {
        if (code[i] == '#' && i + 1 < code.size() && code[i + 1] == '#')
            return make_diagnostic("elemental.compile.forbidden", at(i) + "token pasting (##) is not allowed." + rules);
        if (code[i] == '[' && i + 1 < code.size() && code[i + 1] == '[') {
            const std::size_t j = detail::skip_space(code, i + 2);
            if (code.compare(j, 3, "gnu") == 0 || code.compare(j, 5, "using") == 0)
                return make_diagnostic("elemental.compile.forbidden",
                                       at(i) + "[[gnu::...]] attributes are not allowed (a constructor would run "
                                               "when the module loads)." +
                                           rules);
        }
        if (!detail::is_ident_start(code[i]) || (i > 0 && detail::is_ident_char(code[i - 1]))) continue;
        std::size_t e = i;
        while (e < code.size() && detail::is_ident_char(code[e])) ++e;
        const std::string_view w = std::string_view(code).substr(i, e - i);
        if (w.substr(0, 10) == "__builtin_" || w.substr(0, 7) == "__sync_" || w.substr(0, 9) == "__atomic_")
            return make_diagnostic("elemental.compile.forbidden",
                                   at(i) + std::string(w) + " is a compiler builtin; use the functions of <cmath> and <algorithm>." +
                                       rules);
        for (const auto& r : words)
            if (w == r.token) {
                // `import` / `module` are contextual: only a statement that starts with them.
                if (r.token == "import" || r.token == "module") {
                    std::size_t b = i;
                    while (b > 0 && (code[b - 1] == ' ' || code[b - 1] == '\t')) --b;
                    const bool starts = b == 0 || code[b - 1] == '\n' || code[b - 1] == ';' || code[b - 1] == '}';
                    const std::size_t nx = detail::skip_space(code, e);
                    const bool looks = nx < code.size() && (code[nx] == '<' || code[nx] == ';' ||
                                                            detail::is_ident_start(code[nx]));
                    if (!starts || !looks) continue;
                }
                return make_diagnostic("elemental.compile.forbidden",
                                       at(i) + "`" + std::string(w) + "` is not allowed: no " + std::string(r.why) + "." + rules);
            }
        i = e - 1;
    }
    return check_constant_indices(source, c, obs_dim, act_dim);
}

} // namespace elemental
