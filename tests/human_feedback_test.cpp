// A person in the loop (issue #21), through the real `elemental run` on Cartpole with the offline
// engineer and a smoke budget: a note that drops the feature the selected candidate weighs most
// changes the next iteration's features (run directory, summary, report); a finished run is
// continued with more iterations, with or without a note, recomputing nothing and ending as a run
// that had them from the start; the note survives another resume and a replay; `--ask` with no
// terminal and the other misuses are one line and a non-zero exit.
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/config.hpp>

#include <doctest/doctest.h>

#include "task_cli_helpers.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fcntl.h>
#include <filesystem>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using elemental::json;

namespace {

using elemental::task_cli::cli;
using elemental::task_cli::scratch;

/// Runs the command (stdin from /dev/null: not a terminal), output in `log`; its exit status.
int run(std::vector<std::string> args, const fs::path& log) {
    args.insert(args.begin(), cli);
    return elemental::task_cli::run(args, log);
}

bool has(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

/// The smoke budget (64 training worlds, 1 IRL step of 2 PPO epochs, 2 samples) on seed 3.
std::vector<std::string> smoke(const fs::path& cfg, const fs::path& out, int iterations) {
    return {"run", "--task", "cartpole", "--config", cfg.string(), "--iterations", std::to_string(iterations), "--samples", "2",
            "--irl-iterations", "1", "--policy-epochs", "2", "--seed", "3", "--out", out.string()};
}

std::vector<std::string> features_of(const json& candidate) {
    return candidate.value("features", std::vector<std::string>{});
}

json without_wall_time(json s) {
    s.erase("wall_seconds");
    return s;
}

} // namespace

TEST_CASE("Cartpole, offline: a note dropping the best candidate's most-weighted feature changes the next iteration, and survives resume and replay") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const fs::path dir = scratch("drop");
    ::setenv("XDG_CACHE_HOME", (dir / "cache").c_str(), 1);
    elemental::write_file_atomic(dir / "config.json", R"({"loop": {"train_envs": 64, "eval_envs": 8}})");
    const fs::path cfg = dir / "config.json";
    const fs::path a = dir / "a", b = dir / "b", c = dir / "c";

    // A finished run of one iteration; the researcher reads which feature its best candidate weighs most.
    REQUIRE(run(smoke(cfg, a, 1), dir / "a1.log") == 0);
    const json s1 = elemental::read_json_file(a / "summary.json");
    const json& best = s1.at("best");
    const auto names = features_of(best);
    const auto weights = best.at("weights").get<std::vector<double>>();
    REQUIRE(names.size() == weights.size());
    REQUIRE(names.size() >= 3);
    const std::size_t top = static_cast<std::size_t>(
        std::max_element(weights.begin(), weights.end(), [](double x, double y) { return std::abs(x) < std::abs(y); }) - weights.begin());
    const std::string heaviest = names[top];
    MESSAGE("best " << best.at("dir").get<std::string>() << " weighs " << heaviest << " most (" << weights[top] << ")");
    fs::copy(a, c, fs::copy_options::recursive);  // the same finished run, continued without a note below
    const std::string iter0_result = elemental::read_file(a / "iter_0/sample_0/result.json");
    const auto iter0_time = fs::last_write_time(a / "iter_0/sample_0/result.json");

    // Continued with a second iteration and the note.
    const std::string note = "The pole is fine; the reward leans on one feature too much.\n- drop " + heaviest + "\n";
    elemental::write_file_atomic(dir / "note.md", note);
    REQUIRE(run({"run", "--resume", a.string(), "--iterations", "2", "--feedback", (dir / "note.md").string()}, dir / "a2.log") == 0);
    const std::string log = elemental::read_file(dir / "a2.log");
    CAPTURE(log);
    // Nothing already computed was recomputed.
    CHECK(has(log, "[iter_0/sample_0] done before, loaded"));
    CHECK(has(log, "[iter_0/sample_1] done before, loaded"));
    CHECK_FALSE(has(log, "drafting"));
    CHECK(elemental::read_file(a / "iter_0/sample_0/result.json") == iter0_result);
    CHECK(fs::last_write_time(a / "iter_0/sample_0/result.json") == iter0_time);
    // The note is recorded beside the iteration it shaped, and every new candidate left the feature out.
    CHECK(elemental::read_file(a / "iter_1/note.md") == note.substr(0, note.size() - 1) + "\n");
    const json s2 = elemental::read_json_file(a / "summary.json");
    REQUIRE(s2.at("iterations").size() == 2);
    CHECK_FALSE(s2.at("iterations")[0].contains("note"));
    CHECK(s2.at("iterations")[1].at("note") == note.substr(0, note.size() - 1));
    CHECK(s2.at("config").at("iterations") == 2);
    for (const auto& cand : s2.at("iterations")[1].at("candidates")) {
        const auto f = features_of(cand);
        CHECK_FALSE(f.empty());
        CHECK(std::find(f.begin(), f.end(), heaviest) == f.end());
        CHECK(has(elemental::read_file(a / cand.at("dir").get<std::string>() / "reply.txt"),
                  "dropped, as the person's note asks (drop " + heaviest + ")"));
        MESSAGE(cand.at("dir").get<std::string>() << " features after the note: " << json(f).dump());
    }
    CHECK(has(elemental::read_file(a / "summary.md"), "a person's note went into the reflection of iter_1 (iter_1/note.md)"));
    // The report shows the note beside iter_1, and what its candidates left out.
    REQUIRE(run({"report", a.string()}, dir / "report.log") == 0);
    const std::string html = elemental::read_file(a / "report.html");
    CHECK(has(html, "A person's note went into the reflection of iter_1"));
    CHECK(has(html, "drop " + heaviest));
    for (const auto& cand : s2.at("iterations")[1].at("candidates")) {
        const auto li = html.find("<li>" + cand.at("dir").get<std::string>() + ": features ");
        REQUIRE(li != std::string::npos);
        const std::string item = html.substr(li, html.find("</li>", li) - li);
        const auto gone = item.find("left out: ");
        REQUIRE(gone != std::string::npos);
        CHECK(has(item.substr(gone, item.find("; new:") - gone), heaviest));
    }

