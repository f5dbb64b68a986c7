// Demonstrations: NPY encoding, rollout of a hand-written balancing controller, save/load
// round trip, one clear error line for every kind of damaged or mismatched file, same seed =>
// same bytes, the text demo, the composer's arithmetic, the visual demo's pixels, and the
// `elemental demos` command end to end, and the same bytes from it as from this program.
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/atomic_file.hpp>
#include <elemental/demo/composer.hpp>
#include <elemental/demo/dataset.hpp>
#include <elemental/demo/npy.hpp>
#include <elemental/demo/rollout.hpp>
#include <elemental/demo/text_demo.hpp>
#include <elemental/demo/visual_demo.hpp>
#include <tasks/ant/ant.hpp>
#include <tasks/cartpole/cartpole.hpp>
#include <examples/cli/demos.hpp>

#include <doctest/doctest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numeric>

using namespace elemental;
namespace fs = std::filesystem;

namespace {

/// A PD controller that balances the cartpole (gains found by a sweep: 32 worlds, all 499 steps).
policy_fn pd_controller() {
    return [](const Eigen::MatrixXf& o, Eigen::MatrixXf& a) {
        for (Eigen::Index i = 0; i < o.cols(); ++i)
            a(0, i) = std::clamp(0.02f * o(0, i) + 0.05f * o(1, i) + 0.5f * o(2, i) + 0.1f * o(3, i), -1.0f, 1.0f);
    };
}

fs::path scratch(const std::string& name) {
    const fs::path p = fs::path(ELEMENTAL_TEST_BINARY_DIR) / "demo_test" / name;
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

std::string slurp(const fs::path& p) { return read_file(p); }
void spit(const fs::path& p, const std::string& s) { std::ofstream(p, std::ios::binary) << s; }

const task_spec& cartpole_spec() {
    static const task_spec s = tasks::cartpole::make_spec({});
    return s;
}

demo_set pd_demos(std::uint64_t seed = 7, int n = 3) {
    rollout_options ro;
    ro.num_demos = n;
    ro.seed = seed;
    ro.policy_name = "pd";
    return rollout_demos<tasks::cartpole>({}, pd_controller(), ro);
}

/// The tag and the message of the io_error that loading `dir` throws.
std::pair<std::string, std::string> load_error_of(const fs::path& dir, const task_spec* spec = &cartpole_spec()) {
    try {
        load_demos(dir, spec);
    } catch (const io_error& e) {
        return {e.tag(), e.what()};
    }
    return {"", "no error"};
}

} // namespace

TEST_CASE("NPY v1.0: 64-byte aligned header numpy reads, and back") {
    const std::vector<float> v = {1.5f, -2.0f, 3.25f, 4.0f, 5.0f, 6.0f};
    const std::string b = npy::encode_f32({3, 2}, v.data(), v.size());
    CHECK(b.compare(0, 8, std::string("\x93NUMPY\x01\x00", 8)) == 0);
    const std::size_t hlen = static_cast<unsigned char>(b[8]) | (static_cast<unsigned char>(b[9]) << 8);
    CHECK((10 + hlen) % 64 == 0);
    CHECK(b[10 + hlen - 1] == '\n');
    CHECK(b.find("{'descr': '<f4', 'fortran_order': False, 'shape': (3, 2), }") == 10);
    const auto a = npy::decode(b, "x.npy");
    CHECK(a.shape == std::vector<std::int64_t>{3, 2});
    CHECK(npy::as_f32(a, "x.npy") == v);
    const std::int32_t l[2] = {499, 17};
    const std::string li = npy::encode_i32({2}, l, 2);
    CHECK(li.find("'shape': (2,), }") != std::string::npos);
    CHECK(npy::as_i32(npy::decode(li, "l.npy"), "l.npy") == std::vector<std::int32_t>{499, 17});
    CHECK_THROWS_WITH_AS(npy::decode(b.substr(0, b.size() - 3), "x.npy"),
                         "[elemental.io.demo_truncated] x.npy: truncated: shape (3, 2) needs 24 data bytes, the file has 21",
                         io_error);
    CHECK_THROWS_WITH_AS(npy::decode("hello world", "y.npy"),
                         "[elemental.io.demo_npy] y.npy: not an NPY file (missing the \\x93NUMPY magic)", io_error);
}

TEST_CASE("rollout of a balancing controller: full episodes, consistent arrays") {
    const demo_set d = pd_demos(7, 3);
    REQUIRE(d.size() == 3);
    CHECK(d.task == "cartpole");
    CHECK(d.obs_dim == 4);
    CHECK(d.act_dim == 1);
    const auto st = d.stats();
    for (int i = 0; i < 3; ++i) {
        const auto& t = d.trajectories[static_cast<std::size_t>(i)];
        CHECK(t.length() == 499); // the time limit: max_episode_length - 1
        CHECK(t.timeout);
        CHECK(t.episode_return() > 490);
        CHECK(t.actions.cwiseAbs().maxCoeff() <= 1.0f);
        // next_obs of step t is obs of step t + 1 within an episode.
        CHECK((t.next_obs.leftCols(t.length() - 1) - t.obs.rightCols(t.length() - 1)).cwiseAbs().maxCoeff() == 0.0f);
        CHECK(d.success_of(i) == 499);
    }
    CHECK(st.total_steps == 3 * 499);
    CHECK(st.mean_success == doctest::Approx(499));
    CHECK(d.states().cols() == 3 * 499);
    // Different worlds start differently (seeded per world).
    CHECK(d.trajectories[0].obs.col(0) != d.trajectories[1].obs.col(0));

    // A random policy drops the pole: short episodes that end in failure.
    rollout_options ro;
    ro.num_demos = 4;
    const demo_set r = rollout_demos<tasks::cartpole>({}, random_policy(3), ro);
    for (const auto& t : r.trajectories) {
        CHECK(t.length() < 200);
        CHECK_FALSE(t.timeout);
        CHECK(t.rewards[t.length() - 1] == doctest::Approx(-2.0));
    }
}

TEST_CASE("sampled actions through policy_from are seeded, a policy without sample() is refused") {
    struct noisy {
        void act(const Eigen::MatrixXf& o, Eigen::MatrixXf& a) { a.setZero(o.rows() ? 1 : 0, o.cols()); }
        void sample(const Eigen::MatrixXf& o, Eigen::MatrixXf& a, rng& g) {
            a.resize(1, o.cols());
            for (Eigen::Index i = 0; i < o.cols(); ++i) a(0, i) = 0.5f * normal(g);
        }
    };
    auto run = [](std::uint64_t seed) {
        rollout_options ro;
        ro.num_demos = 2;
        ro.seed = seed;
        ro.action_mode = "sample";
        return rollout_demos<tasks::cartpole>({}, policy_from(noisy{}, "sample", seed), ro);
    };
    const auto a = run(5), b = run(5), c = run(6);
    CHECK(a.trajectories[0].actions == b.trajectories[0].actions);
    CHECK(a.trajectories[0].actions.leftCols(5) != c.trajectories[0].actions.leftCols(5));
    CHECK(a.trajectories[0].actions.cwiseAbs().maxCoeff() > 0.0f);
    struct mean_only {
        void act(const Eigen::MatrixXf&, Eigen::MatrixXf& a) { a.setZero(); }
    };
    CHECK_THROWS_WITH_AS(policy_from(mean_only{}, "sample", 1),
                         "[elemental.config.choice] demos.actions = \"sample\" but this policy has no sample()", config_error);
    const policy_fn wrong = [](const Eigen::MatrixXf& o, Eigen::MatrixXf& a) { a.setZero(2, o.cols()); };
    rollout_options ro;
    ro.num_demos = 2;
    CHECK_THROWS_WITH_AS(rollout_demos<tasks::cartpole>({}, wrong, ro),
                         "[elemental.demo.policy_shape] the policy returned 2x2 actions, expected 1x2", config_error);
}

TEST_CASE("save and load round trip, and the same seed gives the same bytes") {
    const demo_set d = pd_demos(7, 3);
    const fs::path a = scratch("roundtrip_a"), b = scratch("roundtrip_b"), c = scratch("roundtrip_c");
    save_demos(a, d);
    save_demos(b, pd_demos(7, 3));
    save_demos(c, pd_demos(8, 3));
    for (const char* f : {"demos.json", "observations.npy", "next_observations.npy", "actions.npy", "rewards.npy",
                          "success.npy", "episode_lengths.npy"}) {
        CAPTURE(f);
        CHECK(slurp(a / f) == slurp(b / f));
    }
    CHECK(slurp(a / "observations.npy") != slurp(c / "observations.npy"));

    const demo_set back = load_demos(a, cartpole_spec());
    REQUIRE(back.size() == d.size());
    for (int i = 0; i < d.size(); ++i) {
        const auto& x = d.trajectories[static_cast<std::size_t>(i)];
        const auto& y = back.trajectories[static_cast<std::size_t>(i)];
        CHECK(x.obs == y.obs);
        CHECK(x.next_obs == y.next_obs);
        CHECK(x.actions == y.actions);
        CHECK(x.rewards == y.rewards);
        CHECK(x.success == y.success);
        CHECK(x.timeout == y.timeout);
    }
    CHECK(back.policy == "pd");
    // Without a spec the layout and the success metric come from the header.
    const demo_set plain = load_demos(a);
    REQUIRE(plain.layout.size() == 4);
    CHECK(plain.layout[2].name == "pole_angle");
    CHECK(plain.success == success_kind::episode_length);
    CHECK(plain.trajectories[2].next_obs == d.trajectories[2].next_obs);
    CHECK(back.seed == 7);
    CHECK(back.stats().lengths == d.stats().lengths);
    const json h = json::parse(slurp(a / "demos.json"));
    CHECK(h["format"] == "elemental.demos");
    CHECK(h["version"] == 1);
    CHECK(h["episode_lengths"] == json::array({499, 499, 499}));
    CHECK(h["success"]["name"] == "mean episode length");
}

TEST_CASE("damaged or mismatched demonstrations give one line naming the file and the problem") {
    const fs::path good = scratch("good");
    save_demos(good, pd_demos(7, 2));
    auto copy = [&](const std::string& name) {
        const fs::path p = scratch(name);
        fs::copy(good, p, fs::copy_options::overwrite_existing | fs::copy_options::recursive);
        return p;
    };
    auto one_line = [](const std::string& msg) { return msg.find('\n') == std::string::npos; };

    SUBCASE("truncated array") {
        const fs::path p = copy("truncated");
        const std::string obs = slurp(p / "observations.npy");
        spit(p / "observations.npy", obs.substr(0, obs.size() - 100));
        const auto [tag, msg] = load_error_of(p);
        CHECK(tag == "elemental.io.demo_truncated");
        CHECK(msg.find((p / "observations.npy").string()) != std::string::npos);
        CHECK(msg.find("truncated: shape (998, 4) needs 15968 data bytes, the file has 15868") != std::string::npos);
        CHECK(one_line(msg));
    }
    SUBCASE("another task's dimensions") {
        task_spec other = cartpole_spec();
        other.obs_dim = 5;
        const auto [tag, msg] = load_error_of(good, &other);
        CHECK(tag == "elemental.io.demo_shape");
        CHECK(msg == "[elemental.io.demo_shape] " + (good / "demos.json").string() +
                         ": obs_dim 4 / act_dim 1 but task cartpole has 5 / 1 (recorded with another version of the task?)");
        other = cartpole_spec();
        other.name = "ant";
        CHECK(load_error_of(good, &other).first == "elemental.io.demo_task");
    }
    SUBCASE("array of the wrong shape") {
        const fs::path p = copy("shape");
        const std::vector<float> v(998 * 3, 0.0f);
        spit(p / "observations.npy", npy::encode_f32({998, 3}, v.data(), v.size()));
        const auto [tag, msg] = load_error_of(p);
        CHECK(tag == "elemental.io.demo_shape");
        CHECK(msg == "[elemental.io.demo_shape] " + (p / "observations.npy").string() +
                         ": shape (998, 3), expected (998, 4) from demos.json");
    }
    SUBCASE("newer format version") {
        const fs::path p = copy("version");
        json h = json::parse(slurp(p / "demos.json"));
        h["version"] = 2;
        spit(p / "demos.json", h.dump());
        const auto [tag, msg] = load_error_of(p);
        CHECK(tag == "elemental.io.demo_version");
        CHECK(msg.find("format version 2 is not the version this build reads (1)") != std::string::npos);
    }
    SUBCASE("lengths that do not add up") {
        const fs::path p = copy("lengths");
        json h = json::parse(slurp(p / "demos.json"));
        h["episode_lengths"] = {499, 400};
        spit(p / "demos.json", h.dump());
        CHECK(load_error_of(p).second.find("episode_lengths sum to 899, total_steps is 998") != std::string::npos);
    }
    SUBCASE("missing files") {
        const fs::path p = copy("missing");
        fs::remove(p / "rewards.npy");
        auto [tag, msg] = load_error_of(p);
        CHECK(tag == "elemental.io.demo_missing");
        CHECK(msg.find((p / "rewards.npy").string()) != std::string::npos);
        std::tie(tag, msg) = load_error_of(scratch("empty"));
        CHECK(tag == "elemental.io.demo_missing");
        CHECK(msg.find("elemental demos --task <task>") != std::string::npos);
    }
    SUBCASE("non-finite values and broken JSON") {
        const fs::path p = copy("nan");
        std::string r = slurp(p / "rewards.npy");
        const float nan = std::numeric_limits<float>::quiet_NaN();
        std::memcpy(r.data() + r.size() - 4 * 3, &nan, 4);
        spit(p / "rewards.npy", r);
        auto [tag, msg] = load_error_of(p);
        CHECK(tag == "elemental.io.demo_nonfinite");
        CHECK(msg.find("row 995") != std::string::npos);
        spit(p / "demos.json", "{\"format\": ");
        std::tie(tag, msg) = load_error_of(p);
        CHECK(tag == "elemental.io.demo_header");
        CHECK(one_line(msg));
    }
}

TEST_CASE("demo and picture settings from JSON: defaults, ranges, unknown keys") {
    const auto ro = rollout_options::from_json(json{{"num_demos", 3}, {"seed", 9}, {"actions", "sample"}});
    CHECK(ro.num_demos == 3);
    CHECK(ro.seed == 9);
    CHECK(ro.action_mode == "sample");
    CHECK(rollout_options::from_json(json()).num_demos == 5);
    CHECK_THROWS_WITH_AS(rollout_options::from_json(json{{"num_demo", 3}}),
                         "[elemental.config.unknown_key] demos.num_demo is not a known setting", config_error);
    const auto vo = demo::visual_options::from_json(json{{"kind", "keyframes"}, {"frames", 5}});
    CHECK(vo.kind == visual_demo_kind::keyframes);
    CHECK(vo.frames == 5);
    CHECK_FALSE(demo::visual_options::from_json(json()).kind.has_value());
    CHECK_THROWS_WITH_AS(demo::visual_options::from_json(json{{"supersample", 8}}),
                         "[elemental.config.range] visual.supersample = 8 is outside [1, 4]", config_error);
}

TEST_CASE("text demo: ten evenly subsampled states with the layout's names") {
    const demo_set d = pd_demos(7, 1);
    const std::string t = demo::text_demo(d);
    MESSAGE(t);
    CHECK(std::count(t.begin(), t.end(), '\n') == 11);
    CHECK(t.find("10 states evenly subsampled from a demonstration of 499 steps") == 0);
    CHECK(t.find("\nstep 0: cart_position=") != std::string::npos);
    CHECK(t.find("\nstep 498: ") != std::string::npos);
    CHECK(t.find("pole_angular_velocity=") != std::string::npos);
    // Multi-index fields print as lists; unclaimed indices by number.
    const float obs[5] = {1, 2, 3, 4, 5};
    const std::vector<obs_field> layout = {{"pos", 0, 3, ""}, {"speed", 3, 4, ""}};
    CHECK(demo::describe_observation(obs, 5, layout) == "pos=[1, 2, 3], speed=4, obs[4]=5");
}

TEST_CASE("composer: even sampling, fainter earlier frames, premultiplied edges, tiles") {
    CHECK(demo::evenly_spaced(499, 8) == std::vector<int>{0, 71, 142, 213, 285, 356, 427, 498});
    CHECK(demo::evenly_spaced(3, 8) == std::vector<int>{0, 1, 2});
    CHECK(demo::at_fractions(100, {0, 1.0 / 3, 2.0 / 3, 1}) == std::vector<int>{0, 33, 66, 99});
    CHECK_THROWS_AS(demo::at_fractions(10, {1.5}), config_error);

    render::image bg(4, 1), f0(4, 1), f1(4, 1);
    bg.fill(200, 200, 200, 0);
    f0 = bg;
    f1 = bg;
    // Frame 0 covers pixel 0 fully, frame 1 covers pixel 1 fully and pixel 2 half (an edge).
    auto set = [](render::image& im, int x, std::array<int, 4> c) {
        for (int k = 0; k < 4; ++k) im.at(x, 0)[k] = static_cast<std::uint8_t>(c[static_cast<std::size_t>(k)]);
    };
    set(f0, 0, {0, 0, 100, 255});
    set(f1, 1, {100, 0, 0, 255});
    set(f1, 2, {150, 100, 100, 128}); // half robot (100, 0, 0) over half background (200, 200, 200)
    const auto out = demo::superimpose(bg, {f0, f1}, 0.25);
    // Frame 0 enters at 25 %: 0.75 * 200 + 0.25 * 0 and 0.75 * 200 + 0.25 * 100.
    CHECK(out.at(0, 0)[0] == 150);
    CHECK(out.at(0, 0)[2] == 175);
    CHECK(out.at(1, 0)[0] == 100); // the last frame is opaque
    CHECK(out.at(1, 0)[1] == 0);
    CHECK(std::abs(out.at(2, 0)[0] - 150) <= 1); // the edge composites back to the frame's own pixel
    CHECK(std::abs(out.at(2, 0)[1] - 100) <= 1);
    CHECK(out.at(3, 0)[0] == 200);
    CHECK(out.at(3, 0)[3] == 255);

    const auto tiled = demo::tile({f0, f1, f0, f1}, 2, {0.0, 0.5, 0.75, 1.0});
    CHECK(tiled.width == 2 * 4 + 2);
    CHECK(tiled.height == 2 * 1 + 2);
    CHECK_THROWS_AS(demo::superimpose(bg, {render::image(3, 1)}), config_error);
}

TEST_CASE("visual demo of the cartpole: cart and pole plainly visible, nothing clipped, keyframes tile") {
    rollout_options ro;
    ro.num_demos = 2;
    ro.seed = 3;
    demo::visual_options vo;
    vo.width = vo.height = 256;
    const auto rec = demo::record_demos<tasks::cartpole>({}, pd_controller(), ro, vo);
    CHECK(rec.demos.size() == 2);
    const auto& img = rec.picture;
    REQUIRE(img.width == 256);
    int blue = 0, orange = 0, border_robot = 0;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            const auto* p = img.at(x, y);
            const bool b = p[2] > p[0] + 60, o = p[0] > p[2] + 60;
            blue += b;
            orange += o;
            if ((b || o) && (x == 0 || y == 0 || x == img.width - 1 || y == img.height - 1)) ++border_robot;
        }
    MESSAGE("cart pixels " << blue << ", pole pixels " << orange);
    CHECK(blue > 2000);
    CHECK(orange > 400);
    CHECK(border_robot == 0);
    // A second recording with the same seed draws the same picture.
    CHECK(demo::record_demos<tasks::cartpole>({}, pd_controller(), ro, vo).picture.rgba == img.rgba);

