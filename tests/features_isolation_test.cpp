// Hardening from checks with unseen inputs (issue 19): reads outside the observation are
// rejected before the loop uses a module (constant indices by the source scan, indices computed
// at run time by the probe's guard pages); a function that stops before defining any feature
// says so; and a module that crashes only on a state the probe never saw fails its own
// evaluation (signal and state in the error) while this process goes on. Real compiler, real
// dlopen, real forked worker.
#include <elemental/features/build.hpp>
#include <elemental/features/source_scan.hpp>
#include <tasks/cartpole/cartpole.hpp>
#include <tasks/cartpole/features.hpp>

#include <doctest/doctest.h>

#include "temp_cache.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <string>

using namespace elemental;
namespace fs = std::filesystem;

namespace {

using elemental::test::the_cache;

const jit_compiler& jit() {
    static const jit_compiler j;
    return j;
}

task_spec spec4() { return tasks::cartpole::make_spec(tasks::cartpole::config{}); }

/// 4 x 8 probe states: column i has obs_buf[0] = i - 2 (observation 2 has x = 0; 0 and 1 are
/// negative), the other entries small: the same states as features_probe_test.cpp.
Eigen::MatrixXf states() {
    Eigen::MatrixXf o(4, 8);
    for (int i = 0; i < 8; ++i) o.col(i) << static_cast<float>(i - 2), 0.1f * i, 0.01f * i, -0.2f * i;
    return o;
}

std::string reply_with(const std::string& body, const std::string& before = "") {
    return "```cpp\n#include <elemental/feature_api.hpp>\n#include <cmath>\n" + before +
           "void compute_feature(const float* obs_buf, elemental::Features& f) {\n" + body + "\n}\n```\n";
}

feature_candidate build(const std::string& reply, const Eigen::MatrixXf& obs = states()) {
    return build_features(jit(), reply, spec4(), obs);
}

bool has(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

bool no_children_left() { return ::waitpid(-1, nullptr, WNOHANG) == -1 && errno == ECHILD; }

} // namespace

TEST_CASE("a constant index past the end of obs_buf is rejected before compiling, naming the index and NUM_OBS") {
    const auto c = build(reply_with("f(\"pole\") = obs_buf[2];\nf(\"beyond\") = obs_buf[4];"));
    CHECK(c.diag.tag == "elemental.compile.out_of_bounds");
    CHECK(has(c.diag.text, "line 5: obs_buf[4] reads past the end"));
    CHECK(has(c.diag.text, "NUM_OBS = 4"));
    CHECK(has(c.diag.text, "obs_buf[0] .. obs_buf[3]"));
    CHECK(c.key.empty()); // never compiled
    CHECK_FALSE(c.ok());
}

TEST_CASE("constant indices: expressions, pointer arithmetic, negative indices, other parameter names") {
    const contract& fc = feature_contract();
    auto tag = [&](const std::string& body) {
        return check_source("void compute_feature(const float* obs_buf, elemental::Features& f) {\n" + body + "\n}\n", fc, 4).tag;
    };
    CHECK(tag("f(\"a\") = obs_buf[3];").empty());
    CHECK(tag("f(\"a\") = obs_buf[ 0x3 ] + obs_buf[1'0 - 8];").empty());
    CHECK(tag("f(\"a\") = obs_buf[2 + 2];") == "elemental.compile.out_of_bounds");
    CHECK(tag("f(\"a\") = obs_buf[1 << 28];") == "elemental.compile.out_of_bounds");
    CHECK(tag("f(\"a\") = *(obs_buf + 4);") == "elemental.compile.out_of_bounds");
    CHECK(tag("f(\"a\") = *(obs_buf + 3);").empty());
    CHECK(tag("f(\"a\") = *std::max_element(obs_buf, obs_buf + 4);").empty()); // the end pointer is fine
    CHECK(tag("f(\"a\") = elemental::norm3(obs_buf + 5);") == "elemental.compile.out_of_bounds");
    CHECK(tag("int k = 7; f(\"a\") = obs_buf[k];").empty()); // not a constant: the probe's business
    CHECK(tag("f(\"a\") = obs_buf[2.5];").empty());           // not an integer: the compiler's
    const auto neg = check_source("void compute_feature(const float* obs_buf, elemental::Features& f) {\n"
                                  "f(\"a\") = obs_buf[-1];\n}\n",
                                  fc, 4);
    CHECK(neg.tag == "elemental.compile.out_of_bounds");
    CHECK(has(neg.text, "obs_buf[-1] reads before the start"));
    const auto other = check_source("void compute_feature(const float *o, elemental::Features& f) { f(\"a\") = o[9]; }\n", fc, 4);
    CHECK(other.tag == "elemental.compile.out_of_bounds");
    CHECK(has(other.text, "o[9]"));
    // The same text without a known observation size, or in a comment or a string, passes.
    CHECK(check_source("void compute_feature(const float* obs_buf, elemental::Features& f) { f(\"a\") = obs_buf[9]; }\n", fc).ok());
    CHECK(check_source("// obs_buf[9]\nvoid compute_feature(const float* obs_buf, elemental::Features& f) { f(\"obs_buf[9]\") = 1; }\n",
                       fc, 4)
              .ok());
    // The reward contract checks the action too.
    const auto act = check_source("float compute_reward(const float* obs_buf, const float* action, elemental::RewardTerms& t) {\n"
                                  "  t(\"a\") = action[1]; return 0; }\n",
                                  reward_contract(), 4, 1);
    CHECK(act.tag == "elemental.compile.out_of_bounds");
    CHECK(has(act.text, "NUM_ACTIONS = 1"));
}

TEST_CASE("an index computed at run time from the observation is caught by the probe's guard pages") {
    // obs_buf[0] = i - 2, so the index is i + 2: in range on observations 0 and 1, 4 on observation 2.
    const auto c = build(reply_with("const int k = static_cast<int>(obs_buf[0]) + 4;\nf(\"a\") = obs_buf[k];"));
    CHECK(c.diag.tag == "elemental.probe.out_of_bounds");
    CHECK(has(c.diag.text, "obs_buf[4] on observation 2"));
    CHECK(has(c.diag.text, "past the end"));
    CHECK(has(c.diag.text, "NUM_OBS = 4"));
    CHECK(no_children_left());
}

TEST_CASE("a negative index computed at run time is caught too") {
    // Index i - 2 + 1: -1 on observation 0.
    const auto c = build(reply_with("f(\"a\") = obs_buf[static_cast<int>(obs_buf[0]) + 1];"));
    CHECK(c.diag.tag == "elemental.probe.out_of_bounds");
    CHECK(has(c.diag.text, "obs_buf[-1] on observation 0"));
    CHECK(has(c.diag.text, "before the start"));
}

TEST_CASE("a helper reading three floats from the last index runs past the end") {
    const auto c = build(reply_with("const int k = static_cast<int>(obs_buf[1] * 0.0f) + 2;\n"
                                    "f(\"n\") = elemental::norm3(obs_buf + k);"));
    CHECK(c.diag.tag == "elemental.probe.out_of_bounds");
    CHECK(has(c.diag.text, "obs_buf[4]"));
}

TEST_CASE("a function that traps before defining any feature says so, and suggests undefined behaviour") {
    // GCC turns the null read into a trap (SIGILL) or leaves it as a SIGSEGV at address 0.
    const auto c = build(reply_with("const float* p = nullptr;\nif (obs_buf[0] < 1000) f(\"a\") = *p;\nf(\"b\") = obs_buf[1];"));
    CHECK(c.diag.tag == "elemental.probe.crash");
    CHECK(has(c.diag.text, "stopped before defining any feature"));
    CHECK(has(c.diag.text, "null"));
    CHECK(has(c.diag.text, "on observation 0"));
    CHECK_FALSE(has(c.diag.text, "defines no"));
}

TEST_CASE("a function that returns before its f(...) calls: stopped early, not 'defines no features'") {
    const auto c = build(reply_with("if (obs_buf[0] < 1000) return;\nf(\"a\") = obs_buf[1];\nf(\"b\") = obs_buf[2];"));
    CHECK(c.diag.tag == "elemental.probe.no_features");
    CHECK(has(c.diag.text, "stopped before defining any feature"));
    CHECK(has(c.diag.text, "2 calls"));
    CHECK(has(c.diag.text, "Undefined behaviour"));
    CHECK_FALSE(has(c.diag.text, "defines no"));
}

TEST_CASE("a crash on a state the probe never saw fails the module's evaluation, not this process") {
    // The probe's states have |x| <= 5, so it accepts the module; x = 1000 then crashes it.
    auto cand = build(reply_with("f(\"x\") = obs_buf[0];\nif (obs_buf[0] > 100) *(volatile int*)nullptr = 1;"));
    REQUIRE_MESSAGE(cand.ok(), cand.diag.str());
    auto& m = *cand.module;
    CHECK(m.isolation() == module_isolation::process); // the default
    CHECK(m.worker_pid() > 0);
    Eigen::MatrixXf obs = states(), out;
    m.compute(obs, out);
    CHECK(out(0, 3) == 1.0f);
    obs(0, 5) = 1000;
    std::string first;
    try {
        m.compute(obs, out);
        FAIL("expected probe_error");
    } catch (const probe_error& e) {
        first = e.what();
        CHECK(e.tag() == "elemental.features.crash");
        CHECK(has(first, "SIGSEGV"));
        CHECK(has(first, "null pointer"));
        CHECK(has(first, "on observation 5 of a batch of 8 (obs_buf = [1000, 0.5, 0.05, -1])"));
    }
    // The failure is the module's for good: the same error again, no new worker.
    CHECK(m.worker_pid() == 0);
    CHECK_THROWS_WITH_AS(m.compute(states(), out), first.c_str(), probe_error);
    // This process goes on and evaluates another module.
    auto other = build("```cpp\n" + tasks::cartpole_features::source() + "```\n");
    REQUIRE_MESSAGE(other.ok(), other.diag.str());
    Eigen::MatrixXf a, b;
    other.module->compute(obs, a);
    tasks::cartpole_features().compute(obs, b);
    CHECK((a - b).cwiseAbs().maxCoeff() <= 1e-6f);
}

TEST_CASE("a crash after the probe says the function stopped there, with the state, and suggests undefined behaviour") {
    // The text goes into the candidate's result and its feedback: the same words as the probe's.
    auto cand = build(reply_with("f(\"x\") = obs_buf[0];\nconst float* p = obs_buf[0] > 100 ? nullptr : obs_buf;\n"
                                 "f(\"y\") = p[1];"));
    REQUIRE_MESSAGE(cand.ok(), cand.diag.str());
    Eigen::MatrixXf obs = states(), out;
    obs(0, 4) = 1000;
    try {
        cand.module->compute(obs, out);
        FAIL("expected probe_error");
    } catch (const probe_error& e) {
        const std::string what = e.what();
        CHECK(e.tag() == "elemental.features.crash");
        CHECK(has(what, "the function stopped on observation 4 of a batch of 8 (obs_buf = [1000,"));
        CHECK(has(what, "a state the probe never showed it"));
        CHECK(has(what, "Undefined behaviour (a null-pointer read, an index out of range"));
    }
}

TEST_CASE("an abort before any feature: stopped before defining any feature, not 'defines no features'") {
    const auto c = build(reply_with("if (obs_buf[0] < 1000) abort();\nf(\"a\") = obs_buf[1];"));
    CHECK(c.diag.tag == "elemental.probe.crash");
    CHECK(has(c.diag.text, "stopped before defining any feature"));
    CHECK(has(c.diag.text, "SIGABRT"));
    CHECK(has(c.diag.text, "Undefined behaviour (a null-pointer read, an index out of range"));
    CHECK_FALSE(has(c.diag.text, "defines no"));
}

TEST_CASE("a hang on a state the probe never saw: killed at the wall-clock limit, the observation named") {
    jit_options o;
    o.probe.wall_seconds = 0.5;
    const jit_compiler j(o);
    auto cand = build_features(j, reply_with("float s = 0;\nwhile (obs_buf[0] > 100) s += 1;\nf(\"x\") = obs_buf[0] + s;"), spec4(),
                               states());
    REQUIRE_MESSAGE(cand.ok(), cand.diag.str());
    Eigen::MatrixXf obs = states(), out;
    obs(0, 6) = 500;
    try {
        cand.module->compute(obs, out);
        FAIL("expected probe_error");
    } catch (const probe_error& e) {
        CHECK(e.tag() == "elemental.features.hang");
        CHECK(has(e.what(), "on observation 6 of a batch of 8 (obs_buf = [500,"));
    }
}

TEST_CASE("blocks larger than the shared memory go in several round trips, a crash is placed in the whole batch") {
    auto cand = build(reply_with("f(\"s\") = obs_buf[0] * obs_buf[1] + obs_buf[3];\n"
                                 "if (obs_buf[2] > 100) *(volatile int*)nullptr = 1;"));
    REQUIRE_MESSAGE(cand.ok(), cand.diag.str());
    const Eigen::Index n = 1'100'000; // more columns than one 16 MiB block holds (4 + 1 floats each)
    Eigen::MatrixXf obs = Eigen::MatrixXf::Random(4, n), out;
    cand.module->compute(obs, out);
    REQUIRE(out.cols() == n);
    const Eigen::RowVectorXf want = obs.row(0).cwiseProduct(obs.row(1)) + obs.row(3);
    CHECK((out.row(0) - want).cwiseAbs().maxCoeff() <= 1e-6f);
    obs(2, n - 3) = 1000;
    try {
        cand.module->compute(obs, out);
        FAIL("expected probe_error");
    } catch (const probe_error& e) {
        CHECK(has(e.what(), "on observation " + std::to_string(n - 3) + " of a batch of " + std::to_string(n)));
    }
}

TEST_CASE("in_process is the explicit choice: same values, loaded into this process") {
    jit_options o = jit_options::from_json(json{{"isolation", "in_process"}});
    CHECK(o.isolation == module_isolation::in_process);
    CHECK(jit_options::from_json(json::object()).isolation == module_isolation::process);
    CHECK_THROWS_AS(jit_options::from_json(json{{"isolation", "thread"}}), config_error);
    const jit_compiler j(o);
    const std::string reply = "```cpp\n" + tasks::cartpole_features::source() + "```\n";
    auto local = build_features(j, reply, spec4(), states());
    auto remote = build(reply);
    REQUIRE(local.ok());
    REQUIRE(remote.ok());
    CHECK(local.module->isolation() == module_isolation::in_process);
    CHECK(local.module->worker_pid() == 0);
    const Eigen::MatrixXf obs = Eigen::MatrixXf::Random(4, 513);
    Eigen::MatrixXf a, b;
    local.module->compute(obs, a);
    remote.module->compute(obs, b);
    CHECK(a == b);
}

TEST_CASE("a worker that cannot load its module is a load error, no worker is left behind") {
    const auto c = jit().compile(feature_contract(), tasks::cartpole_features::source(), 4);
    REQUIRE(c.ok());
    CHECK_THROWS_AS(feature_module(c.module_path, 5, {"a"}), load_error);
    const auto junk = fs::path(the_cache.dir) / "junk.so";
    write_file_atomic(junk, "\x7f" "ELF but not really");
    try {
        feature_module m(junk, 4, {"a"});
        FAIL("expected load_error");
    } catch (const load_error& e) {
        CHECK(e.tag() == "elemental.load.worker");
        CHECK_FALSE(has(e.what(), the_cache.dir));
    }
    {
        feature_module m(c.module_path, 4, {"upright", "cart_offset", "cart_speed", "pole_spin"});
        CHECK(m.worker_pid() > 0);
    }
    CHECK(no_children_left());
}

TEST_CASE("the worker is sealed like the probe: a system call on an unseen state ends only the worker") {
    // Compiled directly (the source checks would refuse the declaration) and probed on states
    // where the call never happens.
    const std::string src = "extern \"C\" long write(int, const void*, unsigned long);\n"
                            "void compute_feature(const float* o, elemental::Features& f) {\n"
                            "    if (o[0] > 100) write(1, \"hi\", 2);\n    f(\"a\") = o[0];\n}\n";
    const auto c = jit().compile(feature_contract(), src, 4);
    REQUIRE_MESSAGE(c.ok(), c.diag.str());
    const auto p = probe_module(c.module_path, feature_contract(), states());
    REQUIRE_MESSAGE(p.ok(), p.diag.str());
    if (!p.sandbox_note.empty()) {
        MESSAGE("seccomp unavailable here (" << p.sandbox_note << "); skipped");
        return;
    }
    feature_module m(c.module_path, 4, p.names);
    Eigen::MatrixXf obs = states(), out;
    obs(0, 1) = 500;
    try {
        m.compute(obs, out);
        FAIL("expected probe_error");
    } catch (const probe_error& e) {
        CHECK(e.tag() == "elemental.features.crash");
        CHECK(has(e.what(), "SIGSYS (a system call that is not allowed"));
        CHECK(has(e.what(), "on observation 1 of a batch of 8"));
    }
}
