#include <elemental/loop/feedback.hpp>
#include <elemental/loop/human_note.hpp>
#include <elemental/vlm/offline/features.hpp>

#include <doctest/doctest.h>

#include <algorithm>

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
    CHECK(v0.size() < fs.size());
    for (const auto& f : v0) CHECK(f.name != fs[0].name);  // dropped feature 0
    REQUIRE(v0.size() >= 2);
    CHECK(v0[0].name == fs[1].name);
    CHECK(v0[0].scale[0] == doctest::Approx(2 * fs[1].scale[0]).epsilon(1e-4));  // widened
    CHECK(v1[0].scale[0] == doctest::Approx(0.5 * fs[1].scale[0]).epsilon(1e-4)); // narrowed
    CHECK(v0[1].scale[0] == doctest::Approx(fs[2].scale[0]).epsilon(1e-4));       // matched: kept
    CHECK(r.choices[0].text.find("near zero (tip 3), dropped") != std::string::npos);
}

namespace {
// angle: limited to +-1.5, starts at 0.2 and is brought to 0; speed: no limit, starts at 1 and
// is brought to 0; offset: no limit, moved from 0 to 0.5 and held there.
task_spec settle_spec() {
    task_spec s;
    s.name = "settle";
    s.obs_dim = 3;
    s.act_dim = 1;
    s.layout = {{"angle", 0, 1, "rad; fails beyond +-1.5", -1.5, 1.5}, {"speed", 1, 2, "m/s"}, {"offset", 2, 3, "m"}};
    return s;
}
std::vector<Eigen::MatrixXf> settle_demos() {
    std::vector<Eigen::MatrixXf> out;
    for (int k = 0; k < 2; ++k) {
        Eigen::MatrixXf t(3, 40);
        for (int i = 0; i < 40; ++i) {
            const float decay = std::exp(-0.3f * static_cast<float>(i));
            const float wiggle = 0.001f * static_cast<float>((i * 7 + k) % 3 - 1);
            t(0, i) = 0.2f * decay + wiggle;
            t(1, i) = 1.0f * decay + wiggle;
            t(2, i) = 0.5f * (1.0f - decay) + wiggle;
        }
        out.push_back(t);
    }
    return out;
}
Eigen::VectorXd three(double a, double b, double c) {
    Eigen::VectorXd v(3);
    v << a, b, c;
    return v;
}
const vlm::offline_feature& named(const std::vector<vlm::offline_feature>& fs, const std::string& name) {
    for (const auto& f : fs)
        if (f.name == name) return f;
    FAIL("no feature " << name);
    return fs.front();
}
} // namespace

TEST_CASE("offline drafts centre on where the demonstration settles and scale by its range or the task's limit") {
    vlm::offline_backend b(settle_spec(), settle_demos());
    std::string prose;
    const auto fs = b.draft(0, prose);
    REQUIRE(fs.size() == 3);
    // A field with a failure limit: a smooth margin (flat at the centre) scaled to the limit.
    const auto& angle = named(fs, "angle_smallness");
    CHECK(angle.kind == vlm::offline_feature::form::gaussian);
    CHECK(angle.center[0] == doctest::Approx(0.0));
    CHECK(angle.scale[0] == doctest::Approx(1.5));
    // No limit: linear in |deviation| over the demonstration's whole range, start included.
    const auto& speed = named(fs, "speed_smallness");
    CHECK(speed.kind == vlm::offline_feature::form::triangle);
    CHECK(speed.center[0] == doctest::Approx(0.0));
    CHECK(speed.scale[0] == doctest::Approx(1.0).epsilon(0.01));
    // Held away from zero once settled: centred there (not on the mean over the whole episode).
    const auto& offset = named(fs, "offset_closeness");
    CHECK(offset.center[0] == doctest::Approx(0.5).epsilon(0.01));
    CHECK(offset.scale[0] == doctest::Approx(0.5).epsilon(0.02));
    // The source computes what the spec says: 1 - min(|z|, 1).
    const std::string src = vlm::offline_source(fs);
    CHECK(src.find("1.0f - std::min(std::abs(z), 1.0f)") != std::string::npos);
    CHECK(vlm::parse_offline_spec(src)[1].kind == vlm::offline_feature::form::triangle);
    // Families 1 and 2 keep the same centres and scales in their own forms.
    const auto f1 = b.draft(1, prose);
    CHECK(named(f1, "speed_smallness").kind == vlm::offline_feature::form::gaussian);
    CHECK(named(f1, "angle_smallness").scale[0] == doctest::Approx(1.5));
    const auto f2 = b.draft(2, prose);
    CHECK(named(f2, "offset_closeness").kind == vlm::offline_feature::form::cauchy);
}