    vo.kind = visual_demo_kind::keyframes;
    const auto keys = demo::record_demos<tasks::cartpole>({}, random_policy(1), ro, vo).picture;
    CHECK(keys.width == 256);
    CHECK(keys.height == 256);
    // Each of the four tiles shows the cart.
    for (int k = 0; k < 4; ++k) {
        int b = 0;
        for (int y = (k / 2) * 129; y < (k / 2) * 129 + 127; ++y)
            for (int x = (k % 2) * 129; x < (k % 2) * 129 + 127; ++x) b += keys.at(x, y)[2] > keys.at(x, y)[0] + 60;
        CAPTURE(k);
        // A 0.5 m cart seen from the keyframe camera covers 166-192 bluish pixels of a 127 x 127
        // tile on this machine's llvmpipe (2026-12-16); a tile without the cart has none.
        CHECK(b > 100);
    }
}

#ifdef ELEMENTAL_CLI_PATH
TEST_CASE("`elemental demos` writes five demonstrations and the pictures, the same seed, the same bytes") {
    const std::string cli = ELEMENTAL_CLI_PATH;
    REQUIRE_FALSE(cli.empty());
    const fs::path a = scratch("cli_a"), b = scratch("cli_b"), c = scratch("cli_c"), l = scratch("cli_linear");
    auto run = [&](const fs::path& out, int seed, const std::string& extra) {
        const std::string cmd = cli + " demos --task cartpole --out " + out.string() + " --seed " + std::to_string(seed) +
                                extra + " > " + (out / "log.txt").string() + " 2>&1";
        return std::system(cmd.c_str());
    };
    // The default policy is the task's committed expert, tasks/cartpole/expert.json.
    REQUIRE(run(a, 1, "") == 0);
    REQUIRE(run(b, 1, "") == 0);
    REQUIRE(run(c, 2, "") == 0);
    const demo_set d = load_demos(a, cartpole_spec());
    CHECK(d.size() == 5);
    CHECK(d.policy == "tasks/cartpole/expert.json");
    CHECK(d.stats().mean_length > 450); // the expert balances (its own evaluation: 499)
    for (const char* f : {"demos.json", "observations.npy", "next_observations.npy", "actions.npy", "rewards.npy",
                          "success.npy", "episode_lengths.npy", "visual_demo.png", "random_visual_demo.png",
                          "text_demo.txt"}) {
        CAPTURE(f);
        REQUIRE(fs::exists(a / f));
        CHECK(slurp(a / f) == slurp(b / f));
    }
    CHECK(slurp(a / "observations.npy") != slurp(c / "observations.npy"));
    CHECK(slurp(a / "visual_demo.png") != slurp(c / "visual_demo.png"));
    CHECK(slurp(a / "visual_demo.png").compare(0, 8, "\x89PNG\r\n\x1a\n") == 0);
    // A hand-written controller instead of the expert.
    REQUIRE(run(l, 1, " --policy linear:0.02,0.05,0.5,0.1 --num 2") == 0);
    const demo_set lin = load_demos(l, cartpole_spec());
    CHECK(lin.size() == 2);
    CHECK(lin.policy == "linear:0.02,0.05,0.5,0.1");
    // A bad policy argument is one clear line and a failing exit code.
    const std::string bad = cli + " demos --task cartpole --out " + c.string() + " --policy linear:1,2 2> " +
                            (c / "err.txt").string();
    CHECK(std::system(bad.c_str()) != 0);
    const std::string err = slurp(c / "err.txt");
    CHECK(err == "elemental: [elemental.config.policy] --policy linear:1,2 has 2 gains; task cartpole needs act_dim x "
                 "obs_dim = 4\n");
}

