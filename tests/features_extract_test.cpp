// Code extraction from model replies (every reply shape the extractor documents), the source
// checks that run before the compiler, and a fixed-seed randomised fuzz of both.
#include <elemental/features/extract.hpp>
#include <elemental/features/source_scan.hpp>

#include <doctest/doctest.h>

#include <random>
#include <string>
#include <vector>

using namespace elemental;

namespace {

const std::string fn_a = "void compute_feature(const float* obs_buf, elemental::Features& f) {\n"
                         "    f(\"a\") = obs_buf[0];\n}\n";
const std::string fn_b = "void compute_feature(const float* obs_buf, elemental::Features& f) {\n"
                         "    f(\"b\") = obs_buf[1];\n}\n";
const std::string inc = "#include <elemental/feature_api.hpp>\n#include <cmath>\n";

bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

} // namespace

TEST_CASE("one ```cpp block with prose around it") {
    const auto r = extract_code("Here are the features.\n\n```cpp\n" + inc + fn_a + "```\n\nThey measure x.");
    REQUIRE(r.ok());
    CHECK(r.source == inc + fn_a);
    CHECK(r.note == "block 1 of 1");
}

TEST_CASE("fence spellings: c++, unlabelled, tildes, four backticks, info attributes, pandoc, upper case") {
    for (const std::string open : {"```c++", "```", "~~~cpp", "````cpp", "```cpp title=\"features.cpp\"", "``` {.cpp}",
                                   "```CPP", "```cpp20", "```cxx", "```C"}) {
        const std::string close = open.substr(0, open.find_first_not_of(open[0]));
        CAPTURE(open);
        const auto r = extract_code("Text\n" + open + "\n" + fn_a + close + "\nmore text");
        REQUIRE(r.ok());
        CHECK(r.source == fn_a);
    }
}

TEST_CASE("a four-backtick block may contain a three-backtick line") {
    const auto r = extract_code("````cpp\n// example: ```\n" + fn_a + "````\n");
    REQUIRE(r.ok());
    CHECK(contains(r.source, "// example: ```"));
    CHECK(contains(r.source, "f(\"a\")"));
}

TEST_CASE("several blocks: the C++ one that defines the function is chosen over other languages") {
    const auto r = extract_code("Install:\n```bash\nsudo apt install g++\n```\nThen:\n```cpp\n" + fn_a +
                                "```\nOutput:\n```text\na = 0.1\n```\n");
    REQUIRE(r.ok());
    CHECK(r.source == fn_a);
    CHECK(r.note == "block 2 of 3");
}

TEST_CASE("two blocks that both define the function: the last (the revision) wins") {
    const auto r = extract_code("First try:\n```cpp\n" + fn_a + "```\nBetter:\n```cpp\n" + fn_b + "```\n");
    REQUIRE(r.ok());
    CHECK(r.source == fn_b);
}

TEST_CASE("a helper block that the function uses is prepended, an unrelated block is not") {
    const std::string helper = "inline float speed(const float* o) { return std::abs(o[1]); }\n"
                               "constexpr float scale = 0.5f;\n";
    const std::string unrelated = "float unused_helper(float x) { return x; }\n";
    const std::string main = "void compute_feature(const float* obs_buf, elemental::Features& f) {\n"
                             "    f(\"speed\") = speed(obs_buf) * scale;\n}\n";
    const auto r = extract_code("Helper:\n```cpp\n" + helper + "```\nUnrelated:\n```cpp\n" + unrelated + "```\nMain:\n```cpp\n" +
                                main + "```\n");
    REQUIRE(r.ok());
    CHECK(r.source == helper + main);
    CHECK(r.note == "blocks 1+3 of 3");
}

TEST_CASE("a helper the chosen block defines itself is not taken from an earlier block") {
    const std::string old_helper = "inline float speed(const float* o) { return o[1]; }\n";
    const std::string main = "inline float speed(const float* o) { return std::abs(o[1]); }\n"
                             "void compute_feature(const float* obs_buf, elemental::Features& f) { f(\"s\") = speed(obs_buf); }\n";
    const auto r = extract_code("```cpp\n" + old_helper + "```\n```cpp\n" + main + "```\n");
    REQUIRE(r.ok());
    CHECK(r.source == main);
}

TEST_CASE("the function anywhere in a block, with helpers and comments around it") {
    const std::string block = inc + "// helpers first\nstatic float sq(float x) { return x * x; }\n" + fn_a +
                              "// and a trailing helper\nstatic float unused(float x) { return x; }\n";
    const auto r = extract_code("```cpp\n" + block + "```");
    REQUIRE(r.ok());
    CHECK(r.source == block);
}

