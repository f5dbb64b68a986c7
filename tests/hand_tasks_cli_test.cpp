// `elemental run` on the in-hand reorientation tasks (AllegroHand, ShadowHand) through the real
// command at a smoke budget (one iteration, one sample, one IRL step of two PPO epochs on 128
// worlds, 8 evaluation worlds, 100-step episodes) on a uniform-random policy's demonstrations (no
// expert is committed yet): the run completes with its four-keyframe picture, the summary's
// success is the goals reached per episode (>= 0); every baseline method completes too.
// `elemental tasks -v` lists each task with its layout.
#include "task_cli_helpers.hpp"

#include <cmath>
#include <cstdio>
#include <map>

namespace fs = std::filesystem;
using elemental::json;
using namespace elemental::task_cli;

namespace {

const std::vector<std::string> hand_tasks = {"allegro_hand", "shadow_hand"};

} // namespace

TEST_CASE("elemental tasks -v lists allegro_hand and shadow_hand with their layouts") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    const auto dir = scratch("tasks");
    REQUIRE(run({cli, "tasks", "-v"}, dir / "tasks.log") == 0);
    const std::string out = elemental::read_file(dir / "tasks.log");
    CHECK(out.find("allegro_hand  obs 88  act 16  episode 600") != std::string::npos);
    CHECK(out.find("[68:72) object_to_goal_rotation") != std::string::npos);
    CHECK(out.find("shadow_hand  obs 211  act 20  episode 600") != std::string::npos);
    CHECK(out.find("[92:96) object_to_goal_rotation") != std::string::npos);
    CHECK(out.find("[96:161) fingertip_states") != std::string::npos);
    CHECK(out.find("consecutive successes") != std::string::npos);
}

TEST_CASE("elemental run on each hand task completes at a smoke budget on a random policy's demonstrations, its picture four keyframes") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    for (const auto& task : hand_tasks) {
        CAPTURE(task);
        const fs::path demos = random_demos(task);
        REQUIRE(fs::exists(demos / "visual_demo.png"));
        const json s = smoke_run(task, json{{"max_episode_length", 100}}, {"--demos", demos.string()});
        CHECK(s.at("task") == task);
        CHECK(s.at("method") == "elemental");
        const double success = s.at("best").at("eval").at("success").get<double>();
        MESSAGE(task << " smoke run: goals reached per episode " << success);
        CHECK(success >= 0.0);
        CHECK(success < 100.0);
    }
}

TEST_CASE("elemental run on each hand task: every baseline method completes at a smoke budget") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    for (const auto& task : hand_tasks) {
        const fs::path demos = random_demos(task);
        for (const std::string method : {"random", "bc", "irl", "eureka", "gt"}) {
            CAPTURE(task);
            CAPTURE(method);
            const json s = smoke_run(task, json{{"max_episode_length", 100}}, {"--method", method, "--demos", demos.string()}, method);
            CHECK(s.at("method") == method);
        }
    }
}