TEST_CASE("scripts/demo_summary.py reads what `elemental demos` writes: one line per demonstration") {
    const std::string cli = ELEMENTAL_CLI_PATH;
    REQUIRE_FALSE(cli.empty());
    const fs::path d = scratch("cli_summary");
    const std::string demos = cli + " demos --task cartpole --out " + d.string() +
                              " --policy linear:0.02,0.05,0.5,0.1 --num 3 --no-random-demo > " + (d / "log.txt").string() + " 2>&1";
    REQUIRE(std::system(demos.c_str()) == 0);
    const std::string script = std::string(ELEMENTAL_SOURCE_DIR) + "/scripts/demo_summary.py";
    const std::string sum = "python3 " + script + " " + d.string() + " --obs 0,2 > " + (d / "summary.txt").string() + " 2>&1";
    REQUIRE(std::system(sum.c_str()) == 0);
    const std::string text = slurp(d / "summary.txt");
    const demo_set set = load_demos(d, cartpole_spec());
    REQUIRE(set.size() == 3);
    CHECK(text.find("cartpole: 3 demonstrations of linear:0.02,0.05,0.5,0.1 (seed 1, mean actions)") != std::string::npos);
    for (int i = 0; i < 3; ++i) {
        // Each line's length and return are the saved trajectory's.
        const auto& t = set.trajectories[static_cast<std::size_t>(i)];
        char want[96];
        std::snprintf(want, sizeof want, "demo %d: length %d, return %.1f", i, static_cast<int>(t.length()),
                      static_cast<double>(t.rewards.sum()));
        CAPTURE(want);
        CHECK(text.find(want) != std::string::npos);
    }
    CHECK(text.find("obs[2] pole_angle first ") != std::string::npos);
    const std::string bad = "python3 " + script + " " + d.string() + " --obs 4 > " + (d / "bad.txt").string() + " 2>&1";
    CHECK(std::system(bad.c_str()) != 0);
    CHECK(slurp(d / "bad.txt") == "demo_summary: --obs 4 is outside [0, 3]\n");
}
#endif

