// The VLM's faults through the real `elemental run --vlm openai` against the real loopback server
// (tests/vlm_test_server.hpp): a choice that holds no usable reply (filtered, cut off at
// max_tokens, code-less, no choices at all) fails only its sample, counts in the code execution
// rate and is re-prompted within max_repairs; an error no retry can mend (an exhausted quota)
// ends the run with its state saved, and `--resume` continues where it stopped.
#include "vlm_test_server.hpp"

#include <elemental/util/atomic_file.hpp>
#include <elemental/util/config.hpp>

#include <doctest/doctest.h>

#include "task_cli_helpers.hpp"

#include <cstdlib>

#include <atomic>
#include <fcntl.h>
#include <filesystem>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using elemental::json;
using elemental::test::chat_reply;
using elemental::test::error_body;
using elemental::test::fake_openai_server;
using elemental::test::received_request;

namespace {

/// The command under test: the build's, or ELEMENTAL_TEST_CLI (e.g. an older build, to see
/// this test fail on it).
const std::string cli = [] {
    const char* p = std::getenv("ELEMENTAL_TEST_CLI");
    return std::string(p != nullptr && *p != 0 ? p : ELEMENTAL_CLI_PATH);
}();

using elemental::task_cli::scratch;

/// Runs the CLI against the server at `base`; returns its exit status, its output in `log`.
int run_cli(std::vector<std::string> args, const std::string& base, const fs::path& cache, const fs::path& log) {
    args.insert(args.begin(), cli);
    return elemental::task_cli::run(args, log, {}, elemental::task_cli::vlm_env(base, cache));
}

/// A usable Cartpole feature function (the README's example).
std::string good(const std::string& tag) {
    return "Features for " + tag + ".\n```cpp\n#include <elemental/feature_api.hpp>\n"
           "void compute_feature(const float* obs_buf, elemental::Features& f) {\n"
           "    f(\"pole_upright\") = std::cos(obs_buf[2]);\n"
           "    f(\"cart_still\") = 1.0f / (1.0f + std::abs(obs_buf[1]));\n}\n```\n";
}

std::string content(const json& m) {
    if (m.at("content").is_string()) return m.at("content").get<std::string>();
    std::string s;
    for (const auto& p : m.at("content"))
        if (p.value("type", "") == "text") s += p.value("text", "");
    return s;
}

bool has(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

/// Choices in the wire format: {text, finish_reason} each.
std::string choices_body(const std::vector<std::pair<std::string, std::string>>& cs) {
    json a = json::array();
    for (std::size_t i = 0; i < cs.size(); ++i)
        a.push_back({{"index", i}, {"message", {{"role", "assistant"}, {"content", cs[i].first}}}, {"finish_reason", cs[i].second}});
    return json{{"choices", a}, {"usage", {{"prompt_tokens", 100}, {"completion_tokens", 50}}}}.dump();
}

const std::vector<std::string> smoke = {"run", "--task", "cartpole", "--vlm", "openai", "--samples", "4", "--irl-iterations", "1",
                                        "--policy-epochs", "2", "--seed", "7"};

} // namespace

TEST_CASE("faulty choices fail only their samples, count in the execution rate and are re-prompted within max_repairs") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const fs::path dir = scratch("faults");
    elemental::write_file_atomic(dir / "config.json", R"({"loop": {"max_repairs": 1, "train_envs": 64, "eval_envs": 8}})");
    // Iteration 0 drafts 4 choices: usable, filtered, cut off at max_tokens, prose without code.
    // Iteration 1's reflection gets no choices at all. Every repair is answered with usable code,
    // except the cut-off sample's, which is cut off again: with max_repairs = 1 it stays failed.
    fake_openai_server server([](const received_request& req, httplib::Response& res, int) {
        const auto& msgs = req.body.at("messages");
        const int n = req.body.value("n", 1);
        if (msgs.size() == 2) {  // the draft: system + user
            res.set_content(choices_body({{good("draft"), "stop"},
                                          {"FILTERED-PARTIAL", "content_filter"},
                                          {"```cpp\nvoid compute_feature(const float* obs_buf, elemental::Features& f) {\n LENGTH-PARTIAL", "length"},
                                          {"I would compute the pole angle and the cart speed.", "stop"}}),
                            "application/json");
            return;
        }
        if (n > 1) {  // the reflection on iteration 0's best
            res.set_content(R"({"choices": []})", "application/json");
            return;
        }
        // A repair: system, user, the model's failed reply, the repair request.
        if (has(content(msgs.at(2)), "LENGTH-PARTIAL")) {
            res.set_content(choices_body({{content(msgs.at(2)), "length"}}), "application/json");
            return;
        }
        res.set_content(chat_reply({good("repair")}), "application/json");
    });
    std::vector<std::string> args = smoke;
    for (const char* a : {"--iterations", "2", "--config"}) args.emplace_back(a);
    args.push_back((dir / "config.json").string());
    args.push_back("--out");
    args.push_back((dir / "run").string());
    const int rc = run_cli(args, server.base_url(), dir / "cache", dir / "run.log");
    const std::string log = elemental::read_file(dir / "run.log");
    CAPTURE(log);
    REQUIRE(rc == 0);  // before: exit 2 on [elemental.vlm.content_filter], the other samples lost
    const json it0 = elemental::read_json_file(dir / "run/iter_0/summary.json");
    const auto& c0 = it0.at("candidates");
    REQUIRE(c0.size() == 4);
    CHECK(c0[0].at("usable_first_try") == true);
    CHECK(c0[1].at("attempts")[0].at("tag") == "elemental.vlm.content_filter");
    CHECK(c0[1].at("usable") == true);  // repaired
    CHECK(c0[2].at("attempts")[0].at("tag") == "elemental.vlm.length");
    CHECK(c0[2].at("attempts")[1].at("tag") == "elemental.vlm.length");
    CHECK(c0[2].at("usable") == false);  // still cut off after max_repairs
    CHECK(c0[3].at("attempts")[0].at("tag") == "elemental.extract.no_code_block");
    CHECK(c0[3].at("usable") == true);
    CHECK(it0.at("code_execution_rate").get<double>() == doctest::Approx(0.75));
    CHECK(it0.at("code_execution_rate_first_try").get<double>() == doctest::Approx(0.25));
    // The re-prompt says what happened, and gives back the model's own words without our marker.
    bool filtered_repair = false;
    for (const auto& r : server.requests()) {
        const auto& msgs = r.body.at("messages");
        if (msgs.size() != 4 || r.body.value("n", 1) > 1) continue;
        CHECK_FALSE(has(content(msgs.at(2)), "elemental.choice_fault"));
        if (content(msgs.at(2)) == "FILTERED-PARTIAL") {
            filtered_repair = true;
            CHECK(has(content(msgs.at(3)), "content filter"));
        }
    }
    CHECK(filtered_repair);
    // Iteration 1: the reflection sent no choices, so all four samples failed their first attempt
    // and were repaired.
    const json it1 = elemental::read_json_file(dir / "run/iter_1/summary.json");
    REQUIRE(it1.at("candidates").size() == 4);
    for (const auto& c : it1.at("candidates")) {
        CHECK(c.at("attempts")[0].at("tag") == "elemental.vlm.missing_choices");
        CHECK(c.at("usable") == true);
    }
    CHECK(it1.at("code_execution_rate_first_try").get<double>() == 0.0);
    // A language model wrote these features: summary.md (what `run` prints) and the report name
    // it and its model, and do not call it "not a language model".
    const std::string md = elemental::read_file(dir / "run/summary.md");
    CAPTURE(md);
    CHECK(has(md, "Features written by: the VLM openai:gpt-4o@" + server.base_url()));
    CHECK_FALSE(has(md, "not a language model"));
    REQUIRE(run_cli({"report", (dir / "run").string()}, server.base_url(), dir / "cache", dir / "report.log") == 0);
    const std::string html = elemental::read_file(dir / "run/report.html");
    CHECK(has(html, "Features written by: the VLM openai:gpt-4o@" + server.base_url()));
    CHECK_FALSE(has(html, "not a language model"));
    fs::remove_all(dir);
}

