#include <elemental/loop/feedback.hpp>
#include <elemental/loop/prompts.hpp>
#include <elemental/util/atomic_file.hpp>

#include <doctest/doctest.h>

#include <cstdlib>

using namespace elemental;

namespace {
feedback_data box2_example() {
    feedback_data d;
    d.names = {"forward_velocity", "uprightness", "heading_alignment"};
    d.demo_means = Eigen::Vector3d(0.57, 0.94, 0.91);
    d.demo_episode_length = 1000;
    d.policy_means = Eigen::Vector3d(0.4, 0.99, 0.99);
    d.policy_irl_reward = 0.05;
    d.policy_episode_length = 691.47;
    d.weights = Eigen::Vector3d(0.693, -0.107, -0.201);
    d.nonfinite = {0, 12, 0};
    return d;
}
} // namespace

TEST_CASE("feedback text matches the golden file (the paper's Box 2 numbers)") {
    const auto p = prompt_set::load(std::filesystem::path(ELEMENTAL_SOURCE_DIR) / "prompts");
    const std::string got = format_feedback(p, box2_example());
    const auto golden = std::filesystem::path(ELEMENTAL_SOURCE_DIR) / "tests/golden/feedback_box2.txt";
    if (std::getenv("ELEMENTAL_UPDATE_GOLDEN")) write_file_atomic(golden, got);
    CHECK(got == read_file(golden));
    CHECK(got.find("IRL feature weights: {'forward_velocity': 0.693, 'uprightness': -0.107, 'heading_alignment': -0.201}") !=
          std::string::npos);
    CHECK(got.find("episode_lengths: 691.47") != std::string::npos);
    CHECK(got.find("uprightness was not a finite number in 12 evaluations") != std::string::npos);
}

TEST_CASE("a template placeholder without a value is an error, not text sent to a model") {
    CHECK_THROWS_WITH(fill_template("a {missing} b", {}), doctest::Contains("[elemental.prompt.placeholder]"));
    CHECK(fill_template("keep {not a key} and {k}", {{"k", "v"}}) == "keep {not a key} and v");
}

TEST_CASE("feedback numbers print like the paper's") {
    CHECK(feedback_number(0.57) == "0.57");
    CHECK(feedback_number(691.47) == "691.47");
    CHECK(feedback_number(1000.0) == "1000.00");
    CHECK(feedback_number(1e-5) == "1.000e-05");
}