TEST_CASE("Ant's demonstrations: this program and the command write the same bytes (other units, other -O)") {
    // The command is built -O3 in its own units; this program with ELEMENTAL_TEST_OPTIMIZATION
    // (-O2) and other code around the same functions. With FMA contraction off and no fast-math,
    // neither inlining nor the level may change a number: Ant's rollouts are chaotic, so a
    // difference in one rounding would show in the observations within a few hundred steps.
    const std::string cli = ELEMENTAL_CLI_PATH;
    REQUIRE_FALSE(cli.empty());
    const fs::path here = scratch("ant_here"), there = scratch("ant_cli");
    cli::demos_options o;
    o.task = "ant";
    o.out = here.string();
    o.num = 1;
    o.no_random = true;
    cli::demos_for<tasks::ant>(o);
    const std::string cmd = cli + " demos --task ant --num 1 --no-random-demo --out " + there.string() + " > " +
                            (there / "log.txt").string() + " 2>&1";
    REQUIRE(std::system(cmd.c_str()) == 0);
    const demo_set d = load_demos(here, tasks::ant::make_spec({}));
    CHECK(d.stats().lengths.at(0) > 200);  // long enough for a rounding difference to grow
    for (const char* f : {"demos.json", "observations.npy", "next_observations.npy", "actions.npy", "rewards.npy",
                          "success.npy", "episode_lengths.npy", "visual_demo.png", "text_demo.txt"}) {
        CAPTURE(f);
        REQUIRE(fs::exists(there / f));
        CHECK(slurp(here / f) == slurp(there / f));
    }
}

