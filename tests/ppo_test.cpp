// PPO: config reading and its errors, the loss gradient against finite differences, learning on
// a toy bandit (the rewarded action becomes more probable) and on Cartpole, determinism,
// serialisation, and numerical trouble reported rather than thrown. Seeds are fixed and named.
#include <elemental/rl/ppo.hpp>
#include <elemental/sim/vec_env.hpp>
#include <tasks/cartpole/cartpole.hpp>

#include <doctest/doctest.h>

#include <sys/wait.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string_view>
#include <tuple>

using namespace elemental;
using cartpole_env = vec_env<tasks::cartpole>;

static_assert(PolicyOptimizer<ppo, cartpole_env>, "ppo must be a PolicyOptimizer for vec_env<cartpole>");

namespace {

/// A one-step bandit over N worlds: the policy always sees [1, 0]; the state an action reaches
/// is [1, a]. The environment's own reward is zero: whatever PPO learns comes from the reward
/// function it is given.
class bandit {
public:
    explicit bandit(int n) : n_(n) {
        spec_.name = "bandit";
        spec_.obs_dim = 2;
        spec_.act_dim = 1;
        spec_.max_episode_length = 2;
        spec_.success = success_kind::mean_per_step;
        batch_.resize(2, n);
    }
    [[nodiscard]] const task_spec& spec() const { return spec_; }
    [[nodiscard]] int num_envs() const { return n_; }
    [[nodiscard]] static std::string_view observation_source() { return "obs_buf[1] = last action"; }
    const Eigen::MatrixXf& reset() {
        batch_.obs.row(0).setOnes();
        batch_.obs.row(1).setZero();
        return batch_.obs;
    }
    const step_batch& step(const Eigen::MatrixXf& a) {
        for (int i = 0; i < n_; ++i) {
            const float ai = std::clamp(a(0, i), -1.0f, 1.0f);
            batch_.next_obs(0, i) = 1;
            batch_.next_obs(1, i) = ai;
            batch_.reward[i] = 0;
            batch_.success[i] = std::abs(ai - 0.5f) < 0.2f ? 1.0f : 0.0f;
            batch_.done[static_cast<std::size_t>(i)] = 1;
            batch_.timeout[static_cast<std::size_t>(i)] = 0;
            batch_.episode_length[static_cast<std::size_t>(i)] = 1;
        }
        return batch_;
    }

private:
    int n_;
    task_spec spec_;
    step_batch batch_;
};
static_assert(Environment<bandit>);
static_assert(PolicyOptimizer<ppo, bandit>);

/// P(|a - 0.5| < 0.2) under the policy's Gaussian at the bandit's observation.
double p_rewarded(ppo& p) {
    Eigen::MatrixXf obs(2, 1), a;
    obs << 1, 0;
    p.act(obs, a);
    const double mu = a(0, 0), sigma = std::exp(p.log_std()[0]);
    auto cdf = [](double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); };
    return cdf((0.7 - mu) / sigma) - cdf((0.3 - mu) / sigma);
}

const reward_fn gt_reward = [](const step_batch& b, Eigen::VectorXf& r) { r = b.reward; };

} // namespace

