#pragma once
/// \file
/// Demonstrations on disk and in memory (DESIGN.md, "Demonstrations and pictures").
///
/// A demonstration set is a directory:
///
///   demos.json              header: format "elemental.demos", version 1, task, dimensions,
///                           observation layout, per-trajectory lengths / returns / success,
///                           the policy that produced them, the seed, and the array files;
///                           "selection" {"kept": "most successful", "rolled_out": M} when the
///                           set is the most successful of M episodes (`--best-of`, ours)
///   observations.npy        float32 (T_total, obs_dim): s_t, the state each action was taken in
///   next_observations.npy   float32 (T_total, obs_dim): s_{t+1}, the state the step reached (the
///                           terminal state on a trajectory's last step); the ground-truth reward
///                           r_t is computed on it, so feature counts should be too
///   actions.npy             float32 (T_total, act_dim): a_t as applied (clamped to [-1, 1])
///   rewards.npy             float32 (T_total,): ground-truth reward r_t
///   success.npy             float32 (T_total,): the task's per-step success signal
///   episode_lengths.npy     int32 (N,): trajectory i is rows [sum(len[:i]), sum(len[:i+1]))
///
/// In numpy: `obs = np.load("observations.npy"); parts = np.split(obs, np.cumsum(np.load(
/// "episode_lengths.npy"))[:-1])`. A (T, d) C-order array is an Eigen d x T matrix, so each
/// trajectory loads as the obs_dim x T block the rest of elemental uses.
///
/// Loading validates everything against the header and, when given, the task's spec: format and
/// version, task name, dimensions, every array's presence, dtype, shape and length (a truncated
/// file is caught by its byte count), lengths summing to the total, finite values. A problem is
/// one `io_error` line `[elemental.io.demo_<what>] <file>: <problem>`. This header includes
/// neither Bullet nor OSMesa.
#include <elemental/demo/npy.hpp>
#include <elemental/sim/task_spec.hpp>
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/error.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <numeric>
#include <string>
#include <vector>

namespace elemental {

/// The on-disk format version this build writes and reads.
inline constexpr int demo_format_version = 1;

/// One demonstration episode of T steps.
struct demo_trajectory {
    Eigen::MatrixXf obs;      ///< obs_dim x T: s_0 .. s_{T-1}
    Eigen::MatrixXf next_obs; ///< obs_dim x T: s_1 .. s_T (s_T terminal)
    Eigen::MatrixXf actions;  ///< act_dim x T, as applied
    Eigen::VectorXf rewards;  ///< T ground-truth rewards (on next_obs)
    Eigen::VectorXf success;  ///< T per-step success signals
    bool timeout = false;     ///< ended by the time limit rather than by failing

    [[nodiscard]] int length() const noexcept { return static_cast<int>(obs.cols()); }
    [[nodiscard]] double episode_return() const { return static_cast<double>(rewards.sum()); }
};

/// Per-trajectory numbers (what a loop prints and a report tabulates).
struct demo_stats {
    std::vector<int> lengths;
    std::vector<double> returns;
    std::vector<double> success; ///< the task's success metric per trajectory
    double mean_length = 0, mean_return = 0, mean_success = 0;
    int total_steps = 0;
};

/// A set of demonstrations of one task.
struct demo_set {
    std::string task;
    int obs_dim = 0;
    int act_dim = 0;
    std::vector<obs_field> layout;
    success_kind success = success_kind::episode_length;
    std::string success_name;
    std::string policy;             ///< where the actions came from (expert file, "pd", "random")
    std::string action_mode = "mean"; ///< "mean" (deterministic) or "sample"
    std::uint64_t seed = 0;
    /// Episodes rolled out when only the most successful were kept (`most_successful`, `keep_only`; an
    /// option of ours, `elemental demos --best-of`); 0: every rolled-out episode is here.
    int rolled_out = 0;
    std::vector<demo_trajectory> trajectories;

    [[nodiscard]] int size() const noexcept { return static_cast<int>(trajectories.size()); }