TEST_CASE("a declaration or a mention in a comment is not a definition") {
    const std::string decl = "void compute_feature(const float* obs_buf, elemental::Features& f);\n"
                             "// compute_feature(obs, f) { is called by the host }\n";
    const auto r = extract_code("```cpp\n" + decl + "```\nand\n```cpp\n" + fn_a + "```\n```cpp\n" + decl + "```\n");
    REQUIRE(r.ok());
    CHECK(r.source == fn_a);
    CHECK(r.note == "block 2 of 3");
}

TEST_CASE("no code block at all: a clear diagnostic") {
    const auto r = extract_code("I would compute the pole angle squared and the cart speed.");
    CHECK_FALSE(r.ok());
    CHECK(r.diag.tag == "elemental.extract.no_code_block");
    CHECK(contains(r.diag.text, "```cpp"));
    CHECK(contains(r.diag.text, "compute_feature"));
    CHECK(extract_code("").diag.tag == "elemental.extract.no_code_block");
}

TEST_CASE("prose around unfenced code is refused, bare source (a .cpp file) is taken whole") {
    const auto prose = extract_code("Sure! Here it is:\n" + fn_a + "Hope that helps.");
    CHECK(prose.diag.tag == "elemental.extract.no_code_block");
    const auto bare = extract_code(inc + fn_a);
    REQUIRE(bare.ok());
    CHECK(bare.source == inc + fn_a);
    CHECK(bare.note == "bare source (no fenced block)");
    const auto bare_comment = extract_code("// features for cartpole\n" + fn_a);
    CHECK(bare_comment.ok());
}

TEST_CASE("the function only in a block of another language") {
    const auto r = extract_code("```python\ndef compute_feature(obs_buf, f) {\n```\n");
    CHECK(r.diag.tag == "elemental.extract.language");
    CHECK(contains(r.diag.text, "python"));
}

TEST_CASE("C++ blocks without the function (wrong name)") {
    const auto r = extract_code("```cpp\nvoid compute_features(const float* o, elemental::Features& f) { f(\"a\") = 1; }\n```\n");
    CHECK(r.diag.tag == "elemental.extract.no_function");
    CHECK(contains(r.diag.text, "void compute_feature(const float* obs_buf, elemental::Features& f)"));
}

TEST_CASE("an unterminated block (a truncated reply) runs to the end") {
    const auto r = extract_code("Here:\n```cpp\n" + fn_a);
    REQUIRE(r.ok());
    CHECK(r.source == fn_a);
    CHECK(contains(r.note, "unterminated"));
}

TEST_CASE("CRLF and CR line endings, a byte-order mark, NUL bytes") {
    std::string crlf = "\xEF\xBB\xBFText\r\n```cpp\r\n";
    for (char c : fn_a) {
        if (c == '\n') crlf += "\r\n";
        else crlf.push_back(c);
    }
    crlf += "```\r\n";
    const auto r = extract_code(crlf);
    REQUIRE(r.ok());
    CHECK(r.source == fn_a);
    std::string cr = "```cpp\r" + fn_a + "```";
    for (auto& c : cr)
        if (c == '\n') c = '\r';
    CHECK(extract_code(cr).source == fn_a);
    CHECK(extract_code(std::string("```cpp\n") + std::string(1, '\0') + fn_a + "```").ok());
}

TEST_CASE("<think> drafts are ignored, the answer after them is used") {
    const auto r = extract_code("<think>\nMaybe:\n```cpp\n" + fn_b + "```\nno, better a.\n</think>\nAnswer:\n```cpp\n" + fn_a +
                                "```\n");
    REQUIRE(r.ok());
    CHECK(r.source == fn_a);
    // An unclosed <think> is kept (it may be all there is).
    CHECK(extract_code("<think>\n```cpp\n" + fn_b + "```\n").source == fn_b);
}

TEST_CASE("a fenced block indented inside a list item") {
    std::string indented;
    for (std::size_t p = 0; p < fn_a.size();) {
        const auto e = fn_a.find('\n', p);
        indented += "   " + fn_a.substr(p, e - p) + "\n";
        p = e + 1;
    }
    const auto r = extract_code("1. The code:\n   ```cpp\n" + indented + "   ```\n2. Done.");
    REQUIRE(r.ok());
    CHECK(r.source == fn_a);
}

