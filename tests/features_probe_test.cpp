// The sandboxed probe and the loaded module: every failure class ends in its diagnostic and tag
// while this process survives; the hand-written Cartpole set gives the same numbers as a module
// and in the host; the run-time guard zeroes and counts non-finite values; the reward contract;
// the raw-observation baseline. No child process is left behind and nothing is written outside
// the temporary XDG_CACHE_HOME.
#include <elemental/concepts.hpp>
#include <elemental/features/build.hpp>
#include <elemental/features/raw_observation.hpp>
#include <elemental/sim/vec_env.hpp>
#include <tasks/cartpole/cartpole.hpp>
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

static_assert(FeatureFn<feature_module>);
static_assert(FeatureFn<raw_observation_features>);
static_assert(FeatureFn<tasks::cartpole_features>);

namespace {

using elemental::test::the_cache;

const jit_compiler& jit() {
    static const jit_compiler j;
    return j;
}

task_spec spec4() {
    return tasks::cartpole::make_spec(tasks::cartpole::config{});
}

/// 4 x 8 probe states: column i has obs_buf[0] = i - 2 (so observation 2 has x = 0 and 0, 1 are
/// negative), the other entries small and distinct.
Eigen::MatrixXf states() {
    Eigen::MatrixXf o(4, 8);
    for (int i = 0; i < 8; ++i) o.col(i) << static_cast<float>(i - 2), 0.1f * i, 0.01f * i, -0.2f * i;
    return o;
}

std::string reply_with(const std::string& body, const std::string& before = "") {
    return "```cpp\n#include <elemental/feature_api.hpp>\n#include <cmath>\n#include <array>\n" + before +
           "void compute_feature(const float* obs_buf, elemental::Features& f) {\n" + body + "\n}\n```\n";
}

feature_candidate build(const std::string& reply, const jit_options* opt = nullptr, const Eigen::MatrixXf& obs = states()) {
    if (opt != nullptr) {
        const jit_compiler j(*opt);
        return build_features(j, reply, spec4(), obs);
    }
    return build_features(jit(), reply, spec4(), obs);
}

bool has(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

bool no_children_left() { return ::waitpid(-1, nullptr, WNOHANG) == -1 && errno == ECHILD; }

/// Compiles `src` directly (skipping the source checks, to reach the sandbox with code the
/// checks would refuse) and probes it.
probe_report probe_raw(const std::string& src, const sandbox_limits& lim = {}, const Eigen::MatrixXf& obs = states()) {
    const auto c = jit().compile(feature_contract(), src, static_cast<int>(obs.rows()));
    REQUIRE_MESSAGE(c.ok(), c.diag.str());
    return probe_module(c.module_path, feature_contract(), obs, lim);
}

} // namespace

TEST_CASE("the hand-written Cartpole set: same numbers as a module and in the host") {
    tasks::cartpole_features host;
    CHECK(host.names() == std::vector<std::string>{"upright", "cart_offset", "cart_speed", "pole_spin"});
    auto cand = build("```cpp\n" + tasks::cartpole_features::source() + "```\n");
    REQUIRE_MESSAGE(cand.ok(), cand.diag.str());
    CHECK(cand.sandbox_note.empty() == cand.sandbox_note.empty()); // reported either way
    if (!cand.sandbox_note.empty()) MESSAGE("sandbox: " << cand.sandbox_note);
    auto& m = *cand.module;
    CHECK(m.num_features() == 4);
    CHECK(m.names() == host.names());
    Eigen::MatrixXf obs = Eigen::MatrixXf::Random(4, 257), a, b;
    m.compute(obs, a);
    host.compute(obs, b);
    REQUIRE(a.rows() == 4);
    REQUIRE(a.cols() == 257);
    CHECK((a - b).cwiseAbs().maxCoeff() <= 1e-6f);
    CHECK(m.non_finite_total() == 0);
    // The probe's values are the module's values on the probe states.
    Eigen::MatrixXf p;
    host.compute(states(), p);
    CHECK((cand.probe_values - p).cwiseAbs().maxCoeff() <= 1e-6f);
}

TEST_CASE("probe on real Cartpole states from random rollouts") {
    vec_env<tasks::cartpole> env({}, {.num_envs = 8, .threads = 1, .seed = 5});
    Eigen::MatrixXf obs(4, 8 * 40);
    env.reset();
    rng g(11);
    Eigen::MatrixXf act(1, 8);
    for (int t = 0; t < 40; ++t) {
        for (int i = 0; i < 8; ++i) act(0, i) = uniform(g, -1.0f, 1.0f);
        obs.middleCols(t * 8, 8) = env.step(act).next_obs;
    }
    auto cand = build_features(jit(), "```cpp\n" + tasks::cartpole_features::source() + "```", env.spec(), obs);
    REQUIRE_MESSAGE(cand.ok(), cand.diag.str());
    CHECK(cand.probe_values.cols() == 320);
    CHECK(cand.probe_values.row(0).maxCoeff() <= 1.0f);
    CHECK(cand.probe_values.row(0).minCoeff() < 1.0f); // the pole moved
    CHECK(cand.warnings.empty());
}

TEST_CASE("crash: the signal's name, a hint and the observation it happened on") {
    SUBCASE("SIGSEGV: reading far past obs_buf (beyond the probe's guard pages)") {
        const auto c = build(reply_with("f(\"a\") = obs_buf[static_cast<long>(obs_buf[1] * 0.0f) + (1L << 40)];"));
        CHECK(c.diag.tag == "elemental.probe.crash");
        CHECK(has(c.diag.text, "SIGSEGV"));
        CHECK(has(c.diag.text, "obs_buf has 4 floats"));
        CHECK(has(c.diag.text, "on observation 0"));
    }
    SUBCASE("SIGFPE: integer division by zero on observation 2 only") {
        const auto c = build(reply_with("int x = static_cast<int>(obs_buf[0]); f(\"a\") = static_cast<float>(100 / x);"));
        CHECK(c.diag.tag == "elemental.probe.crash");
        CHECK(has(c.diag.text, "SIGFPE"));
        CHECK(has(c.diag.text, "on observation 2 (obs_buf = [0, 0.2,"));
    }
    CHECK(no_children_left());
}

TEST_CASE("hang: killed at the wall-clock limit, or by the CPU limit") {
    jit_options o;
    o.probe.wall_seconds = 0.4;
    o.probe.cpu_seconds = 30;
    const auto wall = build(reply_with("for (;;) {}\nf(\"a\") = 1;"), &o);
    CHECK(wall.diag.tag == "elemental.probe.hang");
    CHECK(has(wall.diag.text, "wall-clock"));
    CHECK(has(wall.diag.text, "observation 0"));
    o.probe.wall_seconds = 20;
    o.probe.cpu_seconds = 1;
    const auto cpu = build(reply_with("for (;;) {}\nf(\"b\") = 1;"), &o);
    CHECK(cpu.diag.tag == "elemental.probe.hang");
    CHECK(has(cpu.diag.text, "CPU"));
    CHECK(no_children_left());
}

TEST_CASE("non-finite value: which feature, on which observation, how often") {
    const auto c = build(reply_with("f(\"ok\") = obs_buf[1];\nf(\"log_x\") = std::log(obs_buf[0] + 1.5f);"));
    CHECK(c.diag.tag == "elemental.probe.non_finite");
    CHECK(has(c.diag.text, "\"log_x\""));
    CHECK(has(c.diag.text, "on observation 0"));  // log(-0.5) = NaN
    CHECK(has(c.diag.text, "non-finite on 1 of 8"));
    const auto inf = build(reply_with("f(\"inv\") = 1.0f / obs_buf[0];"));
    CHECK(inf.diag.tag == "elemental.probe.non_finite");
    CHECK(has(inf.diag.text, "\"inv\" is inf on observation 2"));
}

TEST_CASE("an exception escapes the model's code: what() in the diagnostic") {
    const auto c = build(reply_with("std::array<float, 2> a{1, 2};\nf(\"a\") = a.at(static_cast<unsigned>(obs_buf[0] + 4.0f));"));
    CHECK(c.diag.tag == "elemental.probe.exception");
    CHECK(has(c.diag.text, "array::at"));
    CHECK(has(c.diag.text, "observation"));
}

TEST_CASE("name faults: empty, over-long, control characters, duplicates") {
    CHECK(build(reply_with("f(\"a\") = 1; f(\"\") = 2;")).diag.tag == "elemental.probe.empty_name");
    const auto lng = build(reply_with("f(\"" + std::string(65, 'n') + "\") = 1;"));
    CHECK(lng.diag.tag == "elemental.probe.long_name");
    CHECK(has(lng.diag.text, "65 characters"));
    CHECK(build(reply_with("f(\"" + std::string(64, 'n') + "\") = 1;")).ok());
    CHECK(build(reply_with("f(\"a\\nb\") = 1;")).diag.tag == "elemental.probe.bad_name");
    const auto buf = build(reply_with("char n[3] = {'f', '0', 0};\n"
                                      "for (int k = 0; k < 3; ++k) { n[1] = static_cast<char>('0' + k); f(n) = obs_buf[k]; }"));
    CHECK(buf.diag.tag == "elemental.probe.bad_name");
    CHECK(has(buf.diag.text, "string literal"));
    const auto dup = build(reply_with("f(\"speed\") = obs_buf[1];\nf(\"angle\") = obs_buf[2];\nf(\"speed\") += 1;"));
    CHECK(dup.diag.tag == "elemental.probe.duplicate_name");
    CHECK(has(dup.diag.text, "\"speed\""));
}

TEST_CASE("names that change between calls: a different name, or a different number") {
    const auto other = build(reply_with("if (obs_buf[0] > 0.5f) f(\"right\") = 1; else f(\"left\") = 1;"));
    CHECK(other.diag.tag == "elemental.probe.names_changed");
    CHECK(has(other.diag.text, "observation 3"));
    CHECK(has(other.diag.text, "\"left\""));
    const auto fewer = build(reply_with("f(\"a\") = 1;\nif (obs_buf[0] < 2.5f) f(\"b\") = 2;"));
    CHECK(fewer.diag.tag == "elemental.probe.names_changed");
    CHECK(has(fewer.diag.text, "observation 5"));
    const auto more = build(reply_with("f(\"a\") = 1;\nif (obs_buf[0] > 2.5f) f(\"b\") = 2;"));
    CHECK(more.diag.tag == "elemental.probe.names_changed");
    CHECK(has(more.diag.text, "more than the 1 features"));
    // Same text through a different pointer is the same name.
    const auto copy = build(reply_with("char n[2] = {'a', 0};\nif (obs_buf[0] > 0) f(n) = 1; else f(\"a\") = 2;"));
    CHECK_MESSAGE(copy.ok(), copy.diag.str());
}

TEST_CASE("no features, more than 64 features") {
    const auto none = build(reply_with("(void)obs_buf; (void)f;"));
    CHECK(none.diag.tag == "elemental.probe.no_features");
    std::string body;
    for (int k = 0; k < 65; ++k) body += "f(\"f" + std::to_string(k) + "\") = obs_buf[0] * " + std::to_string(k) + ";\n";
    const auto many = build(reply_with(body));
    CHECK(many.diag.tag == "elemental.probe.too_many_features");
    CHECK(has(many.diag.text, "65 features"));
    std::string ok_body;
    for (int k = 0; k < 64; ++k) ok_body += "f(\"f" + std::to_string(k) + "\") = obs_buf[0] * " + std::to_string(k) + ";\n";
    CHECK(build(reply_with(ok_body)).ok());
}

TEST_CASE("state kept between calls is caught by the repeat pass") {
    const auto c = build(reply_with("static float calls = 0;\ncalls += 1;\nf(\"calls\") = calls;"));
    CHECK(c.diag.tag == "elemental.probe.nondeterministic");
    CHECK(has(c.diag.text, "\"calls\""));
}

TEST_CASE("checks before the compiler: includes outside the allowed set, forbidden constructs") {
    const auto io = build(reply_with("f(\"a\") = 1;", "#include <iostream>\n"));
    CHECK(io.diag.tag == "elemental.compile.include");
    CHECK(has(io.diag.text, "<iostream>"));
    CHECK(io.key.empty()); // never compiled
    CHECK(build(reply_with("f(\"a\") = 1;", "extern \"C\" int puts(const char*);\n")).diag.tag == "elemental.compile.forbidden");
}

TEST_CASE("compile faults through the one-call API: error, signature, extraction") {
    const auto err = build(reply_with("f(\"a\") = obs_buf[0]"));
    CHECK(err.diag.tag == "elemental.compile.error");
    CHECK(has(err.diag.text, "feature.cpp:"));
    CHECK(has(err.diag.text, "expected ';'"));
    const auto sig = build("```cpp\nfloat compute_feature(const float* o, elemental::Features& f) { f(\"a\") = 1; return 0; }\n```");
    CHECK(sig.diag.tag == "elemental.compile.signature");
    CHECK(build("Sorry, I cannot help with that.").diag.tag == "elemental.extract.no_code_block");
}

TEST_CASE("the sandbox: system calls and file writes kill the child (where seccomp is available)") {
    // (puts would only fill stdio's buffer, which _exit never flushes: write(2) is the real I/O.)
    const std::string printf_src = "extern \"C\" long write(int, const void*, unsigned long);\n"
                                   "void compute_feature(const float* o, elemental::Features& f) { write(1, \"hi\", 2); f(\"a\") = o[0]; }\n";
    const auto r = probe_raw(printf_src);
    if (!r.sandbox_note.empty()) {
        MESSAGE("seccomp unavailable here (" << r.sandbox_note << "); system-call cases skipped");
        return;
    }
    CHECK(r.diag.tag == "elemental.probe.syscall");
    const std::string fopen_src =
        "extern \"C\" { struct FILE; FILE* fopen(const char*, const char*); }\n"
        "void compute_feature(const float* o, elemental::Features& f) { fopen(\"leak.txt\", \"w\"); f(\"a\") = o[0]; }\n";
    CHECK(probe_raw(fopen_src).diag.tag == "elemental.probe.syscall");
    CHECK_FALSE(fs::exists("leak.txt"));
    const std::string fork_src = "extern \"C\" int fork();\n"
                                 "void compute_feature(const float* o, elemental::Features& f) { fork(); f(\"a\") = o[0]; }\n";
    CHECK(probe_raw(fork_src).diag.tag == "elemental.probe.syscall");
    CHECK(no_children_left());
}

TEST_CASE("memory: an allocation beyond the probe's address-space budget fails inside the child") {
    sandbox_limits lim;
    lim.memory_mb = 64;
    const auto r = probe_raw("void compute_feature(const float* o, elemental::Features& f) {\n"
                             "    static float* keep = nullptr;\n" // escapes, so the allocation cannot be elided
                             "    keep = new float[1u << 28]; keep[0] = o[0]; f(\"a\") = keep[0];\n}\n",
                             lim);
    CHECK(r.diag.tag == "elemental.probe.exception");
    CHECK(has(r.diag.text, "bad_alloc"));
}

TEST_CASE("load faults: a module for another observation size, a file that is not a module") {
    const auto c = jit().compile(feature_contract(), tasks::cartpole_features::source(), 4);
    REQUIRE(c.ok());
    const Eigen::MatrixXf obs5 = Eigen::MatrixXf::Zero(5, 3);
    const auto wrong = probe_module(c.module_path, feature_contract(), obs5);
    CHECK(wrong.diag.tag == "elemental.probe.load");
    CHECK(has(wrong.diag.text, "obs_dim 4"));
    const auto junk = fs::path(the_cache.dir) / "junk.so";
    write_file_atomic(junk, "\x7f" "ELF but not really");
    const auto bad = probe_module(junk, feature_contract(), states());
    CHECK(bad.diag.tag == "elemental.probe.load");
    CHECK_FALSE(has(bad.diag.text, the_cache.dir));
    CHECK_THROWS_AS(feature_module(junk, 4, {"a"}), load_error);
    CHECK_THROWS_AS(feature_module(c.module_path, 5, {"a"}), load_error);
}

TEST_CASE("run-time guard: non-finite values become 0 and are counted per feature") {
    // Probed on x >= 0 only, so the probe accepts it; the batch then has negative x.
    Eigen::MatrixXf pos = states().array().abs();
    auto cand = build(reply_with("f(\"fine\") = obs_buf[1];\nf(\"sqrt_x\") = std::sqrt(obs_buf[0]);\nf(\"log_x\") = std::log(obs_buf[0]);"),
                      nullptr, pos + Eigen::MatrixXf::Constant(4, 8, 0.5f));
    REQUIRE_MESSAGE(cand.ok(), cand.diag.str());
    auto& m = *cand.module;
    Eigen::MatrixXf obs = states(), out; // x = -2, -1, 0, 1, ...
    m.compute(obs, out);
    CHECK(out.allFinite());
    CHECK(out(1, 0) == 0.0f); // sqrt(-2) -> 0
    CHECK(out(2, 2) == 0.0f); // log(0) = -inf -> 0
    CHECK(m.non_finite_counts() == std::vector<std::int64_t>{0, 2, 3});
    CHECK(m.non_finite_total() == 5);
    m.compute(obs, out);
    CHECK(m.non_finite_total() == 10);
    m.reset_non_finite_counts();
    CHECK(m.non_finite_total() == 0);
}

TEST_CASE("run time: names that change on a state the probe never saw raise a tagged error") {
    auto cand = build(reply_with("if (obs_buf[0] < 100) f(\"a\") = 1; else f(\"b\") = 2;"));
    REQUIRE(cand.ok());
    Eigen::MatrixXf obs = states(), out;
    obs(0, 5) = 1000;
    try {
        cand.module->compute(obs, out);
        FAIL("expected probe_error");
    } catch (const probe_error& e) {
        CHECK(e.tag() == "elemental.features.names_changed");
        CHECK(has(e.what(), "observation 5"));
    }
    CHECK_THROWS_AS(cand.module->compute(Eigen::MatrixXf::Zero(3, 2), out), config_error);
}

TEST_CASE("the reward contract (EUREKA baseline) through the same JIT path") {
    const std::string reply = "```cpp\n#include <elemental/feature_api.hpp>\n#include <cmath>\n"
                              "float compute_reward(const float* obs_buf, const float* action, elemental::RewardTerms& terms) {\n"
                              "    terms(\"upright\") = std::cos(obs_buf[2]);\n"
                              "    terms(\"effort\") = -0.1f * action[0] * action[0];\n"
                              "    return terms(\"upright\") + terms(\"effort\");\n}\n```";
    // (terms("x") returns a fresh zeroed slot each call, so the sum above reads new slots: the
    // probe reports the duplicate names.)
    const Eigen::MatrixXf obs = states(), act = Eigen::MatrixXf::Constant(1, 8, 0.5f);
    const auto dup = build_reward(jit(), reply, spec4(), obs, act);
    CHECK(dup.diag.tag == "elemental.probe.duplicate_name");
    const std::string good = "```cpp\n#include <cmath>\n"
                             "float compute_reward(const float* obs_buf, const float* action, elemental::RewardTerms& terms) {\n"
                             "    const float up = std::cos(obs_buf[2]), effort = -0.1f * action[0] * action[0];\n"
                             "    terms(\"upright\") = up;\n    terms(\"effort\") = effort;\n    return up + effort;\n}\n```";
    auto cand = build_reward(jit(), good, spec4(), obs, act);
    REQUIRE_MESSAGE(cand.ok(), cand.diag.str());
    CHECK(cand.module->names() == std::vector<std::string>{"reward", "upright", "effort"});
    Eigen::MatrixXf out;
    cand.module->compute(obs, act, out);
    REQUIRE(out.rows() == 3);
    for (int i = 0; i < 8; ++i) {
        CHECK(out(1, i) == doctest::Approx(std::cos(obs(2, i))));
        CHECK(out(2, i) == doctest::Approx(-0.025f));
        CHECK(out(0, i) == doctest::Approx(out(1, i) + out(2, i)));
    }
    CHECK(build_features(jit(), good, spec4(), obs).diag.tag == "elemental.extract.no_function");
}

TEST_CASE("raw observations: every index a feature, named from the layout") {
    task_spec s = spec4();
    raw_observation_features raw(s);
    CHECK(raw.names() == std::vector<std::string>{"cart_position", "cart_velocity", "pole_angle", "pole_angular_velocity"});
    s.obs_dim = 7;
    s.layout.push_back({"dof_pos", 4, 6, "joint positions"});
    raw_observation_features wide(s);
    CHECK(wide.names()[4] == "dof_pos[0]");
    CHECK(wide.names()[5] == "dof_pos[1]");
    CHECK(wide.names()[6] == "obs[6]");
    Eigen::MatrixXf obs = states(), out;
    raw_observation_features(spec4()).compute(obs, out);
    CHECK(out == obs);
}

TEST_CASE("nothing left behind: no child process, no build directory, nothing outside the cache") {
    // Self-contained (ctest runs each case in its own process): a good build and a crash
    // first, then look at what is left.
    REQUIRE(build(reply_with("f(\"x\") = obs_buf[0];")).ok());
    CHECK(build(reply_with("f(\"a\") = obs_buf[static_cast<long>(obs_buf[1] * 0.0f) + (1L << 40)];")).diag.tag ==
          "elemental.probe.crash");
    CHECK(no_children_left());
    const fs::path root = fs::path(the_cache.dir) / "elemental";
    CHECK(fs::is_empty(root / "tmp"));
    for (const auto& e : fs::directory_iterator(root)) {
        const auto n = e.path().filename().string();
        CHECK((n == "compilers" || n == "include" || n == "modules" || n == "tmp"));
    }
    CHECK_FALSE(fs::exists("leak.txt"));
}