    /// The indices of the `k` most successful trajectories by the task's metric (`success_of`;
    /// ties go to the longer, then to the earlier), in their recorded order.
    [[nodiscard]] std::vector<int> most_successful(int k) const {
        if (k < 1 || k > size())
            throw config_error("elemental.config.range", "keep the " + std::to_string(k) + " most successful of " +
                                                             std::to_string(size()) + " trajectories");
        std::vector<int> order(static_cast<std::size_t>(size()));
        std::iota(order.begin(), order.end(), 0);
        std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
            const double sa = success_of(a), sb = success_of(b);
            if (sa != sb) return sa > sb;
            return trajectories[static_cast<std::size_t>(a)].length() > trajectories[static_cast<std::size_t>(b)].length();
        });
        order.resize(static_cast<std::size_t>(k));
        std::sort(order.begin(), order.end());
        return order;
    }

    /// Keeps only the trajectories `keep` (indices, in that order) and records how many were
    /// rolled out.
    void keep_only(const std::vector<int>& keep) {
        std::vector<demo_trajectory> kept;
        for (int i : keep) kept.push_back(std::move(trajectories.at(static_cast<std::size_t>(i))));
        if (rolled_out == 0) rolled_out = size();
        trajectories = std::move(kept);
    }

    /// The task's success metric of trajectory i: its length for episode-length tasks, the mean
    /// per-step signal for mean-per-step tasks (reference/isaacgym_tasks.md).
    [[nodiscard]] double success_of(int i) const {
        const auto& t = trajectories[static_cast<std::size_t>(i)];
        if (success == success_kind::episode_length) return t.length();
        if (success == success_kind::episode_success) return t.length() ? static_cast<double>(t.success.sum()) : 0.0;
        if (success == success_kind::consecutive_successes) // the goal count at the last step
            return t.length() ? static_cast<double>(t.success[t.length() - 1]) : 0.0;
        return t.length() ? static_cast<double>(t.success.mean()) : 0.0;
    }

    [[nodiscard]] demo_stats stats() const {
        demo_stats s;
        for (int i = 0; i < size(); ++i) {
            const auto& t = trajectories[static_cast<std::size_t>(i)];
            s.lengths.push_back(t.length());
            s.returns.push_back(t.episode_return());
            s.success.push_back(success_of(i));
            s.total_steps += t.length();
        }
        if (size()) {
            s.mean_length = static_cast<double>(s.total_steps) / size();
            s.mean_return = std::accumulate(s.returns.begin(), s.returns.end(), 0.0) / size();
            s.mean_success = std::accumulate(s.success.begin(), s.success.end(), 0.0) / size();
        }
        return s;
    }

    /// Every trajectory's reached states side by side: obs_dim x total_steps (next_obs), the
    /// states on which demonstration feature counts are taken.
    [[nodiscard]] Eigen::MatrixXf states() const { return stack(&demo_trajectory::next_obs, obs_dim); }
    /// Every trajectory's s_t side by side: obs_dim x total_steps.
    [[nodiscard]] Eigen::MatrixXf start_states() const { return stack(&demo_trajectory::obs, obs_dim); }

private:
    Eigen::MatrixXf stack(Eigen::MatrixXf demo_trajectory::*m, int rows) const {
        int total = 0;
        for (const auto& t : trajectories) total += t.length();
        Eigen::MatrixXf out(rows, total);
        int at = 0;
        for (const auto& t : trajectories) {
            out.middleCols(at, t.length()) = t.*m;
            at += t.length();
        }
        return out;
    }
};

namespace demo_detail {

inline const char* success_kind_name(success_kind k) {
    return k == success_kind::episode_length ? "episode_length"
           : k == success_kind::episode_success ? "episode_success"
           : k == success_kind::consecutive_successes ? "consecutive_successes"
                                               : "mean_per_step";
}

template <class Get>
std::vector<float> gather(const demo_set& d, int rows, Get get) {
    std::vector<float> v;
    for (const auto& t : d.trajectories) {
        const auto& m = get(t);
        v.insert(v.end(), m.data(), m.data() + static_cast<std::ptrdiff_t>(rows) * t.length());
    }
    return v;
}

[[noreturn]] inline void demo_fail(std::string_view what, const std::filesystem::path& file, const std::string& msg) {
    throw io_error(std::string("elemental.io.demo_") + std::string(what), file.string() + ": " + msg);
}

} // namespace demo_detail