TEST_CASE("inline code with triple backticks is not a fence") {
    const auto r = extract_code("Use ```cpp``` fences, like:\n```cpp\n" + fn_a + "```");
    REQUIRE(r.ok());
    CHECK(r.source == fn_a);
}

TEST_CASE("qualifiers between the parameter list and the body, a function-try-block is not a definition we need") {
    const std::string s = "void compute_feature(const float* obs_buf, elemental::Features& f) noexcept\n{\n  f(\"a\") = 1;\n}\n";
    CHECK(extract_code("```cpp\n" + s + "```").source == s);
}

TEST_CASE("a reply larger than the limit is refused") {
    const auto r = extract_code(std::string(max_reply_bytes + 1, 'x'));
    CHECK(r.diag.tag == "elemental.extract.too_large");
}

TEST_CASE("the reward contract's function is found by its own name") {
    const std::string rw = "float compute_reward(const float* obs_buf, const float* action, elemental::RewardTerms& t) {\n"
                           "    t(\"upright\") = obs_buf[2];\n    return t(\"upright\");\n}\n";
    const auto r = extract_code("```cpp\n" + fn_a + "```\n```cpp\n" + rw + "```\n", reward_contract());
    REQUIRE(r.ok());
    CHECK(r.source == rw);
    CHECK(extract_code("```cpp\n" + rw + "```").diag.tag == "elemental.extract.no_function");
}

// ---- source checks ---------------------------------------------------------------------------

TEST_CASE("allowed includes pass, any other include names the header and the line") {
    CHECK(check_source("#include <cmath>\n#include <algorithm>\n#include <array>\n#include <limits>\n"
                       "#include <elemental/feature_api.hpp>\n#include \"elemental/feature_api.hpp\"\n" + fn_a)
              .ok());
    const auto d = check_source(fn_a + "\n#include <iostream>\n");
    CHECK(d.tag == "elemental.compile.include");
    CHECK(contains(d.text, "line 5"));
    CHECK(contains(d.text, "<iostream>"));
    CHECK(contains(d.text, "<cmath>"));
    for (const std::string s : {"  #  include <vector>\n", "%:include <cstdio>\n", "#inc\\\nlude <cstdio>\n",
                                "#include HEADER\n", "#include_next <cmath>\n", "#import <cmath>\n", "#include <cmath.h>\n",
                                "#include \"../secret.h\"\n"}) {
        CAPTURE(s);
        CHECK_FALSE(check_source(s + fn_a).ok());
    }
    CHECK(check_source("#include <vector>\n").tag == "elemental.compile.include");
    CHECK(check_source("#include HEADER\n").tag == "elemental.compile.include");
}

TEST_CASE("comments, strings, raw strings and digit separators do not trigger the checks") {
    CHECK(check_source("// #include <iostream>\n/* extern \"C\" asm\n#include <vector> */\n" + fn_a).ok());
    CHECK(check_source("const char* s = \"extern asm __attribute__ #include <x>\";\n" + fn_a).ok());
    CHECK(check_source("const char* r = R\"x(\n#include <iostream>\n extern )x\";\n" + fn_a).ok());
    CHECK(check_source("constexpr float big = 1'000'000.0f; constexpr char q = '\\'';\n" + fn_a).ok());
    CHECK(check_source("float module_scale = 1, important = 2, external = 3;\n" + fn_a).ok());
    // ... but code after them still is checked.
    CHECK(check_source("constexpr float big = 1'000'000.0f;\nextern \"C\" int puts(const char*);\n").tag ==
          "elemental.compile.forbidden");
}

TEST_CASE("forbidden constructs each get the forbidden tag") {
    for (const std::string s : {
             "extern \"C\" int puts(const char*);\n",
             "void g() { asm(\"nop\"); }\n",
             "void g() { __asm__ volatile(\"\"); }\n",
             "__attribute__((constructor)) void init() {}\n",
             "[[gnu::constructor]] void init() {}\n",
             "void g() { __builtin_printf(\"x\"); }\n",
             "#pragma GCC optimize(\"O0\")\n",
             "_Pragma(\"once\")\n",
             "thread_local float last = 0;\n",
             "#define CAT(a, b) a##b\n",
             "import <iostream>;\n",
             "#line 1 \"x.cpp\"\n",
         }) {
        CAPTURE(s);
        const auto d = check_source(s + fn_a);
        CHECK(d.tag == "elemental.compile.forbidden");
        CHECK(contains(d.text, "line 1"));
    }
}

