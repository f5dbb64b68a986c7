#pragma once
// The helpers of the tests that run the real `elemental` command (cli_run, human_feedback, the
// vlm_*_cli tests and the task CLI tests): start it with its output in a log and wait for it; and
// a smoke-budget `elemental run` of a task with its own config (128 training and 8 evaluation
// worlds, one iteration, one sample, one IRL step of two PPO epochs), which must exit 0 and write
// its summary and demonstrations.
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/config.hpp>

#include <doctest/doctest.h>

#include <fcntl.h>
#include <filesystem>
#include <map>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <utility>
#include <vector>

namespace elemental::task_cli {

namespace fs = std::filesystem;

inline const std::string cli = ELEMENTAL_CLI_PATH;

/// A fresh directory of this process (the pid keeps parallel test programs apart).
inline fs::path scratch(const std::string& name) {
    auto p = fs::temp_directory_path() / ("elemental_task_cli_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

/// What a child gets besides its arguments: environment variables set or removed.
struct child_env {
    std::vector<std::pair<std::string, std::string>> set;
    std::vector<std::string> unset;
};

/// Starts `args` (args[0] is the program's path) with stdin from /dev/null (never a terminal, as
/// under CI), stdout and stderr to `log`, and `env` applied in the child; returns its pid.
inline pid_t spawn(const std::vector<std::string>& args, const fs::path& log, const child_env& env = {}) {
    const pid_t pid = ::fork();
    if (pid == 0) {
        const int in = ::open("/dev/null", O_RDONLY);
        ::dup2(in, 0);
        const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        ::dup2(fd, 1);
        ::dup2(fd, 2);
        for (const auto& [k, v] : env.set) ::setenv(k.c_str(), v.c_str(), 1);
        for (const auto& k : env.unset) ::unsetenv(k.c_str());
        std::vector<char*> argv;
        for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
        argv.push_back(nullptr);
        ::execv(argv[0], argv.data());
        ::_exit(127);
    }
    return pid;
}

/// Waits for `pid`; its exit code, or 128 + the signal that ended it.
inline int wait_exit(pid_t pid) {
    int st = 0;
    ::waitpid(pid, &st, 0);
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

/// The environment of a run against the OpenAI-compatible server at `base` (no key: a loopback
/// server needs none), with its feature cache in `cache`.
inline child_env vlm_env(const std::string& base, const fs::path& cache) {
    return {{{"OPENAI_BASE_URL", base}, {"XDG_CACHE_HOME", cache.string()}}, {"OPENAI_API_KEY"}};
}

/// Runs the command with stdout and stderr to `log`, `extra` after `args`; returns its exit code.
inline int run(std::vector<std::string> args, const fs::path& log, const std::vector<std::string>& extra = {},
               const child_env& env = {}) {
    args.insert(args.end(), extra.begin(), extra.end());
    return wait_exit(spawn(args, log, env));
}

/// The task's own config with the smoke budget's world counts (and `task` keys merged in).
inline fs::path smoke_config(const std::string& task, const fs::path& dir, const json& task_keys = json::object()) {
    json c = read_json_file(fs::path(ELEMENTAL_SOURCE_DIR) / "tasks" / task / "config.json");
    c["loop"]["train_envs"] = 128;
    c["loop"]["eval_envs"] = 8;
    for (const auto& [k, v] : task_keys.items()) c["task"][k] = v;
    const fs::path p = dir / (task + "_smoke.json");
    write_file_atomic(p, c.dump(2));
    return p;
}

/// A smoke-budget `elemental run` of `task` in scratch(task_name); `extra`: more arguments of
/// `elemental run` (a method, an ablation, own demonstrations). Returns its summary.json.
inline json smoke_run(const std::string& task, const json& task_keys = json::object(),
                      const std::vector<std::string>& extra = {}, const std::string& name = "run") {
    const auto dir = scratch(task + "_" + name);
    ::setenv("XDG_CACHE_HOME", (dir / "cache").c_str(), 1);
    const fs::path out = dir / "run";
    const int rc = run({cli, "run", "--task", task, "--config", smoke_config(task, dir, task_keys).string(), "--iterations", "1",
                        "--samples", "1", "--irl-iterations", "1", "--policy-epochs", "2", "--threads", "2", "--seed",
                        "3", "--out", out.string()},
                       dir / "run.log", extra);
    INFO("log: " << read_file(dir / "run.log"));
    REQUIRE(rc == 0);
    REQUIRE(fs::exists(out / "summary.json"));
    CHECK(fs::exists(out / "demos" / "demos.json"));
    return read_json_file(out / "summary.json");
}

/// Demonstrations of uniform-random actions (`elemental demos --policy random`, 3 of 100-step
/// episodes, seed 2) on `task`: the path that needs no expert. Made once per task and process.
inline fs::path random_demos(const std::string& task) {
    static std::map<std::string, fs::path> made;
    if (auto it = made.find(task); it != made.end()) return it->second;
    const auto dir = scratch("demos_" + task);
    const fs::path d = dir / "demos";
    const fs::path cfg = smoke_config(task, dir, json{{"max_episode_length", 100}});
    const int rc = run({cli, "demos", "--task", task, "--config", cfg.string(), "--policy", "random", "--num", "3", "--seed", "2",
                        "--no-random-demo", "--out", d.string()},
                       dir / "demos.log");
    INFO("log: " << read_file(dir / "demos.log"));
    REQUIRE(rc == 0);
    return made[task] = d;
}

} // namespace elemental::task_cli