/// Writes `d` into `dir` (created if needed): the arrays first, the header last, each atomically,
/// so a directory with a header always has its arrays. Output depends only on `d` (no dates), so
/// the same seed gives the same bytes.
inline void save_demos(const std::filesystem::path& dir, const demo_set& d) {
    const auto T = static_cast<std::int64_t>(d.stats().total_steps);
    const auto N = static_cast<std::int64_t>(d.size());
    for (const auto& t : d.trajectories)
        if (t.obs.rows() != d.obs_dim || t.next_obs.rows() != d.obs_dim || t.actions.rows() != d.act_dim ||
            t.next_obs.cols() != t.length() || t.actions.cols() != t.length() || t.rewards.size() != t.length() ||
            t.success.size() != t.length())
            throw io_error("elemental.io.demo_shape", (dir / "demos.json").string() +
                                                          ": a trajectory's arrays disagree with its length or the set's dimensions");
    auto f32 = [&](const char* file, std::vector<std::int64_t> shape, const std::vector<float>& v) {
        write_file_atomic(dir / file, npy::encode_f32(shape, v.data(), v.size()));
    };
    f32("observations.npy", {T, d.obs_dim}, demo_detail::gather(d, d.obs_dim, [](const auto& t) -> const auto& { return t.obs; }));
    f32("next_observations.npy", {T, d.obs_dim},
        demo_detail::gather(d, d.obs_dim, [](const auto& t) -> const auto& { return t.next_obs; }));
    f32("actions.npy", {T, d.act_dim}, demo_detail::gather(d, d.act_dim, [](const auto& t) -> const auto& { return t.actions; }));
    f32("rewards.npy", {T}, demo_detail::gather(d, 1, [](const auto& t) -> const auto& { return t.rewards; }));
    f32("success.npy", {T}, demo_detail::gather(d, 1, [](const auto& t) -> const auto& { return t.success; }));
    const auto st = d.stats();
    std::vector<std::int32_t> lengths(st.lengths.begin(), st.lengths.end());
    write_file_atomic(dir / "episode_lengths.npy", npy::encode_i32({N}, lengths.data(), lengths.size()));

    json h;
    h["format"] = "elemental.demos";
    h["version"] = demo_format_version;
    h["task"] = d.task;
    h["obs_dim"] = d.obs_dim;
    h["act_dim"] = d.act_dim;
    json layout = json::array();
    for (const auto& f : d.layout) layout.push_back({{"name", f.name}, {"begin", f.begin}, {"end", f.end}});
    h["observation_layout"] = layout;
    h["num_trajectories"] = N;
    h["total_steps"] = T;
    h["episode_lengths"] = st.lengths;
    std::vector<bool> timeouts;
    for (const auto& t : d.trajectories) timeouts.push_back(t.timeout);
    h["timeouts"] = timeouts;
    h["returns"] = st.returns;
    h["success"] = {{"name", d.success_name},
                    {"kind", demo_detail::success_kind_name(d.success)},
                    {"per_trajectory", st.success},
                    {"mean", st.mean_success}};
    h["policy"] = {{"source", d.policy}, {"actions", d.action_mode}};
    if (d.rolled_out > 0) h["selection"] = {{"kept", "most successful"}, {"rolled_out", d.rolled_out}};
    h["seed"] = d.seed;
    auto arr = [](const char* file, const char* dtype, std::vector<std::int64_t> shape) {
        return json{{"file", file}, {"dtype", dtype}, {"shape", shape}};
    };
    h["arrays"] = {{"observations", arr("observations.npy", "<f4", {T, d.obs_dim})},
                   {"next_observations", arr("next_observations.npy", "<f4", {T, d.obs_dim})},
                   {"actions", arr("actions.npy", "<f4", {T, d.act_dim})},
                   {"rewards", arr("rewards.npy", "<f4", {T})},
                   {"success", arr("success.npy", "<f4", {T})},
                   {"episode_lengths", arr("episode_lengths.npy", "<i4", {N})}};
    write_file_atomic(dir / "demos.json", h.dump(2) + "\n");
}