TEST_CASE("--best-of: the most successful of more episodes, the same trajectories and picture as in the full rollout, recorded") {
    // Random Cartpole episodes (success = length): 12 rolled out, the 3 longest kept in their order.
    rollout_options all;
    all.num_demos = 12;
    all.seed = 5;
    rollout_options best = all;
    best.num_demos = 3;
    best.best_of = 12;
    const demo_set full = rollout_demos<tasks::cartpole>({}, random_policy(2), all);
    const demo_set kept = rollout_demos<tasks::cartpole>({}, random_policy(2), best);
    REQUIRE(full.size() == 12);
    REQUIRE(kept.size() == 3);
    CHECK(full.rolled_out == 0);
    CHECK(kept.rolled_out == 12);
    std::vector<int> order(12);
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
        return full.trajectories[static_cast<std::size_t>(a)].length() > full.trajectories[static_cast<std::size_t>(b)].length();
    });
    std::vector<int> want(order.begin(), order.begin() + 3);
    std::sort(want.begin(), want.end());
    CHECK(full.most_successful(3) == want);
    for (int k = 0; k < 3; ++k) {
        CAPTURE(k);
        const auto& a = kept.trajectories[static_cast<std::size_t>(k)];
        const auto& b = full.trajectories[static_cast<std::size_t>(want[static_cast<std::size_t>(k)])];
        REQUIRE(a.length() == b.length());
        CHECK(a.obs == b.obs);
        CHECK(a.actions == b.actions);
    }
    MESSAGE("random lengths " << full.stats().mean_length << " on average, the kept three " << kept.stats().mean_length);
    CHECK(kept.stats().mean_success >= full.stats().mean_success);

    // On disk: the header says so, and it reads back.
    const fs::path dir = scratch("best_of");
    save_demos(dir, kept);
    const json h = json::parse(slurp(dir / "demos.json"));
    CHECK(h.at("selection") == json{{"kept", "most successful"}, {"rolled_out", 12}});
    CHECK(load_demos(dir, cartpole_spec()).rolled_out == 12);
    const fs::path off = scratch("best_of_off");
    save_demos(off, full);
    CHECK_FALSE(json::parse(slurp(off / "demos.json")).contains("selection"));

    // The picture: kept trajectory k is drawn as the full rollout's trajectory want[k] is.
    demo::visual_options vo;
    vo.width = vo.height = 96;
    const auto rec = demo::record_demos<tasks::cartpole>({}, random_policy(2), best, vo, demo::picture_choice::parse("1", "x"));
    CHECK(rec.demos.size() == 3);
    CHECK(rec.pictured == 1);
    const auto ref = demo::record_demos<tasks::cartpole>({}, random_policy(2), all, vo, {demo::picture_choice::index, want[1]});
    CHECK(rec.picture.rgba == ref.picture.rgba);

    // A selection smaller than the set is refused, from JSON too.
    rollout_options bad = best;
    bad.best_of = 2;
    CHECK_THROWS_AS(rollout_demos<tasks::cartpole>({}, random_policy(2), bad), config_error);
    CHECK_THROWS_AS(rollout_options::from_json(json{{"num_demos", 5}, {"best_of", 4}}), config_error);
    CHECK(rollout_options::from_json(json{{"num_demos", 5}, {"best_of", 0}}).episodes() == 5);
    CHECK(rollout_options::from_json(json{{"num_demos", 5}, {"best_of", 20}}).episodes() == 20);
}

