// `elemental run` end to end through the real command: kill -9 in the middle of a run, then
// --resume gives the same summary as an uninterrupted run with the same seed; candidates trained
// side by side (--candidate-threads) write what one at a time writes; bad input gets one clear
// line and a non-zero exit.
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/config.hpp>
#include <tasks/all.hpp>

#include <doctest/doctest.h>

#include "task_cli_helpers.hpp"

#include <algorithm>
#include <chrono>
#include <fcntl.h>
#include <csignal>
#include <sstream>
#include <filesystem>
#include <string>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using elemental::json;
using namespace elemental::task_cli;

namespace {

std::vector<std::string> run_args(const fs::path& out) {
    return {cli, "run", "--task", "cartpole", "--iterations", "2", "--samples", "2", "--irl-iterations", "2",
            "--policy-epochs", "10", "--seed", "5", "--out", out.string()};
}

} // namespace

TEST_CASE("kill -9 in the middle, then --resume: the same summary as an uninterrupted run") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const auto dir = scratch("resume");
    ::setenv("XDG_CACHE_HOME", (dir / "cache").c_str(), 1);
    const fs::path a = dir / "a", b = dir / "b";
    REQUIRE(wait_exit(spawn(run_args(a), dir / "a.log")) == 0);

    const pid_t pid = spawn(run_args(b), dir / "b.log");
    // Kill once the first candidate is complete and before the last one is.
    bool killed = false;
    for (int i = 0; i < 1200 && !killed; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        if (fs::exists(b / "iter_0/sample_0/result.json")) {
            ::kill(pid, SIGKILL);
            killed = true;
        }
    }
    const int rc = wait_exit(pid);
    REQUIRE(killed);
    CHECK(rc == 128 + SIGKILL);
    CHECK_FALSE(fs::exists(b / "summary.json"));
    REQUIRE(wait_exit(spawn({cli, "run", "--resume", b.string()}, dir / "b2.log")) == 0);
    const std::string resumed_log = elemental::read_file(dir / "b2.log");
    CHECK(resumed_log.find("done before, loaded") != std::string::npos);
    json sa = elemental::read_json_file(a / "summary.json");
    json sb = elemental::read_json_file(b / "summary.json");
    // Wall time is the one thing a resumed run cannot share with an uninterrupted one.
    sa.erase("wall_seconds");
    sb.erase("wall_seconds");
    CHECK(sa == sb);
    // No temporary file left behind by the atomic writes.
    for (const auto& e : fs::recursive_directory_iterator(b)) CHECK(e.path().string().find(".tmp.") == std::string::npos);
    ::unsetenv("XDG_CACHE_HOME");
    fs::remove_all(dir);
}

TEST_CASE("--candidate-threads 3: every candidate's files are those of one at a time, collected in sample order") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const auto dir = scratch("candidate_threads");
    ::setenv("XDG_CACHE_HOME", (dir / "cache").c_str(), 1);
    const fs::path a = dir / "one", b = dir / "three";
    auto args = [](const fs::path& out, const char* threads) {
        return std::vector<std::string>{cli, "run", "--task", "cartpole", "--iterations", "2", "--samples", "3",
                                        "--irl-iterations", "2", "--policy-epochs", "6", "--seed", "9",
                                        "--candidate-threads", threads, "--out", out.string()};
    };
    REQUIRE(wait_exit(spawn(args(a, "1"), dir / "one.log")) == 0);
    REQUIRE(wait_exit(spawn(args(b, "3"), dir / "three.log")) == 0);
    int compared = 0;
    for (const auto& e : fs::recursive_directory_iterator(a)) {
        if (!e.is_regular_file()) continue;
        const fs::path rel = fs::relative(e.path(), a);
        const std::string name = rel.filename().string();
        // Wall times differ by nature; the config records the thread count itself.
        if (name == "timing.json" || name == "wall.json" || rel == "config.json") continue;
        INFO(rel.string());
        REQUIRE(fs::exists(b / rel));
        if (name == "summary.json" && rel.parent_path().empty()) {
            json sa = elemental::read_json_file(e.path()), sb = elemental::read_json_file(b / rel);
            CHECK(sb["config"]["candidate_threads"] == 3);
            for (json* s : {&sa, &sb}) {
                s->erase("wall_seconds");
                (*s)["config"].erase("candidate_threads");
            }
            CHECK(sa == sb);
        } else {
            CHECK(elemental::read_file(e.path()) == elemental::read_file(b / rel));
        }
        ++compared;
    }
    CHECK(compared > 30);
    CHECK(fs::exists(b / "iter_1/sample_2/policy.json"));
    // Lines of progress in sample order, each candidate's IRL lines after its own heading.
    const std::string log = elemental::read_file(dir / "three.log");
    const auto at = [&](const std::string& what) { return log.find(what); };
    CHECK(at("[iter_0/sample_0] building features") < at("[iter_0/sample_2] building features"));
    CHECK(at("[iter_0/sample_2] building features") < at("  IRL step 0 of 2"));
    CHECK(at("[iter_1] reflecting") < at("[iter_1/sample_0] building features"));
    ::unsetenv("XDG_CACHE_HOME");
    fs::remove_all(dir);
}

