// PPO microbenchmarks (DESIGN.md, "Performance"). What is measured, on ONE thread
// (Eigen::setNbThreads(1); the update never uses more):
//
// - BM_ppo_update/<obs>/<act>: one PPO minibatch update of 4096 samples: actor forward
//   (obs -> 32 -> 32 -> act, ReLU), critic forward (obs -> 32 -> 32 -> 1), the clipped surrogate,
//   clipped value, bounds and entropy terms and the KL, backward through both networks,
//   global gradient-norm clipping and Adam on all parameters. Reported as ns per sample
//   ("per_sample"). Cases: obs 60 -> act 8 (the size of the Ant task, the figure DESIGN.md compares
//   with PyTorch 1.13 + OpenBLAS: 503 ns, and a hand-written Eigen probe: 474 ns) and Cartpole's
//   4 -> 1. elu:0 is ReLU (our default), elu:1 the ELU every task's config names (rl_games').
// - BM_ppo_loss/<obs>/<act>: the same without clipping and Adam (forward, loss, backward).
// - BM_ppo_act_single/<obs>/<act>: `ppo::act` on one observation (normalisation, actor forward,
//   clamp), ns per observation; the inference a controller or a demo rollout does per step.
// - BM_ppo_act_batch/<obs>/<act>: `ppo::act` on 4096 observations, ns per observation.
// - BM_ppo_cartpole_epoch/<threads>: one whole training epoch on Cartpole (512 worlds x 16 steps
//   of rollout through Bullet, then 8 mini-epochs of updates on the 8192 samples), as env
//   steps/s of training with 1 and 2 environment threads (the update itself runs on one).
//
// "page_faults" counts minor page faults per iteration (getrusage): the update and the rollout
// reuse preallocated buffers, so it should read 0 (DESIGN.md: a fault costs more than the
// arithmetic of a whole minibatch on these VMs).
//
// The data are synthetic (normal observations, actions sampled from the policy itself, so the
// ratios start near 1); the cost does not depend on the values. benchmarks/ppo_torch_peer.py
// measures the same update in PyTorch. Figures in README.md were taken on the 2-core AMD EPYC
// (AVX-512) VM the project is developed on.
#include <elemental/rl/ppo.hpp>

#include <elemental/sim/vec_env.hpp>
#include <tasks/cartpole/cartpole.hpp>

#include <Eigen/Core>
#include <benchmark/benchmark.h>

#include <sys/resource.h>

#include <cmath>

namespace {

using namespace elemental;

constexpr int batch = 4096;

/// A policy and a minibatch of M samples drawn from it.
struct fixture {
    ppo agent;
    Eigen::MatrixXf obs, actions, mu;
    Eigen::VectorXf nlp, adv, ret, val, old_log_std;

    fixture(int obs_dim, int act_dim, int m, activation act = activation::relu)
        : agent(obs_dim, act_dim, config(act), 7) {
        rng g(derive_seed(7, 99));
        obs.resize(obs_dim, m);
        for (Eigen::Index i = 0; i < obs.size(); ++i) obs.data()[i] = normal(g);
        mlp::workspace ws;
        agent.actor().reserve(ws, m);
        agent.actor().forward(obs, ws);
        mu = ws.output(m);
        actions.resize(act_dim, m);
        nlp.resize(m);
        for (int i = 0; i < m; ++i) {
            float sq = 0;
            for (int j = 0; j < act_dim; ++j) {
                const float e = normal(g);
                actions(j, i) = mu(j, i) + e;
                sq += e * e;
            }
            nlp[i] = 0.5f * sq + 0.5f * act_dim * 1.8378770664f;
        }
        adv.resize(m);
        ret.resize(m);
        val.resize(m);
        for (int i = 0; i < m; ++i) {
            adv[i] = normal(g);
            ret[i] = normal(g);
            val[i] = ret[i] + 0.1f * normal(g);
        }
        old_log_std = agent.log_std();
    }
    static ppo_config config(activation act) {
        ppo_config c;
        c.act = act;
        c.learning_rate = 1e-5f; // keep the policy near the data over millions of steps
        return c;
    }
    ppo_minibatch minibatch() const { return {obs, actions, mu, nlp, adv, ret, val, old_log_std}; }
};

long minor_faults() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return u.ru_minflt;
}

