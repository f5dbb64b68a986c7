// `elemental run` on BallBalance, Quadcopter, Anymal and Humanoid through the real command at a smoke budget (one
// iteration, one sample, one IRL step of two PPO epochs on 128 worlds, 8 evaluation worlds): the
// run completes, demonstrates with the task's committed expert (Humanoid: a random policy's
// demonstrations, given with --demos as a user's own would be) and writes a summary whose success is the
// task's metric and in its range. `elemental tasks -v` lists them with their layouts.
#include "task_cli_helpers.hpp"

#include <cmath>
#include <cstdio>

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
