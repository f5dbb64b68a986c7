// `elemental run` on ShadowHand through the real command at a smoke budget (one iteration, one
// sample, one IRL step of two PPO epochs on 128 worlds, 8 evaluation worlds, 100-step episodes) on
// a uniform-random policy's demonstrations (no expert is committed yet): the run completes with its
// four-keyframe picture, the summary's success is the goals reached per episode (>= 0); every
// baseline method completes too. `elemental tasks -v` lists the task with its layout.
#include "task_cli_helpers.hpp"

#include <cmath>
#include <cstdio>

namespace fs = std::filesystem;
using elemental::json;
using namespace elemental::task_cli;

namespace {

/// Demonstrations of uniform-random actions (`elemental demos --policy random`), made once.
fs::path random_demos() {
    static const fs::path demos = [] {
        const auto dir = scratch("demos");
        const fs::path d = dir / "demos";
        const fs::path cfg = smoke_config("shadow_hand", dir, json{{"max_episode_length", 100}});
        const int rc = run({cli, "demos", "--task", "shadow_hand", "--config", cfg.string(), "--policy", "random", "--num", "3",
                            "--seed", "2", "--no-random-demo", "--out", d.string()},
                           dir / "demos.log");
        INFO("log: " << elemental::read_file(dir / "demos.log"));
        REQUIRE(rc == 0);
        return d;
    }();
    return demos;
}

} // namespace

TEST_CASE("elemental tasks -v lists shadow_hand with its layout") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const auto dir = scratch("tasks");
    REQUIRE(run({cli, "tasks", "-v"}, dir / "tasks.log") == 0);
    const std::string out = elemental::read_file(dir / "tasks.log");
    CHECK(out.find("shadow_hand  obs 211  act 20  episode 600") != std::string::npos);
    CHECK(out.find("[92:96) object_to_goal_rotation") != std::string::npos);
    CHECK(out.find("consecutive successes") != std::string::npos);
}

TEST_CASE("elemental run --task shadow_hand completes at a smoke budget on a random policy's demonstrations, its picture four keyframes") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const fs::path demos = random_demos();
    REQUIRE(fs::exists(demos / "visual_demo.png"));
    const json s = smoke_run("shadow_hand", json{{"max_episode_length", 100}}, {"--demos", demos.string()});
    CHECK(s.at("task") == "shadow_hand");
    CHECK(s.at("method") == "elemental");
    const double success = s.at("best").at("eval").at("success").get<double>();
    MESSAGE("shadow_hand smoke run: goals reached per episode " << success);
    CHECK(success >= 0.0);
    CHECK(success < 100.0);
}

TEST_CASE("elemental run --task shadow_hand: every baseline method completes at a smoke budget") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const fs::path demos = random_demos();
    for (const std::string method : {"random", "bc", "irl", "eureka", "gt"}) {
        CAPTURE(method);
        const json s = smoke_run("shadow_hand", json{{"max_episode_length", 100}}, {"--method", method, "--demos", demos.string()}, method);
        CHECK(s.at("method") == method);
    }
}
