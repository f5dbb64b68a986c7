// Feature-function JIT: what one candidate costs, and what a module costs per state.
//
//   compile_cold_empty_cache  a fresh cache directory per run: the compiler's identity query (once
//                             per process, done before timing), the private API header, its
//                             precompiled header, and the module itself
//   compile_cold              a new module in a cache that already holds the precompiled header:
//                             the typical case inside a run (every candidate is new source)
//   cache_hit                 jit_compiler::compile on a compiled source (key + stat) and the
//                             dlopen/dlclose of the module: what a repeated candidate costs
//   probe                     fork, rlimits, seccomp, dlopen, 1024 states one at a time against
//                             guard pages on either side, then as one batch, pipe
//   eval_{module,host}_{4,30} per-state evaluation of a 4- and a 30-feature function over
//                             batches of 4096 Cartpole-like states: through the module loaded
//                             into this process (feature_module::compute with
//                             module_isolation::in_process, including the non-finite guard) and
//                             the same expressions written directly in the host
//   eval_isolated_{4,30}      the same through the default path, the sandboxed worker process
//                             (one round trip over shared memory per batch; wall-clock time,
//                             since the work happens in the worker)
//   round_trip_512            one 4 x 512 batch through the worker: the block Cartpole's main job
//                             evaluates per PPO step (512 training worlds)
//
// Compile and probe are subprocess work, so they are timed in wall-clock time (UseRealTime) and
// repeated to report medians. Run with a private cache: XDG_CACHE_HOME is pointed at a temporary
// directory for the whole program and removed at exit. The README's figures were taken on the
// project's 2-core reference VM (shared with other jobs, so compile times vary with its load).
#include <elemental/features/build.hpp>
#include <tasks/cartpole/features.hpp>

#include <benchmark/benchmark.h>

#include <sys/resource.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>

using namespace elemental;
namespace fs = std::filesystem;