TEST_CASE("ppo_config: rl_games' Cartpole defaults, round trip, errors name the value") {
    const ppo_config d;
    CHECK(d.hidden == std::vector<int>{32, 32});
    CHECK(d.act == activation::relu);
    CHECK(d.horizon == 16);
    CHECK(d.minibatch_size == 8192);
    CHECK(d.mini_epochs == 8);
    CHECK(d.critic_coef == 4.0f);
    CHECK(d.reward_scale == doctest::Approx(0.1));
    const json j = {{"hidden", {64, 16}}, {"activation", "elu"}, {"gamma", 0.97}, {"clip_value", false}};
    const auto c = ppo_config::from_json(j);
    CHECK(c.hidden == std::vector<int>{64, 16});
    CHECK(c.act == activation::elu);
    CHECK(c.gamma == doctest::Approx(0.97));
    CHECK_FALSE(c.clip_value);
    CHECK(ppo_config::from_json(c.to_json()).to_json() == c.to_json());

    CHECK_THROWS_WITH_AS(ppo_config::from_json({{"gamma", 1.5}}), doctest::Contains("[elemental.config.range] ppo.gamma = 1.5"),
                         config_error);
    CHECK_THROWS_WITH_AS(ppo_config::from_json({{"minibatch_size", 0}}), doctest::Contains("[elemental.config.range]"),
                         config_error);
    CHECK_THROWS_WITH_AS(ppo_config::from_json({{"learning_rate", "fast"}}), doctest::Contains("[elemental.config.type]"),
                         config_error);
    CHECK_THROWS_WITH_AS(ppo_config::from_json({{"gama", 0.9}}),
                         doctest::Contains("[elemental.config.unknown_key] ppo.gama"), config_error);
    CHECK_THROWS_WITH_AS(ppo_config::from_json({{"activation", "gelu"}}), doctest::Contains("[elemental.config.choice]"),
                         config_error);
    CHECK_THROWS_WITH_AS(ppo_config::from_json({{"hidden", json::array()}}), doctest::Contains("[elemental.config.range]"),
                         config_error);
    CHECK_THROWS_WITH_AS(ppo_config::from_json({{"hidden", {32, -1}}}), doctest::Contains("[elemental.config.range]"),
                         config_error);
}

TEST_CASE("the loss gradient matches central finite differences") {
    ppo_config cfg;
    cfg.hidden = {8};
    cfg.act = activation::tanh; // smooth, so finite differences are exact enough
    cfg.entropy_coef = 0.1f;
    cfg.bounds_loss_coef = 0.5f;
    ppo p(3, 2, cfg, 21);
    p.actor().weight(1) *= 4.0f; // push some means beyond +-1.1 so the bounds loss is active
    p.log_std() << -0.3f, 0.2f;
    const int M = 16;
    rng g(derive_seed(21, 5));
    Eigen::MatrixXf obs(3, M), act(2, M), mu(2, M);
    for (Eigen::Index i = 0; i < obs.size(); ++i) obs.data()[i] = normal(g);
    mlp::workspace wa, wc;
    p.actor().reserve(wa, M);
    p.critic().reserve(wc, M);
    p.actor().forward(obs, wa);
    p.critic().forward(obs, wc);
    mu = wa.output(M);
    CHECK(mu.cwiseAbs().maxCoeff() > 1.1f);
    Eigen::VectorXf nlp(M), adv(M), ret(M), val(M), old_log_std = p.log_std();
    for (int i = 0; i < M; ++i) {
        float sq = 0;
        for (int j = 0; j < 2; ++j) {
            const float e = normal(g);
            act(j, i) = mu(j, i) + std::exp(old_log_std[j]) * e;
            sq += e * e;
        }
        // the rollout policy was slightly different: ratios near, but not at, 1 (inside the clip)
        nlp[i] = 0.5f * sq + old_log_std.sum() + 1.8378770664f + 0.05f * normal(g);
        adv[i] = normal(g);
        ret[i] = normal(g);
        val[i] = wc.output(M)(0, i) + 0.05f * normal(g); // inside the value clip
    }
    Eigen::MatrixXf old_mu = mu.array() + 0.1f; // a KL > 0
    const ppo_minibatch mb{obs, act, old_mu, nlp, adv, ret, val, old_log_std};
    const ppo_loss l = p.loss_and_gradients(mb);
    CHECK(l.finite);
    CHECK(l.bounds > 0);
    CHECK(l.kl > 0);
    CHECK(l.clip_fraction == 0.0);
    const Eigen::VectorXf g_actor = p.actor().grads(), g_critic = p.critic().grads(), g_std = p.log_std_grad();
    const float h = 1e-3f;
    auto fd = [&](float& param) {
        const float v = param;
        param = v + h;
        const double up = p.loss_and_gradients(mb).total;
        param = v - h;
        const double down = p.loss_and_gradients(mb).total;
        param = v;
        return (up - down) / (2.0 * h);
    };
    auto close = [](double a, double b) { return std::abs(a - b) <= 1e-2 * std::max(0.1, std::abs(a)); };
    for (int j = 0; j < 2; ++j) CHECK(close(fd(p.log_std()[j]), g_std[j]));
    for (Eigen::Index k = 0; k < p.actor().num_params(); k += 3) {
        CAPTURE(k);
        CHECK(close(fd(p.actor().params()[k]), g_actor[k]));
    }
    for (Eigen::Index k = 0; k < p.critic().num_params(); k += 3) {
        CAPTURE(k);
        CHECK(close(fd(p.critic().params()[k]), g_critic[k]));
    }
}