TEST_CASE("an error no retry can mend (exhausted quota) ends the run with its state saved, and --resume continues") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const fs::path dir = scratch("quota");
    std::atomic<bool> out_of_credit{false};
    std::atomic<int> drafts{0};
    fake_openai_server server([&](const received_request& req, httplib::Response& res, int) {
        if (req.body.at("messages").size() == 2) {
            ++drafts;
            out_of_credit = true;  // the credit runs out after the first call
            res.set_content(chat_reply({good("draft")}), "application/json");
            return;
        }
        if (out_of_credit) {
            res.status = 429;
            res.set_content(error_body("You exceeded your current quota", "insufficient_quota", "insufficient_quota"), "application/json");
            return;
        }
        res.set_content(chat_reply({good("reflection")}), "application/json");
    });
    std::vector<std::string> args = {"--task", "cartpole", "--vlm", "openai", "--iterations", "2", "--samples", "1",
                                     "--irl-iterations", "1", "--policy-epochs", "2", "--seed", "7", "--out", (dir / "run").string()};
    args.insert(args.begin(), "run");
    const int rc1 = run_cli(args, server.base_url(), dir / "cache", dir / "run1.log");
    const std::string log1 = elemental::read_file(dir / "run1.log");
    CAPTURE(log1);
    CHECK(rc1 == 2);
    CHECK(has(log1, "[elemental.vlm.quota]"));
    CHECK_FALSE(has(log1, "terminate called"));
    const int requests_before = server.request_count();
    CHECK(requests_before == 2);  // the draft, then one reflection: a quota error is not retried
    CHECK(fs::exists(dir / "run/iter_0/sample_0/result.json"));  // iteration 0 is kept
    CHECK_FALSE(fs::exists(dir / "run/summary.json"));

    out_of_credit = false;  // credit bought
    const int rc2 = run_cli({"run", "--resume", (dir / "run").string()}, server.base_url(), dir / "cache", dir / "run2.log");
    const std::string log2 = elemental::read_file(dir / "run2.log");
    CAPTURE(log2);
    REQUIRE(rc2 == 0);
    CHECK(has(log2, "done before, loaded"));
    CHECK(drafts.load() == 1);  // iteration 0 was not asked for again
    CHECK(fs::exists(dir / "run/summary.json"));
    CHECK(fs::exists(dir / "run/iter_1/sample_0/result.json"));
    fs::remove_all(dir);
}
