// The compiler driver and its content-addressed cache: cold build and hit, what the key covers,
// the cache location rules, two processes compiling the same source at once (fork), trimmed
// compiler output without host paths, timeouts, a missing compiler, a damaged cache entry.
// Every test works inside a temporary XDG_CACHE_HOME that is removed at exit.
#include <elemental/features/build.hpp>
#include <elemental/features/compiler.hpp>
#include <elemental/util/sha256.hpp>
#include <tasks/cartpole/features.hpp>

#include <doctest/doctest.h>

#include "temp_cache.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

using namespace elemental;
namespace fs = std::filesystem;

namespace {

using elemental::test::the_cache;

std::string cartpole_source() { return tasks::cartpole_features::source(); }

std::size_t count_entries(const fs::path& p) {
    std::error_code ec;
    if (!fs::exists(p, ec)) return 0;
    return static_cast<std::size_t>(std::distance(fs::directory_iterator(p), fs::directory_iterator()));
}

bool no_children_left() { return ::waitpid(-1, nullptr, WNOHANG) == -1 && errno == ECHILD; }

} // namespace

TEST_CASE("sha256 matches the FIPS 180-2 test vector, framed fields do not collide") {
    CHECK(sha256_hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    CHECK(sha256().field("ab").field("c").hex() != sha256().field("a").field("bc").hex());
}

TEST_CASE("the cache lives in $XDG_CACHE_HOME/elemental, else ~/.cache/elemental") {
    CHECK(module_cache_dir() == fs::path(the_cache.dir) / "elemental");
    CHECK(module_cache_dir("/somewhere/else") == fs::path("/somewhere/else"));
    const std::string xdg = std::getenv("XDG_CACHE_HOME");
    const char* home = std::getenv("HOME");
    const std::string old_home = home != nullptr ? home : "";
    ::unsetenv("XDG_CACHE_HOME");
    ::setenv("HOME", "/home/someone", 1);
    CHECK(module_cache_dir() == fs::path("/home/someone/.cache/elemental"));
    ::setenv("XDG_CACHE_HOME", "relative/path", 1); // not absolute: ignored, as the XDG spec says
    CHECK(module_cache_dir() == fs::path("/home/someone/.cache/elemental"));
    ::setenv("XDG_CACHE_HOME", xdg.c_str(), 1);
    if (home != nullptr) ::setenv("HOME", old_home.c_str(), 1);
    else ::unsetenv("HOME");
}

TEST_CASE("cold compile, then a cache hit with the same key, the layout of the cache") {
    const jit_compiler jit;
    const auto cold = jit.compile(feature_contract(), cartpole_source(), 4);
    REQUIRE(cold.ok());
    CHECK(cold.key.size() == 64);
    MESSAGE("cold compile (first in this cache, incl. the precompiled header): " << cold.seconds << " s");
    const auto hit = jit.compile(feature_contract(), cartpole_source(), 4);
    REQUIRE(hit.ok());
    CHECK(hit.cache_hit);
    CHECK_FALSE(cold.cache_hit);
    CHECK(hit.key == cold.key);
    CHECK(hit.module_path == cold.module_path);
    MESSAGE("cache hit: " << hit.seconds * 1e3 << " ms");
    const fs::path root = jit.cache_dir();
    CHECK(root == fs::path(the_cache.dir) / "elemental");
    CHECK(fs::exists(root / "modules" / (cold.key + ".so")));
    CHECK(fs::exists(root / "modules" / (cold.key + ".cpp")));
    CHECK(count_entries(root / "tmp") == 0);
    CHECK(count_entries(root / "compilers") == 1); // the identity, remembered for the next process
    // The private include directory holds the API header (and its PCH) only.
    REQUIRE(count_entries(root / "include") == 1);
    const auto inc = fs::directory_iterator(root / "include")->path() / "elemental";
    CHECK(fs::exists(inc / "feature_api.hpp"));
    CHECK(fs::exists(inc / "feature_api.hpp.gch"));
    CHECK(count_entries(inc) == 2);
}

TEST_CASE("the key covers the source, the observation size, the flags and the contract") {
    const jit_compiler jit;
    jit_options o;
    o.march_native = false;
    const jit_compiler generic(o);
    const std::string src = cartpole_source();
    const std::string tu4 = generate_translation_unit(feature_contract(), src, 4, 0);
    const auto k = jit.module_key(tu4);
    CHECK(k == jit.module_key(tu4));
    CHECK(k != jit.module_key(generate_translation_unit(feature_contract(), src + " ", 4, 0)));
    CHECK(k != jit.module_key(generate_translation_unit(feature_contract(), src, 5, 0)));
    CHECK(k != generic.module_key(tu4));
    CHECK(jit.compiler_identity().find("g++") != std::string::npos);
    if (jit.options().march_native) CHECK(jit.compiler_identity().find("-march=") != std::string::npos);
}

TEST_CASE("two processes compiling the same source at once leave one complete module (fork)") {
    // (Inside this program's temporary cache, so a failed REQUIRE leaves nothing behind.)
    const std::string dir = (fs::path(the_cache.dir) / "race").string();
    jit_options o;
    o.cache_dir = dir;
    const std::string src = cartpole_source() + "// race ";
    for (int round = 0; round < 2; ++round) {
        std::vector<pid_t> kids;
        for (int c = 0; c < 2; ++c) {
            const pid_t pid = ::fork();
            REQUIRE(pid >= 0);
            if (pid == 0) {
                int code = 1;
                try {
                    const jit_compiler jit(o);
                    code = jit.compile(feature_contract(), src + std::to_string(round), 4).ok() ? 0 : 1;
                } catch (...) {
                    code = 2;
                }
                ::_exit(code);
            }
            kids.push_back(pid);
        }
        for (const pid_t k : kids) {
            int st = 0;
            REQUIRE(::waitpid(k, &st, 0) == k);
            CHECK(WIFEXITED(st));
            CHECK(WEXITSTATUS(st) == 0);
        }
        // Both saw (or made) the same complete module: it loads and computes.
        const jit_compiler jit(o);
        const auto r = jit.compile(feature_contract(), src + std::to_string(round), 4);
        REQUIRE(r.ok());
        CHECK(r.cache_hit);
        feature_module m(r.module_path, 4, tasks::cartpole_features().names());
        Eigen::MatrixXf obs = Eigen::MatrixXf::Constant(4, 3, 0.1f), out;
        m.compute(obs, out);
        CHECK(out.rows() == 4);
        CHECK(count_entries(fs::path(dir) / "tmp") == 0);
    }
    CHECK(count_entries(fs::path(dir) / "modules") == 4); // two rounds x (.so + .cpp)
    CHECK(no_children_left());
}

TEST_CASE("compiler output is trimmed: first errors with their source lines, no include chains, no host paths") {
    const std::string raw =
        "In file included from /tmp/xyz/elemental_module.cpp:1:\n"
        "/home/me/.cache/elemental/include/ab12/elemental/feature_api.hpp: In instantiation of 'x':\n"
        "feature.cpp: In function 'void compute_feature(const float*, elemental::Features&)':\n"
        "feature.cpp:3:5: error: 'foo' was not declared in this scope\n"
        "    3 |     foo();\n"
        "      |     ^~~\n"
        "/usr/include/c++/12/bits/stl_algo.h:100:3: note: candidate: 'template<class T> T std::max(T, T)'\n"
        "feature.cpp:4:5: error: expected ';' before 'return'\n"
        "feature.cpp:5:5: error: third\n"
        "feature.cpp:6:5: error: fourth, dropped\n"
        "compilation terminated.\n";
    bool wrapper = true;
    const auto t = trim_compiler_output(raw, {"/home/me/.cache/elemental/include/ab12/"}, 3, &wrapper);
    CHECK_FALSE(wrapper);
    CHECK(t.find("feature.cpp:3:5: error: 'foo' was not declared") != std::string::npos);
    CHECK(t.find("    3 |     foo();") != std::string::npos);
    CHECK(t.find("In function 'void compute_feature") != std::string::npos);
    CHECK(t.find("stl_algo.h:100:3: note") != std::string::npos);
    CHECK(t.find("third") != std::string::npos);
    CHECK(t.find("fourth") == std::string::npos);
    CHECK(t.find("In file included") == std::string::npos);
    CHECK(t.find("compilation terminated") == std::string::npos);
    CHECK(t.find("/usr") == std::string::npos);
    CHECK(t.find("/home") == std::string::npos);
    CHECK(t.find("/tmp") == std::string::npos);
    bool w2 = false;
    (void)trim_compiler_output("elemental_wrapper.cpp:3:31: error: 'compute_feature' was not declared\n", {}, 3, &w2);
    CHECK(w2);
}

TEST_CASE("a real compile error: tag, the model's line number, no host path") {
    const jit_compiler jit;
    const std::string src = "#include <cmath>\nvoid compute_feature(const float* obs_buf, elemental::Features& f) {\n"
                            "    f(\"a\") = undefined_name * 2.0f;\n}\n";
    const auto r = jit.compile(feature_contract(), src, 4);
    REQUIRE_FALSE(r.ok());
    CHECK(r.diag.tag == "elemental.compile.error");
    CHECK(r.diag.text.find("feature.cpp:3:") != std::string::npos);
    CHECK(r.diag.text.find("undefined_name") != std::string::npos);
    CHECK(r.diag.text.find(the_cache.dir) == std::string::npos);
    CHECK(r.diag.text.find("/tmp") == std::string::npos);
    CHECK(r.diag.text.find("/usr") == std::string::npos);
    MESSAGE(r.diag.str());
    CHECK(count_entries(jit.cache_dir() / "tmp") == 0);
}

TEST_CASE("a declared but undefined helper is a link error, not a load error later") {
    const jit_compiler jit;
    const auto r = jit.compile(feature_contract(),
                               "float helper(float);\nvoid compute_feature(const float* o, elemental::Features& f) { f(\"a\") = helper(o[0]); }\n",
                               4);
    REQUIRE_FALSE(r.ok());
    CHECK(r.diag.tag == "elemental.compile.error");
    CHECK(r.diag.text.find("undefined reference") != std::string::npos);
    CHECK(r.diag.text.find("helper") != std::string::npos);
}

TEST_CASE("missing function or wrong signature: compile.signature with the expected signature") {
    const jit_compiler jit;
    for (const std::string src : {
             "void compute_features(const float* o, elemental::Features& f) { f(\"a\") = o[0]; }\n",
             "float compute_feature(const float* o, elemental::Features& f) { f(\"a\") = o[0]; return 0; }\n",
             "void compute_feature(float* o, elemental::Features& f) { f(\"a\") = o[0]; }\n",
             "namespace mine { void compute_feature(const float* o, elemental::Features& f) { f(\"a\") = o[0]; } }\n",
             "void compute_feature(const float* o, float* out) { out[0] = o[0]; }\n",
         }) {
        CAPTURE(src);
        const auto r = jit.compile(feature_contract(), src, 4);
        REQUIRE_FALSE(r.ok());
        CHECK(r.diag.tag == "elemental.compile.signature");
        CHECK(r.diag.text.find("void compute_feature(const float* obs_buf, elemental::Features& f)") != std::string::npos);
    }
}

TEST_CASE("the compiler is killed at its timeout and leaves nothing behind") {
    jit_options o;
    o.compile_timeout_seconds = 0.02;
    const jit_compiler jit(o);
    (void)jit.compiler_identity(); // (the identity query has its own generous timeout)
    const auto r = jit.compile(feature_contract(), cartpole_source() + "// timeout\n", 4);
    REQUIRE_FALSE(r.ok());
    CHECK(r.diag.tag == "elemental.compile.timeout");
    CHECK(count_entries(jit.cache_dir() / "tmp") == 0);
    CHECK_FALSE(fs::exists(jit.cache_dir() / "modules" / (r.key + ".so")));
    CHECK(no_children_left());
}

TEST_CASE("the compiler runs with TMPDIR in its scratch directory and the C locale") {
    // (So the driver's intermediate object, and any file of a killed compiler, is removed with
    // the scratch directory instead of staying in /tmp.)
    const auto r = run_process({"sh", "-c", "echo $TMPDIR $LC_ALL"}, {}, 10, 1 << 20, {"TMPDIR=/some/scratch"});
    CHECK(r.ok());
    CHECK(r.output == "/some/scratch C\n");
}

TEST_CASE("a missing compiler throws (re-prompting cannot fix it)") {
    jit_options o;
    o.compiler = "/nonexistent/bin/g++";
    const jit_compiler jit(o);
    try {
        (void)jit.compile(feature_contract(), cartpole_source(), 4);
        FAIL("expected compile_error");
    } catch (const compile_error& e) {
        CHECK(e.tag() == "elemental.compile.no_compiler");
    }
}

TEST_CASE("a damaged cache entry is detected by the probe and rebuilt") {
    const jit_compiler jit;
    const std::string reply = "```cpp\n" + cartpole_source() + "// damaged\n```";
    task_spec spec;
    spec.obs_dim = 4;
    Eigen::MatrixXf obs = Eigen::MatrixXf::Constant(4, 8, 0.05f);
    auto first = build_features(jit, reply, spec, obs);
    REQUIRE(first.ok());
    // Unload it first: while a process has a module loaded, dlopen of the same path returns the
    // loaded copy without reading the file.
    first.module.reset();
    write_file_atomic(jit.cache_dir() / "modules" / (first.key + ".so"), "not an ELF file");
    auto again = build_features(jit, reply, spec, obs);
    CHECK(again.ok());
    CHECK(again.key == first.key);
    CHECK_FALSE(again.cache_hit); // rebuilt
}

TEST_CASE("jit options from JSON, with ranges and unknown keys rejected") {
    const auto o = jit_options::from_json(json{{"compiler", "g++-12"}, {"march_native", false}, {"probe_wall_seconds", 2.5}});
    CHECK(o.compiler == "g++-12");
    CHECK_FALSE(o.march_native);
    CHECK(o.probe.wall_seconds == 2.5);
    CHECK_THROWS_AS(jit_options::from_json(json{{"probe_cpu_seconds", 0}}), config_error);
    CHECK_THROWS_AS(jit_options::from_json(json{{"compilr", "x"}}), config_error);
}