namespace {

struct temp_cache {
    std::string dir;
    temp_cache() {
        char t[] = "/tmp/elemental_features_bench.XXXXXX";
        dir = ::mkdtemp(t);
        ::setenv("XDG_CACHE_HOME", dir.c_str(), 1);
    }
    ~temp_cache() { fs::remove_all(dir); }
};
const temp_cache the_cache;

// The 30 features over (x, v, a, w) = (cart position, cart velocity, pole angle, pole angular
// velocity): one list, expanded into host code and into the module's source text.
#define ELEMENTAL_BENCH_FEATURES_30(F)                                                                                  \
    F(x) F(v) F(a) F(w) F(x* x) F(v* v) F(a* a) F(w* w) F(std::abs(x)) F(std::abs(v)) F(std::abs(a)) F(std::abs(w))   \
    F(std::cos(a)) F(std::sin(a)) F(x* v) F(a* w) F(x* a) F(v* w) F(std::exp(-a * a / 0.1f)) F(std::exp(-x * x))        \
    F(std::tanh(v)) F(std::tanh(w)) F(std::min(std::abs(x) / 3.0f, 1.0f)) F(std::max(0.0f, std::abs(a) - 0.2f))      \
    F(std::sqrt(x * x + v * v)) F(std::sqrt(a * a + w * w)) F(std::atan2(w, 1.0f + std::abs(v)))                       \
    F(1.0f / (1.0f + a * a)) F(std::cos(a) * std::abs(w)) F(std::abs(x) < 2.4f ? 1.0f : 0.0f)

#define ELEMENTAL_BENCH_FEATURES_4(F)                                                                                   \
    F(std::cos(a)) F(x* x / 9.0f) F(std::min(std::abs(v) / 5.0f, 1.0f)) F(std::min(std::abs(w) / 10.0f, 1.0f))

#define ELEMENTAL_STR(e) #e,
const char* const exprs_30[] = {ELEMENTAL_BENCH_FEATURES_30(ELEMENTAL_STR)};
const char* const exprs_4[] = {ELEMENTAL_BENCH_FEATURES_4(ELEMENTAL_STR)};

template <std::size_t N>
std::string module_source(const char* const (&exprs)[N]) {
    std::string s = "#include <elemental/feature_api.hpp>\n#include <cmath>\n#include <algorithm>\n"
                    "void compute_feature(const float* obs_buf, elemental::Features& f) {\n"
                    "    const float x = obs_buf[0], v = obs_buf[1], a = obs_buf[2], w = obs_buf[3];\n";
    for (std::size_t k = 0; k < N; ++k) s += "    f(\"feature_" + std::to_string(k) + "\") = " + exprs[k] + ";\n";
    return s + "}\n";
}

#define ELEMENTAL_HOST(e) o[k++] = (e);
/// The same features written directly in the host: one pass over the batch, no names.
template <int Which>
void host_features(const Eigen::MatrixXf& obs, Eigen::MatrixXf& out) {
    constexpr int n = Which == 30 ? 30 : 4;
    if (out.rows() != n || out.cols() != obs.cols()) out.resize(n, obs.cols());
    for (Eigen::Index i = 0; i < obs.cols(); ++i) {
        const float* s = obs.col(i).data();
        const float x = s[0], v = s[1], a = s[2], w = s[3];
        float* o = out.col(i).data();
        int k = 0;
        if constexpr (Which == 30) {
            ELEMENTAL_BENCH_FEATURES_30(ELEMENTAL_HOST)
        } else {
            ELEMENTAL_BENCH_FEATURES_4(ELEMENTAL_HOST)
        }
    }
}

Eigen::MatrixXf cartpole_like_states(Eigen::Index n, std::uint32_t seed = 7) {
    std::mt19937 g(seed);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    Eigen::MatrixXf o(4, n);
    for (Eigen::Index i = 0; i < n; ++i) o.col(i) << 2.4f * u(g), 3.0f * u(g), 0.8f * u(g), 4.0f * u(g);
    return o;
}

/// CPU seconds used by reaped children (the compiler) so far: unlike wall time, independent of
/// how loaded the machine is.
double children_cpu_seconds() {
    rusage u{};
    ::getrusage(RUSAGE_CHILDREN, &u);
    return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

const jit_compiler& shared_jit() {
    static const jit_compiler j;
    return j;
}

task_spec cartpole_spec() {
    task_spec s;
    s.name = "cartpole";
    s.obs_dim = 4;
    s.act_dim = 1;
    return s;
}

feature_module load(const std::string& source, module_isolation iso = module_isolation::in_process) {
    const auto cand = build_features(shared_jit(), "```cpp\n" + source + "```", cartpole_spec(), cartpole_like_states(256));
    if (!cand.ok()) throw std::runtime_error(cand.diag.str());
    return feature_module(cand.module->path(), 4, cand.names, iso);
}

void compile_cold_empty_cache(benchmark::State& st) {
    int round = 0;
    (void)shared_jit().compiler_identity();
    const double cpu0 = children_cpu_seconds();
    for (auto _ : st) {
        const fs::path dir = fs::path(the_cache.dir) / ("empty_" + std::to_string(round));
        jit_options o;
        o.cache_dir = dir.string();
        const jit_compiler jit(o);
        const auto r = jit.compile(feature_contract(), tasks::cartpole_features::source() + "// " + std::to_string(round++), 4);
        if (!r.ok()) st.SkipWithError(r.diag.str().c_str());
        st.PauseTiming();
        fs::remove_all(dir);
        st.ResumeTiming();
    }
    st.counters["compiler_cpu_s"] = (children_cpu_seconds() - cpu0) / static_cast<double>(st.iterations());
}

void compile_cold(benchmark::State& st) {
    static int round = 0;
    const auto& jit = shared_jit();
    (void)jit.compile(feature_contract(), tasks::cartpole_features::source(), 4); // PCH in place
    const double cpu0 = children_cpu_seconds();
    for (auto _ : st) {
        const auto r = jit.compile(feature_contract(), tasks::cartpole_features::source() + "// cold " + std::to_string(round++), 4);
        if (!r.ok() || r.cache_hit) st.SkipWithError("expected a fresh compile");
    }
    st.counters["compiler_cpu_s"] = (children_cpu_seconds() - cpu0) / static_cast<double>(st.iterations());
}

void compile_cold_30(benchmark::State& st) {
    static int round = 0;
    const auto& jit = shared_jit();
    const double cpu0 = children_cpu_seconds();
    for (auto _ : st) {
        const auto r = jit.compile(feature_contract(), module_source(exprs_30) + "// cold " + std::to_string(round++), 4);
        if (!r.ok() || r.cache_hit) st.SkipWithError("expected a fresh compile");
    }
    st.counters["compiler_cpu_s"] = (children_cpu_seconds() - cpu0) / static_cast<double>(st.iterations());
}

void cache_hit(benchmark::State& st) {
    const auto& jit = shared_jit();
    const std::string src = tasks::cartpole_features::source();
    const auto names = tasks::cartpole_features().names();
    (void)jit.compile(feature_contract(), src, 4);
    for (auto _ : st) {
        const auto r = jit.compile(feature_contract(), src, 4);
        if (!r.cache_hit) st.SkipWithError("expected a cache hit");
        const feature_module m(r.module_path, 4, names, module_isolation::in_process); // dlopen + check; dlclose at scope end
        benchmark::DoNotOptimize(m.num_features());
    }
}

void probe(benchmark::State& st) {
    const auto& jit = shared_jit();
    const auto r = jit.compile(feature_contract(), tasks::cartpole_features::source(), 4);
    const Eigen::MatrixXf obs = cartpole_like_states(1024);
    for (auto _ : st) {
        const auto p = probe_module(r.module_path, feature_contract(), obs);
        if (!p.ok()) st.SkipWithError(p.diag.str().c_str());
    }
}

constexpr Eigen::Index batch = 4096;

template <int Which, module_isolation Iso = module_isolation::in_process, Eigen::Index Batch = batch>
void eval_module(benchmark::State& st) {
    feature_module m = load(Which == 30 ? module_source(exprs_30) : module_source(exprs_4), Iso);
    const Eigen::MatrixXf obs = cartpole_like_states(Batch);
    Eigen::MatrixXf out;
    for (auto _ : st) {
        m.compute(obs, out);
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
    }
    st.SetItemsProcessed(st.iterations() * Batch);
    st.counters["ns_per_state"] = benchmark::Counter(static_cast<double>(st.iterations() * Batch),
                                                     benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

/// The module without the host's non-finite guard: what the guard itself costs.
template <int Which>
void eval_isolated(benchmark::State& st) {
    eval_module<Which, module_isolation::process>(st);
}

void round_trip_512(benchmark::State& st) { eval_module<4, module_isolation::process, 512>(st); }

template <int Which>
void eval_module_unguarded(benchmark::State& st) {
    const std::string src = Which == 30 ? module_source(exprs_30) : module_source(exprs_4);
    const feature_module probed = load(src);
    const loaded_module m(probed.path(), feature_contract(), 4, probed.names());
    const Eigen::MatrixXf obs = cartpole_like_states(batch);
    Eigen::MatrixXf out;
    for (auto _ : st) {
        m.run(obs, nullptr, out);
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
    }
    st.SetItemsProcessed(st.iterations() * batch);
    st.counters["ns_per_state"] = benchmark::Counter(static_cast<double>(st.iterations() * batch),
                                                     benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

template <int Which>
void eval_host(benchmark::State& st) {
    const Eigen::MatrixXf obs = cartpole_like_states(batch);
    Eigen::MatrixXf out;
    for (auto _ : st) {
        host_features<Which>(obs, out);
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
    }
    st.SetItemsProcessed(st.iterations() * batch);
    st.counters["ns_per_state"] = benchmark::Counter(static_cast<double>(st.iterations() * batch),
                                                     benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

/// The hand-written Cartpole FeatureFn (the same function through the Features adaptor, in the host).
void eval_host_adaptor_4(benchmark::State& st) {
    tasks::cartpole_features h;
    const Eigen::MatrixXf obs = cartpole_like_states(batch);
    Eigen::MatrixXf out;
    for (auto _ : st) {
        h.compute(obs, out);
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
    }
    st.SetItemsProcessed(st.iterations() * batch);
    st.counters["ns_per_state"] = benchmark::Counter(static_cast<double>(st.iterations() * batch),
                                                     benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

} // namespace

BENCHMARK(compile_cold_empty_cache)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(5);
BENCHMARK(compile_cold)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(9);
BENCHMARK(compile_cold_30)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(5);
BENCHMARK(cache_hit)->UseRealTime()->Unit(benchmark::kMicrosecond)->Repetitions(3);
BENCHMARK(probe)->UseRealTime()->Unit(benchmark::kMillisecond)->Repetitions(3);
BENCHMARK_TEMPLATE(eval_module, 4)->Unit(benchmark::kMicrosecond)->Repetitions(3);
BENCHMARK_TEMPLATE(eval_module_unguarded, 4)->Unit(benchmark::kMicrosecond)->Repetitions(3);
BENCHMARK_TEMPLATE(eval_host, 4)->Unit(benchmark::kMicrosecond)->Repetitions(3);
BENCHMARK(eval_host_adaptor_4)->Unit(benchmark::kMicrosecond)->Repetitions(3);
BENCHMARK_TEMPLATE(eval_module, 30)->Unit(benchmark::kMicrosecond)->Repetitions(3);
BENCHMARK_TEMPLATE(eval_module_unguarded, 30)->Unit(benchmark::kMicrosecond)->Repetitions(3);
BENCHMARK_TEMPLATE(eval_host, 30)->Unit(benchmark::kMicrosecond)->Repetitions(3);
BENCHMARK_TEMPLATE(eval_isolated, 4)->UseRealTime()->Unit(benchmark::kMicrosecond)->Repetitions(3);
BENCHMARK_TEMPLATE(eval_isolated, 30)->UseRealTime()->Unit(benchmark::kMicrosecond)->Repetitions(3);
BENCHMARK(round_trip_512)->UseRealTime()->Unit(benchmark::kMicrosecond)->Repetitions(3);

BENCHMARK_MAIN();
