#pragma once
/// \file
/// The methods of `elemental run --method` as one type list, in the order of the paper's
/// Table 1, and `run_method`, which every caller (the command line, the tables, a user's own
/// program) uses to run one:
///
/// | method    | what learns                                   | reward it trains on              |
/// |-----------|-----------------------------------------------|----------------------------------|
/// | random    | nothing: uniform actions in [-1, 1]           | -                                |
/// | bc        | PPO's actor, regressed on demo actions        | -                                |
/// | irl       | approximate MaxEnt IRL on raw observations    | theta . obs                      |
/// | eureka    | the model writes the reward                   | the written reward               |
/// | elemental | ELEMENTAL (loop/elemental_loop.hpp)           | theta . phi(s), phi by the model |
/// | gt        | PPO                                           | the task's own reward            |
///
/// `run_method` runs the method the config's `run.method` names on a session, adds the wall
/// time accumulated over resumptions (wall.json), and writes summary.json and summary.md: the
/// one writer of a run's summary.
#include <elemental/run/method.hpp>
#include <elemental/run/method_bc.hpp>
#include <elemental/run/method_elemental.hpp>
#include <elemental/run/method_eureka.hpp>
#include <elemental/run/method_gt.hpp>
#include <elemental/run/method_irl.hpp>
#include <elemental/run/method_random.hpp>

#include <chrono>
#include <string>
#include <vector>

namespace elemental {

template <class... Methods>
struct method_list {
    static std::vector<std::string> names() { return {std::string(Methods::name)...}; }
    /// Calls f(std::type_identity<M>{}) for the method called `name`; an unknown name throws
    /// `[elemental.config.choice]` listing the methods.
    template <class F>
    static decltype(auto) visit(const std::string& name, F&& f) {
        return visit_impl<F, Methods...>(name, f);
    }

private:
    template <class F, class M, class... Rest>
    static decltype(auto) visit_impl(const std::string& name, F& f) {
        if (M::name == name) return f(std::type_identity<M>{});
        if constexpr (sizeof...(Rest) > 0) return visit_impl<F, Rest...>(name, f);
        else {
            std::string known;
            for (const auto& n : names()) known += (known.empty() ? "" : ", ") + n;
            throw config_error("elemental.config.choice", "--method \"" + name + "\" is not one of: " + known);
        }
    }
};

using all_methods = method_list<random_method, bc_method, irl_method, eureka_method, elemental_method, gt_method>;

/// The methods, in the order of the paper's Table 1.
inline std::vector<std::string> method_names() { return all_methods::names(); }

/// Throws `[elemental.config.choice]` naming `m` when it is not a method.
inline void check_method(const std::string& m) {
    all_methods::visit(m, []<class M>(std::type_identity<M>) { return 0; });
}

/// Runs the run in `root` (its config.json holds the resolved config) for task W, writes its
/// summary and returns it. `notes`: a person's notes before the reflections (loop/human_note.hpp).
template <class W>
run_summary run_method(const std::filesystem::path& root, const json& cfg, const note_provider& notes = {}) {
    const run_settings rs = run_settings::from_json(config_section(cfg, "run"));
    return all_methods::visit(rs.method, [&]<class M>(std::type_identity<M>) {
        static_assert(Method<M, W>);
        const run_dir dir(root);
        const double before = dir.exists("wall.json") ? dir.read_json("wall.json").value("seconds", 0.0) : 0.0;
        const auto t0 = std::chrono::steady_clock::now();
        run_session<W> session(root, cfg);
        session.set_note_provider(notes);
        method_outcome o = M::run(session);
        const double total = before + std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        dir.write_json("wall.json", {{"seconds", total}});
        o.summary.wall_seconds = total;
        write_summary(dir, o.summary, o.note);
        return o.summary;
    });
}

} // namespace elemental