void page_faults(benchmark::State& state, long before) {
    state.counters["page_faults"] =
        benchmark::Counter(static_cast<double>(minor_faults() - before), benchmark::Counter::kAvgIterations);
}

void per_sample(benchmark::State& state, int n) {
    state.counters["per_sample"] =
        benchmark::Counter(static_cast<double>(n), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * n);
}

activation act_arg(benchmark::State& state) { return state.range(2) != 0 ? activation::elu : activation::relu; }

void BM_ppo_update(benchmark::State& state) {
    Eigen::setNbThreads(1);
    fixture f(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), batch, act_arg(state));
    const auto mb = f.minibatch();
    f.agent.update_minibatch(mb); // first touch of the workspaces
    const long faults = minor_faults();
    for (auto _ : state) {
        auto l = f.agent.update_minibatch(mb);
        benchmark::DoNotOptimize(l.total);
    }
    page_faults(state, faults);
    per_sample(state, batch);
}

void BM_ppo_loss(benchmark::State& state) {
    Eigen::setNbThreads(1);
    fixture f(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), batch, act_arg(state));
    const auto mb = f.minibatch();
    for (auto _ : state) {
        auto l = f.agent.loss_and_gradients(mb);
        benchmark::DoNotOptimize(l.total);
    }
    per_sample(state, batch);
}

void BM_ppo_act_single(benchmark::State& state) {
    Eigen::setNbThreads(1);
    fixture f(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), 16);
    Eigen::MatrixXf o = f.obs.leftCols(1), a;
    for (auto _ : state) {
        f.agent.act(o, a);
        benchmark::DoNotOptimize(a.data());
        benchmark::ClobberMemory();
    }
    per_sample(state, 1);
}

void BM_ppo_act_batch(benchmark::State& state) {
    Eigen::setNbThreads(1);
    fixture f(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), batch);
    Eigen::MatrixXf a;
    for (auto _ : state) {
        f.agent.act(f.obs, a);
        benchmark::DoNotOptimize(a.data());
        benchmark::ClobberMemory();
    }
    per_sample(state, batch);
}

void BM_ppo_cartpole_epoch(benchmark::State& state) {
    Eigen::setNbThreads(1);
    const int threads = static_cast<int>(state.range(0));
    vec_env<tasks::cartpole> env({}, {.num_envs = 512, .threads = threads, .seed = 42});
    ppo agent(4, 1, {}, 42);
    const reward_fn gt = [](const step_batch& b, Eigen::VectorXf& r) { r = b.reward; };
    agent.train(env, gt, {2}); // buffers sized and touched
    const long faults = minor_faults();
    for (auto _ : state) {
        auto rep = agent.train(env, gt, {1});
        benchmark::DoNotOptimize(rep.final_reward);
    }
    page_faults(state, faults);
    state.counters["env_steps_per_s"] =
        benchmark::Counter(512.0 * 16, benchmark::Counter::kIsIterationInvariantRate);
}

} // namespace

BENCHMARK(BM_ppo_update)->ArgNames({"obs", "act", "elu"})->Args({60, 8, 0})->Args({60, 8, 1})->Args({4, 1, 0})->Args({4, 1, 1});
BENCHMARK(BM_ppo_loss)->ArgNames({"obs", "act", "elu"})->Args({60, 8, 0})->Args({60, 8, 1})->Args({4, 1, 0})->Args({4, 1, 1});
BENCHMARK(BM_ppo_act_single)->ArgNames({"obs", "act"})->Args({60, 8})->Args({4, 1});
BENCHMARK(BM_ppo_act_batch)->ArgNames({"obs", "act"})->Args({60, 8})->Args({4, 1});
BENCHMARK(BM_ppo_cartpole_epoch)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