TEST_CASE("bad input: one clear line naming the value, non-zero exit") {
    const auto dir = scratch("bad");
    auto one = [&](std::vector<std::string> args, const std::string& expect) {
        args.insert(args.begin(), cli);
        const int rc = wait_exit(spawn(args, dir / "out.log"));
        const std::string out = elemental::read_file(dir / "out.log");
        CHECK_MESSAGE(rc != 0, out);
        CHECK_MESSAGE(out.find(expect) != std::string::npos, out);
        CHECK(out.find("terminate called") == std::string::npos);
    };
    one({"run", "--task", "pendulum", "--out", (dir / "r1").string()}, "[elemental.config.unknown_task] unknown task \"pendulum\"");
    elemental::write_file_atomic(dir / "broken.json", "{\"loop\": {\"samples\": 3,}}");
    one({"run", "--task", "cartpole", "--config", (dir / "broken.json").string(), "--out", (dir / "r2").string()},
        "[elemental.config.json]");
    elemental::write_file_atomic(dir / "range.json", "{\"loop\": {\"samples\": 0}}");
    one({"run", "--task", "cartpole", "--config", (dir / "range.json").string(), "--out", (dir / "r3").string()},
        "loop.samples = 0 is outside");
    one({"run", "--resume", (dir / "nothing").string()}, "[elemental.run.resume]");
    one({"run", "--task", "cartpole", "--variant", "low_gravity", "--out", (dir / "r4").string()},
        "[elemental.config.unknown_key] task.variant");
    one({"report", (dir / "nothing").string()}, "is not a directory");
    fs::remove_all(dir);
}

TEST_CASE("elemental tasks: every task of tasks/all.hpp once, in the list's order, from the command's task units") {
    // The command holds Cartpole and loads the other tasks from its module (elemental_tasks.so
    // beside it, compiled in several units: examples/cli_tasks.cpp, every k-th task in each), whose
    // units register into the command's registry while it is loaded: the registry must still hold
    // each task once and list them in tasks/all.hpp's order, and an unknown task's error must name
    // them so.
    const auto dir = scratch("tasks");
    REQUIRE(wait_exit(spawn({cli, "tasks"}, dir / "out.log")) == 0);
    std::istringstream in(elemental::read_file(dir / "out.log"));
    std::vector<std::string> listed;
    for (std::string line; std::getline(in, line);)
        if (!line.empty() && line[0] != ' ') listed.push_back(line.substr(0, line.find(' ')));
    const std::vector<std::string> expected = elemental::tasks::all::names();
    CHECK(listed == expected);
    std::string known;
    for (const auto& n : expected) known += (known.empty() ? "" : ", ") + n;
    CHECK(wait_exit(spawn({cli, "eval", "--task", "no_such_task", "-p", "random"}, dir / "err.log")) == 2);
    CHECK(elemental::read_file(dir / "err.log") ==
          "elemental: [elemental.config.unknown_task] unknown task \"no_such_task\" (known: " + known + ")\n");
    fs::remove_all(dir);
}