TEST_CASE("offline reflection: tip 3 reads a weight by its share of the reward's variation, and keeps two features") {
    vlm::offline_backend b(settle_spec(), settle_demos());
    vlm::conversation c{vlm::text_message("system", "sys"), vlm::text_message("user", "write features")};
    const std::string first = b.complete(c, 1).choices[0].text;
    const auto fs = vlm::parse_offline_spec(first);
    REQUIRE(fs.size() == 3);  // angle (flat margin to +-1.5), speed, offset
    // The feature values over the demonstration states, as the module computes them.
    const auto demos = settle_demos();
    CHECK(vlm::offline_value(fs[1], demos[0].col(0).data()) == doctest::Approx(1.0f - demos[0](1, 0) / fs[1].scale[0]));
    auto reflect_with = [&](Eigen::VectorXd w) {
        feedback_data d;
        for (const auto& f : fs) d.names.push_back(f.name);
        d.demo_means = Eigen::VectorXd::Constant(3, 0.9);
        d.policy_means = Eigen::VectorXd::Constant(3, 0.9);
        d.weights = std::move(w);
        vlm::conversation r = c;
        r.push_back(vlm::text_message("assistant", first));
        r.push_back(vlm::text_message("user", format_feedback(prompt_set::load(std::filesystem::path(ELEMENTAL_SOURCE_DIR) / "prompts"), d)));
        return b.complete(r, 1).choices[0].text;
    };
    // The angle margin is nearly flat over the demonstration (|angle| <= 0.2 of a 1.5 scale): a
    // large weight on it still moves the reward less than the small weights on speed and offset.
    const std::string r1 = reflect_with(three(0.8, 0.1, 0.1));
    const auto v1 = vlm::parse_offline_spec(r1);
    REQUIRE(v1.size() == 2);
    CHECK(v1[0].name == "speed_smallness");
    CHECK(v1[1].name == "offset_closeness");
    CHECK(r1.find("angle_smallness: weight 0.8 moves") != std::string::npos);
    CHECK(r1.find("near zero (tip 3), dropped") != std::string::npos);
    // Weights that make every share sizeable (the flat feature's weight large enough): all kept.
    CHECK(vlm::parse_offline_spec(reflect_with(three(0.99, 0.005, 0.005))).size() == 3);
    // A single dominant share: the two largest are kept all the same.
    const auto v3 = vlm::parse_offline_spec(reflect_with(three(0.0, 0.999, 0.001)));
    REQUIRE(v3.size() == 2);
    CHECK(v3[0].name == "speed_smallness");
}

TEST_CASE("offline reflection reads a person's directives: drop, keep and rescale win over the tips, other lines are reported") {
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
    d.policy_means(1) = 0.2;  // feature 1 mismatched: tip 2a would rescale it
    d.weights = Eigen::VectorXd::Constant(n, 0.2);
    d.weights(0) = 0.001;     // feature 0 near zero: tip 3 would drop it
    d.weights(3) = 0.9;       // feature 3 weighs most
    const auto p = prompt_set::load(std::filesystem::path(ELEMENTAL_SOURCE_DIR) / "prompts");
    const std::string note = "The learned cart drifts.\n- drop `" + fs[3].name + "`\n* Keep: " + fs[0].name + "\nrescale " + fs[1].name +
                             " x3\ndrop no_such_feature\nrescale " + fs[2].name + " -1\n";
    c.push_back(vlm::text_message("assistant", first));
    c.push_back(vlm::text_message("user", with_human_note(p, format_feedback(p, d), note)));
    const auto r = b.complete(c, 3);
    for (int k = 0; k < 3; ++k) {
        const auto v = vlm::parse_offline_spec(r.choices[k].text);
        for (const auto& f : v) CHECK(f.name != fs[3].name);                         // dropped, as asked
        CHECK(named(v, fs[0].name).scale[0] == doctest::Approx(fs[0].scale[0]));     // kept as it was
        CHECK(named(v, fs[1].name).scale[0] == doctest::Approx(3 * fs[1].scale[0])); // rescaled x3, not by tip 2a
        const std::string& t = r.choices[k].text;
        CHECK(t.find("dropped, as the person's note asks (drop " + fs[3].name + ")") != std::string::npos);
        CHECK(t.find("the note names no_such_feature, which the previous function does not have") != std::string::npos);
        CHECK(t.find("not read (the offline engineer reads only drop / keep / rescale lines): The learned cart drifts.") != std::string::npos);
        CHECK(t.find("not read (the offline engineer reads only drop / keep / rescale lines): rescale " + fs[2].name + " -1") !=
              std::string::npos);
    }
    // Without the note the same feedback keeps feature 3 and drops feature 0 (tip 3).
    c.back() = vlm::text_message("user", format_feedback(p, d));
    const auto plain = vlm::parse_offline_spec(b.complete(c, 1).choices[0].text);
    CHECK(std::any_of(plain.begin(), plain.end(), [&](const vlm::offline_feature& f) { return f.name == fs[3].name; }));
    CHECK(std::none_of(plain.begin(), plain.end(), [&](const vlm::offline_feature& f) { return f.name == fs[0].name; }));
}