// ---- fuzz ------------------------------------------------------------------------------------

namespace {

/// Random edits drawn from the syntax the extractor and the lexer care about.
std::string mutate(std::string s, std::mt19937& g) {
    static const std::vector<std::string> dict = {
        "```", "```cpp\n", "```c++\n", "~~~", "````", "\n", "\r\n", "\r", "compute_feature(", "compute_feature", "(", ")",
        "{", "}", "/*", "*/", "//", "\"", "'", "R\"(", ")\"", "R\"abc(", "<think>", "</think>", "#include <", "#include \"",
        "\\\n", std::string(1, '\0'), "\xEF\xBB\xBF", "noexcept", "%:", "##", "extern", "1'0", "u8'", "   ", "\t"};
    const int edits = 1 + static_cast<int>(g() % 8);
    for (int e = 0; e < edits; ++e) {
        const std::size_t pos = s.empty() ? 0 : g() % (s.size() + 1);
        switch (g() % 6) {
        case 0: s.insert(pos, 1, static_cast<char>(g() % 256)); break;
        case 1: s.insert(pos, dict[g() % dict.size()]); break;
        case 2:
            if (!s.empty()) s.erase(pos, 1 + g() % 16);
            break;
        case 3:
            if (!s.empty() && pos < s.size()) s.insert(pos, s.substr(pos, 1 + g() % 64));
            break;
        case 4:
            if (!s.empty()) s.resize(pos);
            break;
        default:
            if (pos < s.size()) s[pos] = dict[g() % dict.size()][0];
        }
        if (s.size() > 16384) s.resize(16384);
    }
    return s;
}

} // namespace

TEST_CASE("fuzz: random replies never crash the extractor or the checks (fixed seed)") {
    const std::uint32_t seed = 20240611;
    MESSAGE("fuzz seed " << seed);
    std::mt19937 g(seed);
    const std::vector<std::string> seeds = {
        "Here:\n```cpp\n" + inc + fn_a + "```\nDone.",
        "```cpp\nstatic float h(float x) { return x; }\n```\n```cpp\n" + fn_b + "```",
        "<think>```cpp\n" + fn_a + "```</think>```c++\n" + fn_b,
        inc + fn_a,
        "const char* r = R\"x(```)x\"; // '\n" + fn_a,
        "",
    };
    int ok = 0, failed = 0;
    for (int it = 0; it < 6000; ++it) {
        std::string s = seeds[static_cast<std::size_t>(it) % seeds.size()];
        const int rounds = 1 + static_cast<int>(g() % 4);
        for (int k = 0; k < rounds; ++k) s = mutate(s, g);
        extracted_code r;
        REQUIRE_NOTHROW(r = extract_code(s));
        if (r.ok()) {
            ++ok;
            REQUIRE(contains(r.source, "compute_feature"));
            diagnostic d;
            REQUIRE_NOTHROW(d = check_source(r.source));
            REQUIRE((d.ok() || d.tag.rfind("elemental.compile.", 0) == 0));
        } else {
            ++failed;
            REQUIRE(r.diag.tag.rfind("elemental.extract.", 0) == 0);
            REQUIRE_FALSE(r.diag.text.empty());
        }
        REQUIRE_NOTHROW((void)check_source(s));
        REQUIRE_NOTHROW((void)check_source(s, reward_contract()));
    }
    MESSAGE("fuzz: " << ok << " extracted, " << failed << " diagnosed");
    CHECK(ok > 100);
    CHECK(failed > 100);
}

TEST_CASE("pathological replies stay linear (they finish, no timing asserted)") {
    const std::size_t n = 900000;
    std::string quotes;
    while (quotes.size() < n) quotes += "1'";
    std::string nested;
    while (nested.size() < n / 2) nested += "compute_feature(";
    nested += std::string(n / 4, ')') + "{";
    std::string fences;
    while (fences.size() < n) fences += "```cpp\ncompute_feature(x) {\n```\n";
    std::string thinks;
    while (thinks.size() < n) thinks += "<think>a</think>";
    std::string idents;
    while (idents.size() < n) idents += "```cpp\nint a" + std::to_string(idents.size()) + " = 1;\n```\n";
    idents += "```cpp\n" + fn_a + "```\n";
    for (const auto* s : {&quotes, &nested, &fences, &thinks, &idents}) {
        CHECK_NOTHROW((void)extract_code(*s));
        CHECK_NOTHROW((void)check_source(*s));
    }
    CHECK(extract_code(idents).ok());
}