TEST_CASE("the task module: the command alone runs Cartpole and says how to build the rest, a bad module is one line and exit 2") {
    const auto dir = scratch("task_module");
    const auto listed = [&](const std::string& log) {
        std::istringstream in(elemental::read_file(dir / log));
        std::vector<std::string> names;
        for (std::string line; std::getline(in, line);)
            if (!line.empty() && line[0] != ' ' && line.rfind("elemental:", 0) != 0) names.push_back(line.substr(0, line.find(' ')));
        return names;
    };
    // The module beside the command is what it loads by default (the test above); named elsewhere
    // and absent, the command has its built-in task only, and both the list and an unknown
    // task's error say where the others are and how to build them.
    const child_env absent{{{"ELEMENTAL_TASK_MODULE", (dir / "elemental_tasks.so").string()}}, {}};
    REQUIRE(wait_exit(spawn({cli, "tasks"}, dir / "absent.log", absent)) == 0);
    CHECK(listed("absent.log") == std::vector<std::string>{"cartpole"});
    const std::string hint = "the other tasks are in " + (dir / "elemental_tasks.so").string() +
                             ", which is not built: cmake --build <build dir> --target elemental_tasks";
    CHECK(elemental::read_file(dir / "absent.log").find("elemental: " + hint + "\n") != std::string::npos);
    CHECK(wait_exit(spawn({cli, "eval", "--task", "ant", "-p", "random", "-n", "1"}, dir / "ant.log", absent)) == 2);
    CHECK(elemental::read_file(dir / "ant.log") ==
          "elemental: [elemental.config.unknown_task] unknown task \"ant\" (known: cartpole); " + hint + "\n");
    // A command alone in its directory (README's first command builds only it) looks beside
    // itself, and the hint names its own directory as the build to complete.
    fs::create_directories(dir / "alone");
    fs::copy_file(cli, dir / "alone" / "elemental");
    REQUIRE(wait_exit(spawn({(dir / "alone" / "elemental").string(), "tasks"}, dir / "alone.log")) == 0);
    CHECK(listed("alone.log") == std::vector<std::string>{"cartpole"});
    CHECK(elemental::read_file(dir / "alone.log").find("elemental: the other tasks are in " + (dir / "alone" / "elemental_tasks.so").string() +
                                                       ", which is not built: cmake --build " + (dir / "alone").string() +
                                                       " --target elemental_tasks\n") != std::string::npos);
    // Cartpole runs without the module.
    CHECK(wait_exit(spawn({cli, "eval", "--task", "cartpole", "-p", "random", "-n", "2"}, dir / "cartpole.log", absent)) == 0);
    // A file that is not a shared object: one line naming it, exit 2, nothing run.
    elemental::write_file_atomic(dir / "not_a_module.so", "text\n");
    const child_env garbage{{{"ELEMENTAL_TASK_MODULE", (dir / "not_a_module.so").string()}}, {}};
    CHECK(wait_exit(spawn({cli, "tasks"}, dir / "garbage.log", garbage)) == 2);
    const std::string g = elemental::read_file(dir / "garbage.log");
    CHECK(g.rfind("elemental: [elemental.io.task_module] cannot load the task module " + (dir / "not_a_module.so").string(), 0) == 0);
    CHECK(std::count(g.begin(), g.end(), '\n') == 1);
    // A shared object that loads but is not a task module (the C math library): no task added.
    const child_env libm{{{"ELEMENTAL_TASK_MODULE", "/lib/x86_64-linux-gnu/libm.so.6"}}, {}};
    CHECK(wait_exit(spawn({cli, "tasks"}, dir / "libm.log", libm)) == 2);
    CHECK(elemental::read_file(dir / "libm.log") ==
          "elemental: [elemental.io.task_module] the task module /lib/x86_64-linux-gnu/libm.so.6 added no task (was it built with this command?)\n");
    fs::remove_all(dir);
}