TEST_CASE("PPO raises the probability of the rewarded action on a toy bandit (seed 3)") {
    bandit env(64);
    ppo_config cfg;
    cfg.horizon = 8;
    ppo p(2, 1, cfg, 3);
    const double before = p_rewarded(p);
    // The given reward reads the reached state (next_obs), never the environment's reward.
    const reward_fn reward = [](const step_batch& b, Eigen::VectorXf& r) {
        r = (1.0f - 4.0f * (b.next_obs.row(1).array() - 0.5f).square()).matrix().transpose();
    };
    const auto rep = p.train(env, reward, {40});
    const double after = p_rewarded(p);
    MESSAGE("P(|a - 0.5| < 0.2): " << before << " -> " << after << ", final success " << rep.final_success);
    CHECK_FALSE(rep.diverged);
    CHECK(rep.env_steps == 40 * 8 * 64);
    CHECK(after > before + 0.3);
    CHECK(rep.final_success > 0.5);
    CHECK(rep.final_reward > rep.epoch_reward.front());
}

TEST_CASE("Cartpole on the ground-truth reward: episodes get much longer in 30 epochs (seed 42)") {
    cartpole_env env({}, {.num_envs = 512, .threads = 2, .seed = 42});
    ppo p(4, 1, {}, 42);
    int calls = 0;
    p.on_epoch([&](const epoch_stats& s) {
        ++calls;
        CHECK(s.epoch == calls);
        CHECK(s.epochs == 30);
    });
    const auto rep = p.train(env, gt_reward, {30});
    MESSAGE("episode length: first epoch " << rep.epoch_episode_length.front() << ", final "
                                          << rep.final_episode_length << " after " << rep.env_steps << " steps");
    CHECK(calls == 30);
    CHECK(rep.epoch_episode_length.size() == 30);
    CHECK(rep.final_episode_length > 100);
    CHECK(rep.final_episode_length > 3 * rep.epoch_episode_length.front());
}

TEST_CASE("schedule_type: legacy moves the adaptive rate after every minibatch, standard after every mini-epoch") {
    // One epoch of 4 minibatches x 2 mini-epochs. A KL target no update reaches (1.0: every KL is
    // below half of it) raises the rate by 1.5 at each move; one every update exceeds (1e-12)
    // lowers it by 1.5. So the final rate counts the moves: 8 for legacy, 2 for standard.
    auto final_lr = [](const std::string& schedule, float kl_threshold) {
        cartpole_env env({}, {.num_envs = 64, .threads = 1, .seed = 3});
        ppo_config cfg;
        cfg.horizon = 16;
        cfg.minibatch_size = 256;
        cfg.mini_epochs = 2;
        cfg.learning_rate = 1e-4f;
        cfg.kl_threshold = kl_threshold;
        cfg.schedule_type = schedule;
        ppo p(4, 1, cfg, 3);
        (void)p.train(env, gt_reward, {1});
        return static_cast<double>(p.learning_rate());
    };
    CHECK(final_lr("legacy", 1.0f) == doctest::Approx(1e-4 * std::pow(1.5, 8)).epsilon(1e-5));
    CHECK(final_lr("standard", 1.0f) == doctest::Approx(1e-4 * std::pow(1.5, 2)).epsilon(1e-5));
    CHECK(final_lr("legacy", 1e-12f) == doctest::Approx(1e-4 / std::pow(1.5, 8)).epsilon(1e-5));
    CHECK(final_lr("standard", 1e-12f) == doctest::Approx(1e-4 / std::pow(1.5, 2)).epsilon(1e-5));
    // The default is rl_games' (legacy); the key round-trips; another value is one clear line.
    CHECK(ppo_config{}.schedule_type == "legacy");
    CHECK(ppo_config::from_json({{"schedule_type", "standard"}}).to_json()["schedule_type"] == "standard");
    CHECK_THROWS_WITH_AS(ppo_config::from_json({{"schedule_type", "cosine"}}),
                         doctest::Contains("[elemental.config.choice] ppo.schedule_type"), config_error);
}

