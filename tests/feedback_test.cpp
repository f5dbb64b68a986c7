#include <elemental/loop/feedback.hpp>
#include <elemental/loop/human_note.hpp>
#include <elemental/loop/prompts.hpp>
#include <elemental/util/atomic_file.hpp>

#include <doctest/doctest.h>

#include <cstdlib>
#include <sstream>
#include <unistd.h>

using namespace elemental;

namespace {
feedback_data box2_example() {
    feedback_data d;
    d.names = {"forward_velocity", "uprightness", "heading_alignment"};
    // (dynamic vectors written directly: GCC 12 at -O2 warns -Warray-bounds on a Vector3d assigned to a
    // VectorXd, an AVX-512 packet path Eigen guards by the size at run time)
    d.demo_means = (Eigen::VectorXd(3) << 0.57, 0.94, 0.91).finished();
    d.demo_episode_length = 1000;
    d.policy_means = (Eigen::VectorXd(3) << 0.4, 0.99, 0.99).finished();
    d.policy_irl_reward = 0.05;
    d.policy_episode_length = 691.47;
    d.weights = (Eigen::VectorXd(3) << 0.693, -0.107, -0.201).finished();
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

TEST_CASE("a person's note goes after Box 2 and its tips, under its own heading, before the code-output instruction") {
    const auto p = prompt_set::load(std::filesystem::path(ELEMENTAL_SOURCE_DIR) / "prompts");
    const std::string box2 = format_feedback(p, box2_example());
    CHECK(with_human_note(p, box2, "") == box2);  // no note: the paper's message, byte for byte
    const std::string note = "The gait hops: drop forward_velocity.\n{not_a_placeholder}";
    const std::string got = with_human_note(p, box2, note);
    const auto tips = got.find("First analyse each existing feature");
    const auto head = got.find("Feedback from a person who watched the learned policy");
    const auto body = got.find(note);
    const auto code = got.find("The input of the feature function is");
    REQUIRE(tips != std::string::npos);
    REQUIRE(head != std::string::npos);
    REQUIRE(body != std::string::npos);
    REQUIRE(code != std::string::npos);
    CHECK(tips < head);
    CHECK(head < body);
    CHECK(body < code);
    // Everything else is the numeric feedback unchanged.
    const std::string block = human_note_block(p, note);
    CHECK(got.size() == box2.size() + block.size() + 1);
    // A message without the code-output instruction (a runtime failure) gets the block at its end.
    const std::string failed = runtime_failure_feedback("crash");
    CHECK(with_human_note(p, failed, "x") == failed + "\n" + human_note_block(p, "x"));
}

TEST_CASE("a note is recorded with its iteration, asked for once, and never added to replies recorded without one") {
    const auto root = std::filesystem::temp_directory_path() / ("elemental_note_test_" + std::to_string(::getpid()));
    std::filesystem::remove_all(root);
    const run_dir dir(root);
    int asked = 0;
    const note_provider ask = [&](const note_request& q) {
        ++asked;
        CHECK(q.iteration == 1);
        CHECK(q.best_dir == "iter_0/sample_1");
        CHECK(q.policy_picture == root / "iter_0/sample_1/policy.png");
        return std::string("\n  drop pole_angle_smallness\r\n\n");
    };
    CHECK(note_for_iteration(dir, 1, "iter_0/sample_1", "box2", ask) == "drop pole_angle_smallness");
    CHECK(read_file(root / "iter_1/note.md") == "drop pole_angle_smallness\n");
    CHECK(note_for_iteration(dir, 1, "iter_0/sample_1", "box2", ask) == "drop pole_angle_smallness");  // recorded: not asked again
    CHECK(asked == 1);
    dir.write_json("iter_2/replies.json", {{"replies", {"r"}}});
    CHECK(note_for_iteration(dir, 2, "iter_1/sample_0", "box2", ask).empty());  // replies recorded without a note
    CHECK(asked == 1);
    CHECK(note_for_iteration(dir, 3, "iter_2/sample_0", "box2", [](const note_request&) { return std::string(" \n"); }).empty());
    CHECK_FALSE(std::filesystem::exists(root / "iter_3/note.md"));  // a blank note is no note
    std::filesystem::remove_all(root);
}

TEST_CASE("--ask shows the feedback and the picture, and reads the note up to a line holding a dot") {
    const auto p = prompt_set::load(std::filesystem::path(ELEMENTAL_SOURCE_DIR) / "prompts");
    const std::string box2 = format_feedback(p, box2_example());
    std::istringstream in("the pole wobbles\ndrop uprightness\n.\nnot read\n");
    std::ostringstream out;
    const std::string note = ask_note(in, out, note_request{2, "iter_1/sample_0", box2, "/nowhere/policy.png"}, p);
    CHECK(note == "the pole wobbles\ndrop uprightness\n");
    const std::string shown = out.str();
    CHECK(shown.find("IRL feature weights: {'forward_velocity': 0.693") != std::string::npos);
    CHECK(shown.find("iter_1/sample_0") != std::string::npos);
    CHECK(shown.find("the picture of its policy: (none") != std::string::npos);
    CHECK(shown.find("The input of the feature function is") == std::string::npos);  // the instruction is for the model
    std::istringstream eof("typed, then Ctrl-D");
    CHECK(ask_note(eof, out, note_request{1, "iter_0/sample_0", box2, ""}, p) == "typed, then Ctrl-D\n");
}