#ifdef ELEMENTAL_CLI_PATH
TEST_CASE("`elemental demos --best-of`: the command keeps the most successful, says so, and refuses a selection below --num") {
    const std::string cli = ELEMENTAL_CLI_PATH;
    REQUIRE_FALSE(cli.empty());
    const fs::path d = scratch("cli_best_of"), f = scratch("cli_best_of_full");
    const std::string base = cli + " demos --task cartpole --policy random --seed 3 --no-random-demo --out ";
    REQUIRE(std::system((base + d.string() + " --num 2 --best-of 8 > " + (d / "log.txt").string() + " 2>&1").c_str()) == 0);
    REQUIRE(std::system((base + f.string() + " --num 8 > " + (f / "log.txt").string() + " 2>&1").c_str()) == 0);
    const demo_set kept = load_demos(d, cartpole_spec()), full = load_demos(f, cartpole_spec());
    REQUIRE(kept.size() == 2);
    CHECK(kept.rolled_out == 8);
    const std::vector<int> want = full.most_successful(2);
    for (int k = 0; k < 2; ++k)
        CHECK(kept.trajectories[static_cast<std::size_t>(k)].obs == full.trajectories[static_cast<std::size_t>(want[static_cast<std::size_t>(k)])].obs);
    CHECK(slurp(d / "log.txt").find("the 2 most successful of 8 episodes (--best-of)") != std::string::npos);
    const std::string sum = "python3 " + std::string(ELEMENTAL_SOURCE_DIR) + "/scripts/demo_summary.py " + d.string() + " > " +
                            (d / "summary.txt").string() + " 2>&1";
    REQUIRE(std::system(sum.c_str()) == 0);
    CHECK(slurp(d / "summary.txt").find("(seed 3, mean actions, the most successful of 8 episodes)") != std::string::npos);
    const std::string bad = base + d.string() + " --num 3 --best-of 2 2> " + (d / "err.txt").string();
    CHECK(std::system(bad.c_str()) != 0);
    CHECK(slurp(d / "err.txt") == "elemental: [elemental.config.range] --best-of 2 must be 0 (off) or at least --num 3\n");
}
#endif

