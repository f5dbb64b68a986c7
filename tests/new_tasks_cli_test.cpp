// `elemental run` on BallBalance, Quadcopter, Anymal and Humanoid through the real command at a smoke budget (one
// iteration, one sample, one IRL step of two PPO epochs on 128 worlds, 8 evaluation worlds): the
// run completes, demonstrates with the task's committed expert (Humanoid: a random policy's
// demonstrations, given with --demos as a user's own would be) and writes a summary whose success is the
// task's metric and in its range. `elemental tasks -v` lists them with their layouts.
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
    auto p = fs::temp_directory_path() / ("elemental_new_tasks_cli_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

/// Runs the command with stdout and stderr to `log`; returns its exit code.
int run(const std::vector<std::string>& args, const fs::path& log) {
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

/// `extra`: more arguments of `elemental run` (own demonstrations for a task without an expert).
json smoke_run(const std::string& task, const json& task_keys = json::object(), const std::vector<std::string>& extra = {}) {
    const auto dir = scratch(task);
    ::setenv("XDG_CACHE_HOME", (dir / "cache").c_str(), 1);
    const fs::path out = dir / "run";
    std::vector<std::string> args{cli, "run", "--task", task, "--config", smoke_config(task, dir, task_keys).string(), "--iterations", "1",
                                  "--samples", "1", "--irl-iterations", "1", "--policy-epochs", "2", "--threads", "2", "--seed",
                                  "3", "--out", out.string()};
    args.insert(args.end(), extra.begin(), extra.end());
    const int rc = run(args, dir / "run.log");
    INFO("log: " << elemental::read_file(dir / "run.log"));
    REQUIRE(rc == 0);
    REQUIRE(fs::exists(out / "summary.json"));
    CHECK(fs::exists(out / "demos" / "demos.json"));
    return elemental::read_json_file(out / "summary.json");
}

} // namespace

TEST_CASE("elemental tasks -v lists ballbalance, quadcopter and humanoid with their layouts") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const auto dir = scratch("tasks");
    REQUIRE(run({cli, "tasks", "-v"}, dir / "tasks.log") == 0);
    const std::string out = elemental::read_file(dir / "tasks.log");
    CHECK(out.find("ballbalance") != std::string::npos);
    CHECK(out.find("sensor_torques_z") != std::string::npos);
    CHECK(out.find("quadcopter") != std::string::npos);
    CHECK(out.find("rotor_joint_positions") != std::string::npos);
    CHECK(out.find("humanoid  obs 108  act 21  episode 1000") != std::string::npos);
}

TEST_CASE("elemental run --task ballbalance completes at a smoke budget") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const json s = smoke_run("ballbalance");
    CHECK(s.at("task") == "ballbalance");
    CHECK(s.at("method") == "elemental");
    const double success = s.at("best").at("eval").at("success").get<double>();
    MESSAGE("ballbalance smoke run: success (mean episode length) " << success);
    CHECK(success >= 1.0);
    CHECK(success <= 499.0);
}

TEST_CASE("elemental run --task quadcopter completes at a smoke budget") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const json s = smoke_run("quadcopter");
    CHECK(s.at("task") == "quadcopter");
    const double success = s.at("best").at("eval").at("success").get<double>();
    MESSAGE("quadcopter smoke run: success (minus mean distance, m) " << success);
    CHECK(success <= 0.0);
    CHECK(success >= -3.0);
}

TEST_CASE("elemental run --task anymal completes at a smoke budget") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    // 250-step (5 s) episodes keep the demonstrations and evaluation inside the smoke budget.
    const json s = smoke_run("anymal", json{{"max_episode_length", 250}});
    CHECK(s.at("task") == "anymal");
    const double success = s.at("best").at("eval").at("success").get<double>();
    MESSAGE("anymal smoke run: success (minus the velocity-tracking error) " << success);
    CHECK(success <= 0.0);
    CHECK(success >= -6.0);
}

TEST_CASE("elemental run --task humanoid completes at a smoke budget on a random policy's demonstrations") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    // Demonstrations of uniform-random actions given with --demos (README, "Add your own task":
    // your own demonstrations), 100-step episodes: the path that needs no expert.
    const auto dir = scratch("humanoid_demos");
    const fs::path demos = dir / "demos";
    const fs::path cfg = smoke_config("humanoid", dir, json{{"max_episode_length", 100}});
    REQUIRE(run({cli, "demos", "--task", "humanoid", "--config", cfg.string(), "--policy", "random", "--num", "3", "--seed", "2",
                 "--no-random-demo", "--out", demos.string()},
                dir / "demos.log") == 0);
    REQUIRE(fs::exists(demos / "visual_demo.png"));
    const json s = smoke_run("humanoid", json{{"max_episode_length", 100}}, {"--demos", demos.string()});
    CHECK(s.at("task") == "humanoid");
    const double success = s.at("best").at("eval").at("success").get<double>();
    MESSAGE("humanoid smoke run: success (mean forward progress, m/s) " << success);
    CHECK(std::isfinite(success));
    CHECK(std::abs(success) < 5.0);
}