TEST_CASE("same seed and thread count: identical, another seed: different") {
    auto run = [](std::uint64_t seed) {
        cartpole_env env({}, {.num_envs = 48, .threads = 2, .seed = seed});
        ppo_config cfg;
        cfg.minibatch_size = 256; // several shuffled minibatches
        ppo p(4, 1, cfg, seed);
        const auto rep = p.train(env, gt_reward, {3});
        return std::make_pair(p.to_json(), rep.epoch_reward);
    };
    const auto a = run(5), b = run(5), c = run(6);
    CHECK(a.first == b.first);
    CHECK(a.second == b.second);
    CHECK(a.first["actor"] != c.first["actor"]);
}

TEST_CASE("to_json / from_json round trip, bad policy files are io_errors naming the problem") {
    cartpole_env env({}, {.num_envs = 32, .threads = 1, .seed = 1});
    ppo p(4, 1, {}, 1);
    p.train(env, gt_reward, {2}); // non-trivial normalisers
    const json j = p.to_json();
    ppo q = ppo::from_json(json::parse(j.dump()));
    rng g(4);
    Eigen::MatrixXf obs(4, 10), a1, a2;
    for (Eigen::Index i = 0; i < obs.size(); ++i) obs.data()[i] = normal(g);
    p.act(obs, a1);
    q.act(obs, a2);
    CHECK(a1 == a2);
    CHECK(q.config().to_json() == p.config().to_json());
    CHECK(q.obs_normalizer().mean() == p.obs_normalizer().mean());

    json bad = j;
    bad["actor"][0]["bias"].erase(0);
    CHECK_THROWS_WITH_AS(ppo::from_json(bad), doctest::Contains("[elemental.io.policy] actor[0].bias"), io_error);
    bad = j;
    bad["format"] = "something";
    CHECK_THROWS_WITH_AS(ppo::from_json(bad), doctest::Contains("[elemental.io.policy]"), io_error);
    bad = j;
    bad["log_std"] = {0.0, 1.0};
    CHECK_THROWS_WITH_AS(ppo::from_json(bad), doctest::Contains("log_std"), io_error);
    bad = j;
    bad["config"]["gamma"] = 7;
    CHECK_THROWS_WITH_AS(ppo::from_json(bad), doctest::Contains("ppo.gamma"), config_error);
}

TEST_CASE("the policy file writes each float in its shortest form and reads back the same bits") {
    cartpole_env env({}, {.num_envs = 32, .threads = 1, .seed = 1});
    ppo p(4, 1, {}, 1);
    p.train(env, gt_reward, {2});
    p.log_std()[0] = 0.1f; // a float whose exact double value needs 17 digits
    const std::string text = p.to_json().dump();
    const ppo q = ppo::from_json(json::parse(text));
    auto same_bits = [](const float* a, const float* b, Eigen::Index n) {
        return std::equal(a, a + n, b, [](float x, float y) { return std::bit_cast<std::uint32_t>(x) == std::bit_cast<std::uint32_t>(y); });
    };
    for (int l = 0; l < p.actor().num_layers(); ++l) {
        CHECK(same_bits(p.actor().weight(l).data(), q.actor().weight(l).data(), p.actor().weight(l).size()));
        CHECK(same_bits(p.critic().weight(l).data(), q.critic().weight(l).data(), p.critic().weight(l).size()));
        CHECK(same_bits(p.actor().bias(l).data(), q.actor().bias(l).data(), p.actor().bias(l).size()));
    }
    CHECK(same_bits(p.log_std().data(), q.log_std().data(), 1));
    const json written = json::parse(text);
    CHECK(written["log_std"][0].dump() == "0.1");
    // Weights are written with the digits a float needs (at most 9 significant ones), not the 17
    // of its double value. The JSON writer's Grisu2 is not always shortest: about 0.2% of these
    // doubles come out with 17 digits (still the same double, so the same float).
    std::size_t longest = 0, count = 0, long_ones = 0;
    for (const auto& layer : written["actor"])
        for (const auto& row : layer["weight"])
            for (const auto& v : row) {
                std::string d = v.dump();
                if (const auto e = d.find_first_of("eE"); e != std::string::npos) d.resize(e);
                std::size_t digits = 0;
                bool leading = true;
                for (char c : d)
                    if (c >= '0' && c <= '9') {
                        if (c != '0') leading = false;
                        if (!leading) ++digits;
                    }
                if (digits <= 9) longest = std::max(longest, digits);
                else ++long_ones;
                ++count;
            }
    CHECK(longest >= 6);
    CHECK(long_ones * 100 < count); // under 1%
}