TEST_CASE("picture choice: first, an index, best (highest success, then longest) and longest (then highest success), a bad name throws") {
    CHECK(demo::picture_choice::parse("first", "x").kind == demo::picture_choice::index);
    CHECK(demo::picture_choice::parse("first", "x").which == 0);
    CHECK(demo::picture_choice::parse("3", "x").which == 3);
    CHECK(demo::picture_choice::parse("best", "x").kind == demo::picture_choice::best);
    CHECK(demo::picture_choice::parse("longest", "x").kind == demo::picture_choice::longest);
    for (const std::string bad : {"", "-1", "2x", "worst"}) {
        CAPTURE(bad);
        try {
            (void)demo::picture_choice::parse(bad, "--picture-of");
            FAIL("a bad choice must throw");
        } catch (const config_error& e) {
            CHECK(std::string(e.what()).find("--picture-of = \"" + bad + "\"") != std::string::npos);
        }
    }
    // Random Cartpole episodes of different lengths: longest picks the longest; on an
    // episode-length task best is the same one. The picture is that trajectory's: recording it
    // by its index draws the same image.
    rollout_options ro;
    ro.num_demos = 4;
    ro.seed = 5;
    demo::visual_options vo;
    vo.width = vo.height = 96;
    const auto rec = demo::record_demos<tasks::cartpole>({}, random_policy(2), ro, vo, demo::picture_choice::parse("longest", "x"));
    int longest = 0;
    for (int i = 1; i < rec.demos.size(); ++i)
        if (rec.demos.trajectories[static_cast<std::size_t>(i)].length() > rec.demos.trajectories[static_cast<std::size_t>(longest)].length())
            longest = i;
    MESSAGE("lengths " << rec.demos.trajectories[0].length() << " " << rec.demos.trajectories[1].length() << " "
                       << rec.demos.trajectories[2].length() << " " << rec.demos.trajectories[3].length() << ", pictured " << rec.pictured);
    CHECK(rec.pictured == longest);
    const auto by_index = demo::record_demos<tasks::cartpole>({}, random_policy(2), ro, vo, {demo::picture_choice::index, longest});
    CHECK(by_index.picture.rgba == rec.picture.rgba);
    CHECK(demo::record_demos<tasks::cartpole>({}, random_policy(2), ro, vo, demo::picture_choice::parse("best", "x")).pictured == longest);
    // A hand-built set of a mean-per-step task: best is the highest mean, longest the longest.
    demo_set d;
    d.success = success_kind::mean_per_step;
    for (const auto& [len, value] : std::vector<std::pair<int, float>>{{5, -1.0f}, {9, -2.0f}, {3, -0.5f}, {9, -1.5f}}) {
        demo_trajectory t;
        t.obs.setZero(1, len);
        t.success = Eigen::VectorXf::Constant(len, value);
        d.trajectories.push_back(t);
    }
    CHECK(demo::picture_choice::parse("best", "x").pick(d) == 2);
    CHECK(demo::picture_choice::parse("longest", "x").pick(d) == 3); // 9 steps twice: the higher success
    CHECK(demo::picture_choice::parse("1", "x").pick(d) == 1);
}
