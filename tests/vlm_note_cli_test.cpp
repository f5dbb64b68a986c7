// A person's note reaches the model: the real `elemental run --vlm openai --feedback FILE`
// against the real loopback server (tests/vlm_test_server.hpp). The recorded reflection request
// holds the note under its own heading after Box 2 and before the code-output instruction, and
// nothing else of the numeric feedback changed; the draft holds no note; the report shows it;
// and `--vlm replay:RUN` reproduces the run, note included, with no request to the server.
#include "vlm_test_server.hpp"

#include <elemental/util/atomic_file.hpp>
#include <elemental/util/config.hpp>

#include <doctest/doctest.h>

#include "task_cli_helpers.hpp"

#include <fcntl.h>
#include <filesystem>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using elemental::json;
using elemental::test::chat_reply;
using elemental::test::fake_openai_server;
using elemental::test::received_request;

namespace {

const std::string cli = ELEMENTAL_CLI_PATH;

using elemental::task_cli::scratch;

/// Runs the CLI against the server at `base`; returns its exit status, its output in `log`.
int run_cli(std::vector<std::string> args, const std::string& base, const fs::path& cache, const fs::path& log) {
    args.insert(args.begin(), cli);
    return elemental::task_cli::run(args, log, {}, elemental::task_cli::vlm_env(base, cache));
}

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

} // namespace

TEST_CASE("the note reaches the VLM's reflection request under its own heading, appears in the report, and replays") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const fs::path dir = scratch("note");
    elemental::write_file_atomic(dir / "config.json", R"({"loop": {"train_envs": 64, "eval_envs": 8}})");
    const std::string note = "## What I saw\nThe cart drifts to the right <and> hops at the end.\nPlease penalise cart speed more.";
    elemental::write_file_atomic(dir / "note.md", note + "\n\n");
    fake_openai_server server([](const received_request& req, httplib::Response& res, int) {
        const bool draft = req.body.at("messages").size() == 2;
        res.set_content(chat_reply({good(draft ? "draft" : "reflection")}), "application/json");
    });
    const std::vector<std::string> base = {"run", "--task", "cartpole", "--iterations", "2", "--samples", "1",
                                           "--irl-iterations", "1", "--policy-epochs", "2", "--seed", "7", "--config",
                                           (dir / "config.json").string()};
    std::vector<std::string> args = base;
    args.insert(args.end(), {"--vlm", "openai", "--feedback", (dir / "note.md").string(), "--out", (dir / "run").string()});
    const int rc = run_cli(args, server.base_url(), dir / "cache", dir / "run.log");
    const std::string log = elemental::read_file(dir / "run.log");
    CAPTURE(log);
    REQUIRE(rc == 0);

    const auto requests = server.requests();
    REQUIRE(requests.size() == 2);  // the draft, then iteration 1's reflection
    const auto& draft = requests[0].body.at("messages");
    REQUIRE(draft.size() == 2);
    CHECK_FALSE(has(content(draft.at(1)), "Feedback from a person"));
    const auto& reflect = requests[1].body.at("messages");
    REQUIRE(reflect.size() == 4);
    const std::string asked = content(reflect.at(3));
    const std::string heading = "Feedback from a person who watched the learned policy and read the numbers above";
    const auto weights = asked.find("IRL feature weights: {");
    const auto tips = asked.find("First analyse each existing feature");
    const auto head = asked.find(heading);
    const auto body = asked.find("\"\"\"\n" + note + "\n\"\"\"\n");
    const auto code = asked.find("The input of the feature function is");
    REQUIRE(weights != std::string::npos);
    REQUIRE(head != std::string::npos);
    REQUIRE(body != std::string::npos);
    REQUIRE(code != std::string::npos);
    CHECK(weights < tips);
    CHECK(tips < head);
    CHECK(head < body);
    CHECK(body < code);
    // Take the note's block out and the numeric feedback is what the candidate recorded, unchanged.
    const std::string feedback = elemental::read_file(dir / "run/iter_0/sample_0/feedback.txt");
    const std::string block = heading + " (weigh it together with them):\n\"\"\"\n" + note + "\n\"\"\"\n\n";
    std::string without = asked;
    REQUIRE(has(without, block));
    without.erase(without.find(block), block.size());
    CHECK(without == feedback);

    // Recorded beside the iteration it shaped, in the summary and in the report (escaped).
    CHECK(elemental::read_file(dir / "run/iter_1/note.md") == note + "\n");
    const json s = elemental::read_json_file(dir / "run/summary.json");
    CHECK(s.at("iterations")[1].at("note") == note);
    REQUIRE(run_cli({"report", (dir / "run").string()}, server.base_url(), dir / "cache", dir / "report.log") == 0);
    const std::string html = elemental::read_file(dir / "run/report.html");
    CHECK(has(html, "A person's note went into the reflection of iter_1"));
    CHECK(has(html, "The cart drifts to the right &lt;and&gt; hops at the end."));

    // The replay asks the server nothing and reproduces the run, the note included.
    args = base;
    args.insert(args.end(), {"--vlm", "replay:" + (dir / "run").string(), "--out", (dir / "replayed").string()});
    REQUIRE(run_cli(args, server.base_url(), dir / "cache", dir / "replay.log") == 0);
    CHECK(server.request_count() == 2);
    CHECK(elemental::read_file(dir / "replayed/iter_1/note.md") == note + "\n");
    const json r = elemental::read_json_file(dir / "replayed/summary.json");
    CHECK(r.at("iterations") == s.at("iterations"));
    fs::remove_all(dir);
}
