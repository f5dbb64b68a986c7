#include <elemental/loop/feedback.hpp>
#include <elemental/vlm/offline.hpp>

#include <doctest/doctest.h>

using namespace elemental;

namespace {
task_spec toy_spec() {
    task_spec s;
    s.name = "toy";
    s.obs_dim = 12;
    s.act_dim = 1;
    s.layout = {{"height", 0, 1, "m"}, {"velocity", 1, 4, "m/s"}, {"joints", 4, 12, "scaled"}};
    return s;
}
Eigen::MatrixXf toy_demo() {
    Eigen::MatrixXf d(12, 50);
    for (int t = 0; t < 50; ++t)
        for (int i = 0; i < 12; ++i) d(i, t) = (i == 1 ? 2.0f : 0.1f * i) + 0.01f * static_cast<float>((t * 7 + i) % 5);
    return d;
}
} // namespace

TEST_CASE("offline drafts: deterministic, distinct per sample, in the contract, and say what they are") {
    vlm::offline_backend b(toy_spec(), toy_demo());
    CHECK_FALSE(b.is_language_model());
    vlm::conversation c{vlm::text_message("system", "sys"), vlm::text_message("user", "write features")};
    const auto r1 = b.complete(c, 3);
    const auto r2 = b.complete(c, 3);
    REQUIRE(r1.choices.size() == 3);
    for (int k = 0; k < 3; ++k) {
        CHECK(r1.choices[k].text == r2.choices[k].text);
        CHECK(r1.choices[k].text.find("```cpp") != std::string::npos);
        CHECK(r1.choices[k].text.find("void compute_feature(const float* obs_buf, elemental::Features& f)") != std::string::npos);
        CHECK(r1.choices[k].text.find("not a language model") != std::string::npos);
    }
    CHECK(r1.choices[0].text != r1.choices[1].text);
    CHECK(r1.choices[1].text != r1.choices[2].text);
    // Family 1 adds a linear feature for the velocity the demo holds away from zero (2 m/s).
    CHECK(r1.choices[1].text.find("velocity_0_along_demo") != std::string::npos);
    // Family 2 aggregates the 8-wide joint field into one feature.
    CHECK(r1.choices[2].text.find("joints_closeness") != std::string::npos);
    CHECK(r1.choices[2].text.find("joints_0_closeness") == std::string::npos);
}

TEST_CASE("offline spec lines round-trip") {
    vlm::offline_backend b(toy_spec(), toy_demo());
    std::string prose;
    const auto fs = b.draft(1, prose);
    const auto back = vlm::parse_offline_spec(vlm::offline_source(fs));
    REQUIRE(back.size() == fs.size());
    for (std::size_t i = 0; i < fs.size(); ++i) {
        CHECK(back[i].name == fs[i].name);
        CHECK(back[i].kind == fs[i].kind);
        CHECK(back[i].index == fs[i].index);
        CHECK(back[i].scale[0] == doctest::Approx(fs[i].scale[0]).epsilon(1e-4));
    }
}

TEST_CASE("offline reflection applies the tips: drops near-zero weights, rescales mismatches") {
    vlm::offline_backend b(toy_spec(), toy_demo());
    vlm::conversation c{vlm::text_message("system", "sys"), vlm::text_message("user", "write features")};
    const std::string first = b.complete(c, 1).choices[0].text;
    const auto fs = vlm::parse_offline_spec(first);
    REQUIRE(fs.size() >= 4);
    feedback_data d;
    for (const auto& f : fs) d.names.push_back(f.name);
    const auto n = static_cast<Eigen::Index>(fs.size());
    d.demo_means = Eigen::VectorXd::Constant(n, 0.9);
    d.policy_means = Eigen::VectorXd::Constant(n, 0.88);
    d.policy_means(1) = 0.2;  // feature 1 mismatched
    d.weights = Eigen::VectorXd::Constant(n, 0.2);
    d.weights(0) = 0.001;     // feature 0 near zero
    const auto fb = format_feedback(prompt_set::load(std::filesystem::path(ELEMENTAL_SOURCE_DIR) / "prompts"), d);
    c.push_back(vlm::text_message("assistant", first));
    c.push_back(vlm::text_message("user", fb));
    const auto r = b.complete(c, 3);
    const auto v0 = vlm::parse_offline_spec(r.choices[0].text);
    const auto v1 = vlm::parse_offline_spec(r.choices[1].text);
    CHECK(v0.size() == fs.size() - 1);  // dropped feature 0
    CHECK(v0[0].name == fs[1].name);
    CHECK(v0[0].scale[0] == doctest::Approx(2 * fs[1].scale[0]).epsilon(1e-4));  // widened
    CHECK(v1[0].scale[0] == doctest::Approx(0.5 * fs[1].scale[0]).epsilon(1e-4)); // narrowed
    CHECK(v0[1].scale[0] == doctest::Approx(fs[2].scale[0]).epsilon(1e-4));       // matched: kept
    CHECK(r.choices[0].text.find("near zero (tip 3): dropped") != std::string::npos);
}
