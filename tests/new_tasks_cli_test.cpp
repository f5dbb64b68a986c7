// `elemental run` on BallBalance, Quadcopter, Anymal and Humanoid through the real command at a smoke budget (one
// iteration, one sample, one IRL step of two PPO epochs on 128 worlds, 8 evaluation worlds): the
// run completes, demonstrates with the task's committed expert (Humanoid: a random policy's
// demonstrations, given with --demos as a user's own would be) and writes a summary whose success is the
// task's metric and in its range. `elemental tasks -v` lists them with their layouts. `--picture-of
// longest` (demos) and `--demo-picture-of longest` (run) picture the longest demonstration. On Anymal and
// Humanoid every baseline method (random, bc, irl, eureka, gt) completes too.
#include "task_cli_helpers.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

namespace fs = std::filesystem;
using elemental::json;
using namespace elemental::task_cli;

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
    const fs::path demos = random_demos("humanoid");
    REQUIRE(fs::exists(demos / "visual_demo.png"));
    const json s = smoke_run("humanoid", json{{"max_episode_length", 100}}, {"--demos", demos.string()});
    CHECK(s.at("task") == "humanoid");
    const double success = s.at("best").at("eval").at("success").get<double>();
    MESSAGE("humanoid smoke run: success (mean forward progress, m/s) " << success);
    CHECK(std::isfinite(success));
    CHECK(std::abs(success) < 5.0);
}

TEST_CASE("elemental run on Anymal and Humanoid: every baseline method completes at a smoke budget") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    // Anymal demonstrates with its committed expert, Humanoid with a random policy's demonstrations
    // (as above); 100-step episodes keep each run within the smoke budget.
    const fs::path humanoid_demos = random_demos("humanoid");
    for (const std::string task : {"anymal", "humanoid"}) {
        std::vector<std::string> extra;
        if (task == "humanoid") extra = {"--demos", humanoid_demos.string()};
        for (const std::string method : {"random", "bc", "irl", "eureka", "gt"}) {
            CAPTURE(task);
            CAPTURE(method);
            std::vector<std::string> args = {"--method", method};
            args.insert(args.end(), extra.begin(), extra.end());
            const json s = smoke_run(task, json{{"max_episode_length", 100}}, args, method);
            CHECK(s.at("task") == task);
            CHECK(s.at("method") == method);
            const double success = s.at("best").at("eval").at("success").get<double>();
            MESSAGE(task << " --method " << method << ": success " << success);
            CHECK(std::isfinite(success));
            if (task == "anymal") CHECK(success <= 0.0); // minus a tracking error
        }
    }
}

TEST_CASE("elemental demos --picture-of longest and run --demo-picture-of longest: the picture shows the longest demonstration") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    // Anymal's expert falls early in some of its demonstrations (seed 1: trajectory 0 does).
    const auto dir = scratch("anymal_demos_picture_of");
    REQUIRE(run({cli, "demos", "--task", "anymal", "--num", "5", "--seed", "1", "--picture-of", "longest", "--no-random-demo", "--out",
                 (dir / "demos").string()},
                dir / "demos.log") == 0);
    const std::string out = elemental::read_file(dir / "demos.log");
    const json meta = elemental::read_json_file(dir / "demos" / "demos.json");
    const auto lengths = meta.at("episode_lengths").get<std::vector<int>>();
    const auto success = meta.at("success").at("per_trajectory").get<std::vector<double>>();
    // the most steps; among equals the highest success
    int longest = 0;
    for (int i = 1; i < static_cast<int>(lengths.size()); ++i) {
        const auto si = static_cast<std::size_t>(i), sl = static_cast<std::size_t>(longest);
        if (lengths[si] > lengths[sl] || (lengths[si] == lengths[sl] && success[si] > success[sl])) longest = i;
    }
    CHECK(lengths[static_cast<std::size_t>(longest)] > lengths[0]); // trajectory 0 falls: the choice matters here
    MESSAGE("anymal expert demonstrations (seed 1): " << out);
    CHECK(out.find("trajectory " + std::to_string(longest) + ")") != std::string::npos);
    CHECK(elemental::read_file(dir / "demos" / "text_demo.txt").find("a demonstration of " + std::to_string(lengths[static_cast<std::size_t>(longest)]) + " steps") !=
          std::string::npos);
    CHECK(run({cli, "demos", "--task", "anymal", "--num", "2", "--picture-of", "worst", "--out", (dir / "bad").string()}, dir / "bad.log") == 2);
    CHECK(elemental::read_file(dir / "bad.log").find("--picture-of = \"worst\"") != std::string::npos);
    // The run's setting: recorded in its config, and its text demonstration is of the longest.
    const json s = smoke_run("anymal", json{{"max_episode_length", 250}}, {"--demo-picture-of", "longest"}, "picture_of");
    CHECK(s.at("task") == "anymal");
    const fs::path rdir = fs::temp_directory_path() / ("elemental_task_cli_" + std::to_string(::getpid()) + "_anymal_picture_of") / "run";
    CHECK(elemental::read_json_file(rdir / "config.json").at("run").at("demo_picture_of") == "longest");
    const auto run_lengths = elemental::read_json_file(rdir / "demos" / "demos.json").at("episode_lengths").get<std::vector<int>>();
    CHECK(elemental::read_file(rdir / "text_demo.txt").find("a demonstration of " + std::to_string(*std::max_element(run_lengths.begin(), run_lengths.end())) + " steps") !=
          std::string::npos);
}