TEST_CASE("numerical trouble is reported, not thrown, misuse is an error") {
    cartpole_env env({}, {.num_envs = 16, .threads = 1, .seed = 2});
    ppo p(4, 1, {}, 2);
    const reward_fn nan_reward = [](const step_batch& b, Eigen::VectorXf& r) {
        r = b.reward;
        r[3] = std::numeric_limits<float>::quiet_NaN();
    };
    train_report rep;
    CHECK_NOTHROW(rep = p.train(env, nan_reward, {5}));
    CHECK(rep.diverged);
    CHECK(rep.note.find("non-finite reward") != std::string::npos);
    CHECK(rep.epoch_reward.size() == 1);

    const reward_fn short_reward = [](const step_batch&, Eigen::VectorXf& r) { r.setZero(3); };
    CHECK_THROWS_WITH_AS(p.train(env, short_reward, {1}), doctest::Contains("[elemental.ppo.reward_shape]"), config_error);
    ppo wrong(3, 1, {}, 2);
    CHECK_THROWS_WITH_AS(wrong.train(env, gt_reward, {1}), doctest::Contains("[elemental.ppo.shape]"), config_error);
    Eigen::MatrixXf obs(3, 2), a;
    CHECK_THROWS_WITH_AS(p.act(obs, a), doctest::Contains("[elemental.ppo.obs_shape]"), config_error);
}

TEST_CASE("a direct minibatch update of another size between trainings is harmless") {
    cartpole_env env({}, {.num_envs = 16, .threads = 1, .seed = 4});
    ppo_config cfg;
    cfg.minibatch_size = 64; // 256 samples per epoch: 4 shuffled minibatches
    ppo p(4, 1, cfg, 4);
    p.train(env, gt_reward, {1});
    const Eigen::MatrixXf obs = Eigen::MatrixXf::Zero(4, 5), act = Eigen::MatrixXf::Zero(1, 5);
    const Eigen::VectorXf v = Eigen::VectorXf::Zero(5), ls = p.log_std();
    CHECK(p.update_minibatch({obs, act, act, v, v, v, v, ls}).finite);
    const auto rep = p.train(env, gt_reward, {2});
    CHECK_FALSE(rep.diverged);
    CHECK(rep.epoch_reward.size() == 2);
}

TEST_CASE("warm start: a second train call continues from the first") {
    bandit env(32);
    ppo_config cfg;
    cfg.horizon = 4;
    ppo p(2, 1, cfg, 8);
    const reward_fn reward = [](const step_batch& b, Eigen::VectorXf& r) { r = b.next_obs.row(1).transpose(); };
    Eigen::MatrixXf obs(2, 1), a;
    obs << 1, 0;
    p.act(obs, a);
    const float mu0 = a(0, 0);
    p.train(env, reward, {2});
    p.act(obs, a);
    const float mu1 = a(0, 0);
    const auto rep = p.train(env, reward, {2});
    p.act(obs, a);
    MESSAGE("policy mean: " << mu0 << " -> " << mu1 << " -> " << a(0, 0));
    CHECK(rep.env_steps == 2 * 4 * 32);
    CHECK(mu1 > mu0);
    CHECK(mu1 < 0.9f);
    CHECK(a(0, 0) > mu1); // reward = a: the mean keeps climbing
}

