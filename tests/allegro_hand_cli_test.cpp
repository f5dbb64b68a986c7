// `elemental run` on AllegroHand through the real command at a smoke budget (one iteration, one
// sample, one IRL step of two PPO epochs on 128 worlds, 8 evaluation worlds, 100-step episodes) on
// a uniform-random policy's demonstrations (no expert is committed yet): the run completes with its
// four-keyframe picture, the summary's success is the goals reached per episode (>= 0); every
// baseline method completes too. `elemental tasks -v` lists the task with its layout.
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/config.hpp>

#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <fcntl.h>
#include <filesystem>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using elemental::json;

namespace {

const std::string cli = ELEMENTAL_CLI_PATH;

fs::path scratch(const std::string& name) {
    auto p = fs::temp_directory_path() / ("elemental_allegro_cli_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

/// Runs the command with stdout and stderr to `log`; returns its exit code.
int run(std::vector<std::string> args, const fs::path& log, const std::vector<std::string>& extra = {}) {
    args.insert(args.end(), extra.begin(), extra.end());
    const pid_t pid = ::fork();
    if (pid == 0) {
        const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        ::dup2(fd, 1);
        ::dup2(fd, 2);
        std::vector<char*> argv;
        for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
        argv.push_back(nullptr);
        ::execv(argv[0], argv.data());
        ::_exit(127);
    }
    int st = 0;
    ::waitpid(pid, &st, 0);
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

/// The task's own config with the smoke budget's world counts (and `task` keys merged in).
fs::path smoke_config(const std::string& task, const fs::path& dir, const json& task_keys = json::object()) {
    json c = elemental::read_json_file(fs::path(ELEMENTAL_SOURCE_DIR) / "tasks" / task / "config.json");
    c["loop"]["train_envs"] = 128;
    c["loop"]["eval_envs"] = 8;
    for (const auto& [k, v] : task_keys.items()) c["task"][k] = v;
    const fs::path p = dir / (task + "_smoke.json");
    elemental::write_file_atomic(p, c.dump(2));
    return p;
}

json smoke_run(const std::string& task, const json& task_keys = json::object(),
               const std::vector<std::string>& extra = {}, const std::string& name = "run") {
    const auto dir = scratch(task + "_" + name);
    ::setenv("XDG_CACHE_HOME", (dir / "cache").c_str(), 1);
    const fs::path out = dir / "run";
    const int rc = run({cli, "run", "--task", task, "--config", smoke_config(task, dir, task_keys).string(), "--iterations", "1",
                        "--samples", "1", "--irl-iterations", "1", "--policy-epochs", "2", "--threads", "2", "--seed",
                        "3", "--out", out.string()},
                       dir / "run.log", extra);
    INFO("log: " << elemental::read_file(dir / "run.log"));
    REQUIRE(rc == 0);
    REQUIRE(fs::exists(out / "summary.json"));
    CHECK(fs::exists(out / "demos" / "demos.json"));
    return elemental::read_json_file(out / "summary.json");
}

} // namespace

namespace {

/// Demonstrations of uniform-random actions (`elemental demos --policy random`), made once.
fs::path random_demos() {
    static const fs::path demos = [] {
        const auto dir = scratch("demos");
        const fs::path d = dir / "demos";
        const fs::path cfg = smoke_config("allegro_hand", dir, json{{"max_episode_length", 100}});
        const int rc = run({cli, "demos", "--task", "allegro_hand", "--config", cfg.string(), "--policy", "random", "--num", "3",
                            "--seed", "2", "--no-random-demo", "--out", d.string()},
                           dir / "demos.log");
        INFO("log: " << elemental::read_file(dir / "demos.log"));
        REQUIRE(rc == 0);
        return d;
    }();
    return demos;
}

} // namespace

TEST_CASE("elemental tasks -v lists allegro_hand with its layout") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const auto dir = scratch("tasks");
    REQUIRE(run({cli, "tasks", "-v"}, dir / "tasks.log") == 0);
    const std::string out = elemental::read_file(dir / "tasks.log");
    CHECK(out.find("allegro_hand  obs 88  act 16  episode 600") != std::string::npos);
    CHECK(out.find("[68:72) object_to_goal_rotation") != std::string::npos);
    CHECK(out.find("consecutive successes") != std::string::npos);
}

TEST_CASE("elemental run --task allegro_hand completes at a smoke budget on a random policy's demonstrations, its picture four keyframes") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const fs::path demos = random_demos();
    REQUIRE(fs::exists(demos / "visual_demo.png"));
    const json s = smoke_run("allegro_hand", json{{"max_episode_length", 100}}, {"--demos", demos.string()});
    CHECK(s.at("task") == "allegro_hand");
    CHECK(s.at("method") == "elemental");
    const double success = s.at("best").at("eval").at("success").get<double>();
    MESSAGE("allegro_hand smoke run: goals reached per episode " << success);
    CHECK(success >= 0.0);
    CHECK(success < 100.0);
}

TEST_CASE("elemental run --task allegro_hand: every baseline method completes at a smoke budget") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const fs::path demos = random_demos();
    for (const std::string method : {"random", "bc", "irl", "eureka", "gt"}) {
        CAPTURE(method);
        const json s = smoke_run("allegro_hand", json{{"max_episode_length", 100}}, {"--method", method, "--demos", demos.string()}, method);
        CHECK(s.at("method") == method);
    }
}