    // The same run continued without a note: as a run that had two iterations from the start,
    // and one whose iter_1 keeps the feature (so the note, not the tips, dropped it).
    REQUIRE(run({"run", "--resume", c.string(), "--iterations", "2"}, dir / "c2.log") == 0);
    REQUIRE(run(smoke(cfg, b, 2), dir / "b.log") == 0);
    const json sb = elemental::read_json_file(b / "summary.json");
    CHECK(without_wall_time(elemental::read_json_file(c / "summary.json")) == without_wall_time(sb));
    CHECK_FALSE(fs::exists(c / "iter_1/note.md"));
    bool kept = false;
    for (const auto& cand : sb.at("iterations")[1].at("candidates")) {
        const auto f = features_of(cand);
        kept = kept || std::find(f.begin(), f.end(), heaviest) != f.end();
    }
    CHECK(kept);

    // Survives another resume: a third iteration, no note; iter_1's note stays and shapes nothing new.
    REQUIRE(run({"run", "--resume", a.string(), "--iterations", "3"}, dir / "a3.log") == 0);
    const json s3 = elemental::read_json_file(a / "summary.json");
    REQUIRE(s3.at("iterations").size() == 3);
    CHECK(s3.at("iterations")[1].at("note") == s2.at("iterations")[1].at("note"));
    CHECK_FALSE(s3.at("iterations")[2].contains("note"));
    CHECK(s3.at("iterations")[1] == s2.at("iterations")[1]);

    // A replay of the recording reproduces the run, the note included (it is read from the
    // recorded run: the reflection's request holds it, so without it the replay would miss).
    const fs::path r = dir / "replayed";
    std::vector<std::string> replay = smoke(cfg, r, 3);
    replay.push_back("--vlm");
    replay.push_back("replay:" + a.string());
    REQUIRE(run(replay, dir / "replay.log") == 0);
    CHECK(elemental::read_file(r / "iter_1/note.md") == elemental::read_file(a / "iter_1/note.md"));
    const json sr = elemental::read_json_file(r / "summary.json");
    REQUIRE(sr.at("iterations").size() == 3);
    for (int i = 0; i < 3; ++i) CHECK(sr.at("iterations")[i] == s3.at("iterations")[i]);
    // ... and a replay given another note asks for a request the recording does not hold.
    elemental::write_file_atomic(dir / "other.md", "keep " + heaviest + "\n");
    replay[replay.size() - 3] = (dir / "replayed_other").string();
    replay.push_back("--feedback");
    replay.push_back((dir / "other.md").string());
    CHECK(run(replay, dir / "replay_other.log") != 0);
    CHECK(has(elemental::read_file(dir / "replay_other.log"), "[elemental.vlm.replay_miss]"));
    ::unsetenv("XDG_CACHE_HOME");
    fs::remove_all(dir);
}

