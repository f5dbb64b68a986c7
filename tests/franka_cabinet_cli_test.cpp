// `elemental run` on FrankaCabinet through the real command at a smoke budget (one iteration, one
// sample, one IRL step of two PPO epochs on 128 worlds, 8 evaluation worlds, 200-step episodes):
// the run completes with the committed expert's demonstrations and its four-keyframe picture, the
// summary's success is the drawer-open rate (in [0, 1]); the three demo-input ablations and every
// baseline method complete too. `elemental tasks -v` lists the task with its layout.
#include "task_cli_helpers.hpp"

#include <cmath>
#include <cstdio>

namespace fs = std::filesystem;
using elemental::json;
using namespace elemental::task_cli;

TEST_CASE("elemental tasks -v lists franka_cabinet with its layout") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const auto dir = scratch("tasks");
    REQUIRE(run({cli, "tasks", "-v"}, dir / "tasks.log") == 0);
    const std::string out = elemental::read_file(dir / "tasks.log");
    CHECK(out.find("franka_cabinet  obs 23  act 9") != std::string::npos);
    CHECK(out.find("[18:21) to_target") != std::string::npos);
    CHECK(out.find("drawer-open rate") != std::string::npos);
}

TEST_CASE("elemental run --task franka_cabinet completes at a smoke budget, its picture four keyframes") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const json s = smoke_run("franka_cabinet", json{{"max_episode_length", 200}});
    CHECK(s.at("task") == "franka_cabinet");
    CHECK(s.at("method") == "elemental");
    const double success = s.at("best").at("eval").at("success").get<double>();
    MESSAGE("franka_cabinet smoke run: drawer-open rate " << success);
    CHECK(success >= 0.0);
    CHECK(success <= 1.0);
}

TEST_CASE("elemental run --task franka_cabinet --demo-input none, text and random_visual complete at a smoke budget") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    for (const std::string input : {"none", "text", "random_visual"}) {
        CAPTURE(input);
        const json s = smoke_run("franka_cabinet", json{{"max_episode_length", 200}}, {"--demo-input", input}, input);
        CHECK(s.at("task") == "franka_cabinet");
        const double success = s.at("best").at("eval").at("success").get<double>();
        MESSAGE("franka_cabinet --demo-input " << input << ": drawer-open rate " << success);
        CHECK(success >= 0.0);
        CHECK(success <= 1.0);
    }
}

TEST_CASE("elemental run --task franka_cabinet: every baseline method completes at a smoke budget") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    for (const std::string method : {"random", "bc", "irl", "eureka", "gt"}) {
        CAPTURE(method);
        const json s = smoke_run("franka_cabinet", json{{"max_episode_length", 100}}, {"--method", method}, method);
        CHECK(s.at("method") == method);
    }
}