namespace {

/// Runs a shell command; returns (exit status, stdout + stderr).
std::pair<int, std::string> run_command(const std::string& cmd) {
    std::string out;
    FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
    REQUIRE(p != nullptr);
    char buf[4096];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    const int status = ::pclose(p);
    return {WIFEXITED(status) ? WEXITSTATUS(status) : 128, out};
}

} // namespace

TEST_CASE("elemental train / eval: the files they write, bad input gets one clear line and a non-zero exit") {
    const std::string cli = ELEMENTAL_CLI_PATH;
    if (cli.empty()) {
        MESSAGE("the elemental command is not built: skipped");
        return;
    }
    namespace fs = std::filesystem;
    const fs::path dir = fs::path(ELEMENTAL_TEST_BINARY_DIR) / "ppo_cli";
    fs::remove_all(dir);
    fs::create_directories(dir);
    const std::string out = (dir / "run").string();
    auto [rc, text] = run_command(cli + " train --task cartpole --reward gt --epochs 2 --num-envs 32 --threads 1 --out " + out);
    CHECK(rc == 0);
    CHECK(text.find("trained cartpole (seed 42)") != std::string::npos);
    CHECK(text.find("epoch 2/2") != std::string::npos); // plain progress lines: not a terminal
    for (const char* f : {"policy.json", "metrics.jsonl", "config.json", "summary.json"}) CHECK(fs::exists(dir / "run" / f));
    const json policy = read_json_file(dir / "run" / "policy.json");
    CHECK(policy.at("task") == "cartpole");
    CHECK(policy.at("obs_dim") == 4);
    CHECK(policy.at("act_dim") == 1);

    std::tie(rc, text) = run_command(cli + " eval --task cartpole --episodes 4 --policy " + out + "/policy.json");
    CHECK(rc == 0);
    CHECK(text.find("eval cartpole: 4 episodes") != std::string::npos);

    // --policy random: the paper's Random row from one command; the same seed, the same figures.
    std::tie(rc, text) = run_command(cli + " eval --task cartpole --policy random --episodes 50 --threads 1");
    CHECK(rc == 0);
    const std::string head = "eval cartpole: 50 episodes of random (uniform actions in [-1, 1]): mean episode length ";
    REQUIRE(text.find(head) != std::string::npos);
    const double random_length = std::stod(text.substr(text.find(head) + head.size()));
    CHECK(random_length > 5);
    CHECK(random_length < 100); // uniform pushes lose the pole in tens of steps (README's Random row)
    auto [rc2, text2] = run_command(cli + " eval --task cartpole --policy random --episodes 50 --threads 2");
    CHECK(rc2 == 0);
    CHECK(text2 == text);
    // A mean-per-step metric is also given over all steps (longer episodes weigh more).
    const std::string ant_json = (dir / "ant_random.json").string();
    std::tie(rc, text) = run_command(cli + " eval --task ant --policy random --episodes 4 --threads 1 --out " + ant_json);
    CHECK(rc == 0);
    CHECK(text.find("; over all steps ") != std::string::npos);
    const json ant = read_json_file(ant_json);
    CHECK(ant.at("step_success").is_number());
    CHECK(std::abs(ant.at("step_success").get<double>()) < 1.0); // a random ant does not travel

    // --keep-best: each checkpoint is evaluated and the best kept, and training is unchanged by it.
    const std::string kept = (dir / "kept").string();
    std::tie(rc, text) = run_command(cli + " train --task cartpole --reward gt --epochs 2 --num-envs 32 --threads 1 "
                                           "--checkpoint-every 1 --keep-best 3 --out " + kept);
    CHECK(rc == 0);
    CHECK(text.find("best of the checkpoints (3 episodes each): epoch ") != std::string::npos);
    REQUIRE(fs::exists(dir / "kept" / "best.json"));
    const json best = read_json_file(dir / "kept" / "best.json");
    CHECK(best.at("task") == "cartpole");
    const int best_epoch = best.at("best").at("epoch").get<int>();
    CHECK((best_epoch == 1 || best_epoch == 2));
    CHECK(best.at("best").at("episodes") == 3);
    {
        std::ifstream m(dir / "kept" / "metrics.jsonl");
        std::string line;
        int evaluated = 0;
        double top = -1;
        while (std::getline(m, line)) {
            const json e = json::parse(line);
            if (e.contains("eval_success")) {
                ++evaluated;
                top = std::max(top, e.at("eval_success").get<double>());
            }
        }
        CHECK(evaluated == 2);
        CHECK(best.at("best").at("success").get<double>() == doctest::Approx(top));
    }
    CHECK(read_json_file(dir / "kept" / "summary.json").at("keep_best").at("epoch") == best_epoch);
    // The evaluation runs on its own worlds: the trained weights equal those of a run without it.
    json a = read_json_file(dir / "kept" / "policy.json"), b = policy;
    for (json* p : {&a, &b}) p->erase("trained");
    CHECK(a == b);
    std::tie(rc, text) = run_command(cli + " train --task cartpole --epochs 1 --checkpoint-every 0 --keep-best 3 --out " + kept);
    CHECK(rc != 0);
    CHECK(text.find("[elemental.config.range] --keep-best 3 evaluates at checkpoints, but --checkpoint-every is 0") !=
          std::string::npos);

    // --init: the file gives the network, weights, normalisers and learning rate; the run's config
    // the hyperparameters, and its config.json and policy say which; another network is refused.
    json cont = read_json_file(std::string(ELEMENTAL_SOURCE_DIR) + "/tasks/cartpole/config.json");
    cont["ppo"]["schedule_type"] = "standard";
    cont["ppo"]["mini_epochs"] = 2;
    write_file_atomic(dir / "continue.json", cont.dump());
    const std::string continued = (dir / "continued").string();
    std::tie(rc, text) = run_command(cli + " train --task cartpole --reward gt --epochs 1 --num-envs 32 --threads 1 --init " +
                                     out + "/policy.json --config " + (dir / "continue.json").string() + " --out " + continued);
    CHECK(rc == 0);
    for (const json& c : {read_json_file(dir / "continued" / "config.json").at("ppo"),
                          read_json_file(dir / "continued" / "policy.json").at("config")}) {
        CHECK(c.at("schedule_type") == "standard");
        CHECK(c.at("mini_epochs") == 2);
    }
    CHECK(read_json_file(dir / "continued" / "policy.json").at("actor") != policy.at("actor")); // it trained on
    cont["ppo"]["hidden"] = {16};
    write_file_atomic(dir / "other_net.json", cont.dump());
    std::tie(rc, text) = run_command(cli + " train --task cartpole --reward gt --epochs 1 --num-envs 32 --threads 1 --init " +
                                     out + "/policy.json --config " + (dir / "other_net.json").string() + " --out " + continued);
    CHECK(rc != 0);
    CHECK(text.find("[elemental.config.init] the policy's network is [32, 32] elu, the config's [16] elu") != std::string::npos);

    std::tie(rc, text) = run_command(cli + " eval --task ant --policy " + out + "/policy.json");
    CHECK(rc != 0);
    CHECK(text.find("[elemental.eval.task_mismatch]") != std::string::npos);

    std::tie(rc, text) = run_command(cli + " train --task no_such_task --out " + out);
    CHECK(rc != 0);
    CHECK(text.find("[elemental.config.unknown_task] unknown task \"no_such_task\"") != std::string::npos);

    write_file_atomic(dir / "range.json", R"({"ppo": {"gamma": 2}})");
    std::tie(rc, text) = run_command(cli + " train --config " + (dir / "range.json").string() + " --out " + out);
    CHECK(rc != 0);
    CHECK(text.find("[elemental.config.range] ppo.gamma = 2 is outside [0, 1]") != std::string::npos);

    write_file_atomic(dir / "malformed.json", R"({"ppo": {"gamma": )");
    std::tie(rc, text) = run_command(cli + " train --config " + (dir / "malformed.json").string() + " --out " + out);
    CHECK(rc != 0);
    CHECK(text.find("[elemental.config.json]") != std::string::npos);
    CHECK(std::count(text.begin(), text.end(), '\n') == 1);
}