/// Reads and validates the demonstration set in `dir`. With `spec`, the task name and the
/// dimensions must match it (a cartpole demo given to an ant run fails here, not in the IRL).
inline demo_set load_demos(const std::filesystem::path& dir, const task_spec* spec = nullptr) {
    namespace fs = std::filesystem;
    using demo_detail::demo_fail;
    const fs::path hp = dir / "demos.json";
    if (!fs::exists(hp))
        demo_fail("missing", hp, "no demonstration header here (write one with `elemental demos --task <task> --out " +
                                     dir.string() + "`)");
    json h;
    try {
        h = json::parse(read_file(hp));
    } catch (const json::parse_error& e) {
        demo_fail("header", hp, std::string("not valid JSON (") + e.what() + ")");
    }
    auto need = [&](const char* key) -> const json& {
        if (!h.is_object() || !h.contains(key)) demo_fail("header", hp, std::string("has no \"") + key + "\" entry");
        return h.at(key);
    };
    auto need_int = [&](const char* key) -> std::int64_t {
        const json& v = need(key);
        if (!v.is_number_integer()) demo_fail("header", hp, std::string("\"") + key + "\" = " + v.dump() + " must be an integer");
        return v.get<std::int64_t>();
    };
    if (!need("format").is_string() || need("format").get<std::string>() != "elemental.demos")
        demo_fail("header", hp, "format " + need("format").dump() + " is not \"elemental.demos\"");
    const auto version = need_int("version");
    if (version != demo_format_version)
        demo_fail("version", hp, "format version " + std::to_string(version) + " is not the version this build reads (" +
                                     std::to_string(demo_format_version) + "); re-create the demonstrations");
    demo_set d;
    if (!need("task").is_string()) demo_fail("header", hp, "\"task\" must be a string");
    d.task = need("task").get<std::string>();
    d.obs_dim = static_cast<int>(need_int("obs_dim"));
    d.act_dim = static_cast<int>(need_int("act_dim"));
    if (d.obs_dim < 1 || d.act_dim < 1)
        demo_fail("header", hp, "obs_dim " + std::to_string(d.obs_dim) + " / act_dim " + std::to_string(d.act_dim) +
                                    " must be >= 1");
    if (spec) {
        if (d.task != spec->name)
            demo_fail("task", hp, "demonstrations of task \"" + d.task + "\", expected \"" + spec->name + "\"");
        if (d.obs_dim != spec->obs_dim || d.act_dim != spec->act_dim)
            demo_fail("shape", hp, "obs_dim " + std::to_string(d.obs_dim) + " / act_dim " + std::to_string(d.act_dim) +
                                       " but task " + spec->name + " has " + std::to_string(spec->obs_dim) + " / " +
                                       std::to_string(spec->act_dim) + " (recorded with another version of the task?)");
        d.layout = spec->layout;
        d.success = spec->success;
        d.success_name = spec->success_name;
    } else {
        for (const auto& f : need("observation_layout"))
            d.layout.push_back({f.value("name", ""), f.value("begin", 0), f.value("end", 0), ""});
    }
    if (h.contains("success") && h["success"].is_object()) {
        d.success_name = h["success"].value("name", d.success_name);
        if (!spec)
        {
            const std::string kind = h["success"].value("kind", "episode_length");
            d.success = kind == "mean_per_step"     ? success_kind::mean_per_step
                        : kind == "episode_success" ? success_kind::episode_success
                        : kind == "consecutive_successes" ? success_kind::consecutive_successes
                                                    : success_kind::episode_length;
        }
    }
    if (h.contains("policy") && h["policy"].is_object()) {
        d.policy = h["policy"].value("source", "");
        d.action_mode = h["policy"].value("actions", "mean");
    }
    if (h.contains("seed") && h["seed"].is_number_unsigned()) d.seed = h["seed"].get<std::uint64_t>();
    if (h.contains("selection") && h["selection"].is_object()) d.rolled_out = h["selection"].value("rolled_out", 0);

    const std::int64_t N = need_int("num_trajectories"), T = need_int("total_steps");
    if (N < 1) demo_fail("shape", hp, "num_trajectories = " + std::to_string(N) + " must be >= 1");
    const json& lj = need("episode_lengths");
    if (!lj.is_array() || static_cast<std::int64_t>(lj.size()) != N)
        demo_fail("shape", hp, "episode_lengths has " + std::to_string(lj.is_array() ? lj.size() : 0) +
                                   " entries, num_trajectories is " + std::to_string(N));
    std::vector<int> lengths;
    std::int64_t sum = 0;
    for (const auto& l : lj) {
        if (!l.is_number_integer() || l.get<std::int64_t>() < 1)
            demo_fail("shape", hp, "episode length " + l.dump() + " must be an integer >= 1");
        lengths.push_back(l.get<int>());
        sum += l.get<std::int64_t>();
    }
    if (sum != T)
        demo_fail("shape", hp, "episode_lengths sum to " + std::to_string(sum) + ", total_steps is " + std::to_string(T));
    std::vector<bool> timeouts(static_cast<std::size_t>(N), false);
    if (h.contains("timeouts") && h["timeouts"].is_array() && static_cast<std::int64_t>(h["timeouts"].size()) == N)
        for (std::size_t i = 0; i < timeouts.size(); ++i) timeouts[i] = h["timeouts"][i].is_boolean() && h["timeouts"][i].get<bool>();

    auto load = [&](const char* name, std::vector<std::int64_t> shape, const char* dtype) {
        const fs::path p = dir / name;
        if (!fs::exists(p)) demo_fail("missing", p, "array file missing (listed in demos.json)");
        npy::array a = npy::decode(read_file(p), p.string());
        if (a.descr != dtype) demo_fail("dtype", p, "dtype '" + a.descr + "', expected '" + dtype + "'");
        if (a.shape != shape) {
            auto str = [](const std::vector<std::int64_t>& s) {
                std::string o = "(";
                for (std::size_t i = 0; i < s.size(); ++i) o += (i ? ", " : "") + std::to_string(s[i]);
                return o + ")";
            };
            demo_fail("shape", p, "shape " + str(a.shape) + ", expected " + str(shape) + " from demos.json");
        }
        return a;
    };
    auto floats = [&](const char* name, std::vector<std::int64_t> shape) {
        const fs::path p = dir / name;
        auto v = npy::as_f32(load(name, shape, "<f4"), p.string());
        for (std::size_t i = 0; i < v.size(); ++i)
            if (!std::isfinite(v[i])) {
                const std::int64_t w = shape.size() > 1 ? shape[1] : 1;
                demo_fail("nonfinite", p, "value " + std::to_string(v[i]) + " at row " +
                                              std::to_string(static_cast<std::int64_t>(i) / w) + ", column " +
                                              std::to_string(static_cast<std::int64_t>(i) % w));
            }
        return v;
    };
    const auto obs = floats("observations.npy", {T, d.obs_dim});
    const auto next = floats("next_observations.npy", {T, d.obs_dim});
    const auto act = floats("actions.npy", {T, d.act_dim});
    const auto rew = floats("rewards.npy", {T});
    const auto suc = floats("success.npy", {T});
    const fs::path lp = dir / "episode_lengths.npy";
    const auto lens = npy::as_i32(load("episode_lengths.npy", {N}, "<i4"), lp.string());
    for (std::size_t i = 0; i < lens.size(); ++i)
        if (lens[i] != lengths[i])
            demo_fail("shape", lp, "length of trajectory " + std::to_string(i) + " is " + std::to_string(lens[i]) +
                                       ", demos.json says " + std::to_string(lengths[i]));

    std::int64_t at = 0;
    for (std::size_t i = 0; i < lengths.size(); ++i) {
        const int L = lengths[i];
        demo_trajectory t;
        t.obs = Eigen::Map<const Eigen::MatrixXf>(obs.data() + at * d.obs_dim, d.obs_dim, L);
        t.next_obs = Eigen::Map<const Eigen::MatrixXf>(next.data() + at * d.obs_dim, d.obs_dim, L);
        t.actions = Eigen::Map<const Eigen::MatrixXf>(act.data() + at * d.act_dim, d.act_dim, L);
        t.rewards = Eigen::Map<const Eigen::VectorXf>(rew.data() + at, L);
        t.success = Eigen::Map<const Eigen::VectorXf>(suc.data() + at, L);
        t.timeout = timeouts[i];
        d.trajectories.push_back(std::move(t));
        at += L;
    }
    return d;
}

/// `load_demos` checked against a task's spec.
inline demo_set load_demos(const std::filesystem::path& dir, const task_spec& spec) { return load_demos(dir, &spec); }

} // namespace elemental