TEST_CASE("a note without a terminal or a reflection to shape: one line naming it, non-zero exit, nothing run") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const fs::path dir = scratch("bad");
    elemental::write_file_atomic(dir / "note.md", "drop x\n");
    elemental::write_file_atomic(dir / "blank.md", "\n  \n");
    auto one_line = [&](const std::vector<std::string>& args, const std::string& expect) {
        const int rc = run(args, dir / "out.log");
        const std::string out = elemental::read_file(dir / "out.log");
        CHECK_MESSAGE(rc != 0, out);
        CHECK_MESSAGE(has(out, expect), out);
        CHECK_MESSAGE(std::count(out.begin(), out.end(), '\n') == 1, out);
    };
    const std::string r = (dir / "r").string();
    one_line({"run", "--task", "cartpole", "--ask", "--out", r},
             "elemental: [elemental.feedback.no_terminal] --ask reads the note from a terminal, and standard input is not one");
    CHECK_FALSE(fs::exists(dir / "r"));  // nothing was started
    one_line({"run", "--task", "cartpole", "--feedback", (dir / "missing.md").string(), "--out", r},
             "[elemental.feedback.file] --feedback " + (dir / "missing.md").string() + ": no such file");
    one_line({"run", "--task", "cartpole", "--feedback", (dir / "blank.md").string(), "--out", r}, "[elemental.feedback.empty]");
    one_line({"run", "--task", "cartpole", "--feedback", (dir / "note.md").string(), "--ask", "--out", r},
             "[elemental.feedback.both]");
    one_line({"run", "--task", "cartpole", "--iterations", "1", "--feedback", (dir / "note.md").string(), "--out", r},
             "[elemental.feedback.unused] --feedback " + (dir / "note.md").string() +
                 ": the run has 1 iteration(s) and no reflection left to make (add iterations: --iterations 2)");
    one_line({"run", "--task", "cartpole", "--no-reflection", "--feedback", (dir / "note.md").string(), "--out", r},
             "[elemental.feedback.unused] --feedback " + (dir / "note.md").string() + ": the run has no self-reflection");
    one_line({"run", "--task", "cartpole", "--method", "gt", "--feedback", (dir / "note.md").string(), "--out", r},
             "method gt takes no note");
    fs::remove_all(dir);
}

TEST_CASE("--ask on a terminal: the run shows the feedback and the picture, and the typed note shapes the reflection") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const fs::path dir = scratch("ask");
    elemental::write_file_atomic(dir / "config.json", R"({"loop": {"train_envs": 64, "eval_envs": 8}})");
    const fs::path out = dir / "run";
    // A real pseudo-terminal on the command's standard input; its output goes to a file.
    const int master = ::posix_openpt(O_RDWR | O_NOCTTY);
    REQUIRE(master >= 0);
    REQUIRE(::grantpt(master) == 0);
    REQUIRE(::unlockpt(master) == 0);
    const std::string slave = ::ptsname(master);
    const int held = ::open(slave.c_str(), O_RDWR | O_NOCTTY);  // the terminal exists before the run opens it
    REQUIRE(held >= 0);
    std::vector<std::string> args = smoke(dir / "config.json", out, 2);
    args.insert(args.begin(), cli);
    args.push_back("--ask");
    const fs::path log = dir / "run.log";
    const pid_t pid = ::fork();
    if (pid == 0) {
        ::setsid();
        const int tty = ::open(slave.c_str(), O_RDWR);
        ::dup2(tty, 0);
        const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        ::dup2(fd, 1);
        ::dup2(fd, 2);
        std::vector<char*> argv;
        for (auto& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        ::execv(argv[0], argv.data());
        ::_exit(127);
    }
    // Typed ahead: the terminal holds the lines until the run reads them before its reflection.
    const std::string typed = "the cart drifts\nkeep no_such_feature\n.\n";
    REQUIRE(::write(master, typed.data(), typed.size()) == static_cast<ssize_t>(typed.size()));
    int st = 0;
    // The terminal echoes what it reads; drain it so the echo never fills the terminal's buffer.
    for (;;) {
        char buf[256];
        const pid_t done = ::waitpid(pid, &st, WNOHANG);
        if (done == pid) break;
        ::fcntl(master, F_SETFL, O_NONBLOCK);
        while (::read(master, buf, sizeof buf) > 0) {
        }
        ::usleep(20000);
    }
    ::close(held);
    ::close(master);
    const std::string shown = elemental::read_file(log);
    CAPTURE(shown);
    REQUIRE((WIFEXITED(st) && WEXITSTATUS(st) == 0));
    const json s = elemental::read_json_file(out / "summary.json");
    const std::string best0 = s.at("iterations")[0].at("candidates")[s.at("iterations")[0].at("best_sample").get<int>()].at("dir");
    CHECK(has(shown, "=== before the reflection of iter_1: the feedback on " + best0 + " ==="));
    CHECK(has(shown, "IRL feature weights: {"));
    CHECK(has(shown, "=== the picture of its policy: " + (out / best0 / "policy.png").string()));
    CHECK(fs::exists(out / best0 / "policy.png"));
    CHECK(elemental::read_file(out / "iter_1/note.md") == "the cart drifts\nkeep no_such_feature\n");
    CHECK(s.at("iterations")[1].at("note") == "the cart drifts\nkeep no_such_feature");
    CHECK(has(elemental::read_file(out / "iter_1/sample_0/reply.txt"),
              "the note names no_such_feature, which the previous function does not have: not applied."));
    fs::remove_all(dir);
}
