#pragma once
/// \file
/// A run session: everything one run of any method needs, composed once from the run's resolved
/// config (run/config.hpp) and its directory: the task's config and spec, the loop and PPO
/// settings, the demonstrations (recorded in the run directory, imported from a user's dataset
/// with `run.demos`, or rolled out from the task's committed expert), the context the model
/// drafts from, probe states for the JIT, environments, pictures, and the VLM backend stack
/// (backend -> recording into RUN/vlm -> accounting into RUN/vlm_usage.json). Every method
/// (run/method_*.hpp) takes a session; `elemental run`, `elemental table` and a user's own
/// program make one the same way.
#include <elemental/demo/dataset.hpp>
#include <elemental/demo/rollout.hpp>
#include <elemental/demo/text_demo.hpp>
#include <elemental/demo/visual_demo.hpp>
#include <elemental/features/build.hpp>
#include <elemental/loop/elemental_loop.hpp>
#include <elemental/loop/human_note.hpp>
#include <elemental/loop/prompts.hpp>
#include <elemental/loop/reflector.hpp>
#include <elemental/render/image.hpp>
#include <elemental/rl/ppo.hpp>
#include <elemental/run/config.hpp>
#include <elemental/run/summary.hpp>
#include <elemental/sim/vec_env.hpp>
#include <elemental/sim/world.hpp>
#include <elemental/util/paths.hpp>
#include <elemental/util/run_dir.hpp>
#include <elemental/vlm/accounting.hpp>
#include <elemental/vlm/cache.hpp>
#include <elemental/vlm/factory.hpp>
#include <elemental/vlm/offline/features.hpp>

#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

namespace elemental {

/// Seeds a session derives from the run's seed, named once (each method reads them here).
namespace run_seeds {
inline constexpr std::uint64_t demos = 0xDE40;    ///< demonstration rollouts and pictures
inline constexpr std::uint64_t probe = 0x9B0BE;   ///< the random rollouts of the probe states
inline constexpr std::uint64_t random = 0x52;     ///< the random policy's actions
inline constexpr std::uint64_t gt = 0x6774;       ///< the ground-truth PPO run
inline constexpr std::uint64_t bc = 0xBC;         ///< the behaviour-cloning network
inline constexpr std::uint64_t eval_env = 2;      ///< evaluation worlds of single-policy methods
inline constexpr std::uint64_t window_env = 0x3D; ///< training-length worlds of untrained methods (Table 1)
} // namespace run_seeds

/// The VLM stack of a session: the backend wrapped in a recorder (RUN/vlm, so a run replays),
/// and the ledger of calls and cost (RUN/vlm_usage.json, so the cost cap holds across resumes).
struct vlm_stack {
    std::shared_ptr<vlm::recording_backend> backend;
    std::shared_ptr<vlm::accounting> ledger;
    std::string name;
    bool is_language_model = false;

    /// The summary's `vlm` entry for what this stack did.
    [[nodiscard]] vlm_summary summary() const { return {name, is_language_model, ledger->to_json()}; }
};

template <class W>
class run_session {
    static_assert(check_world<W>());

public:
    using world_type = W;
    using env_type = vec_env<W>;

    /// `cfg` is the run's resolved config (run/config.hpp: `resolve_run_config`).
    run_session(const std::filesystem::path& root, json cfg)
        : dir_(root), cfg_(std::move(cfg)), tcfg_(W::config::from_json(config_section(cfg_, "task"))), spec_(W::make_spec(tcfg_)),
          lcfg_(loop_config::from_json(config_section(cfg_, "loop"))), pcfg_(ppo_config::from_json(config_section(cfg_, "ppo"))),
          run_(run_settings::from_json(config_section(cfg_, "run"))) {
        demos_ = load_or_make_demos();
        for (const auto& t : demos_.trajectories) states_.trajectories.push_back(t.next_obs);
    }

    [[nodiscard]] const run_dir& dir() const { return dir_; }
    [[nodiscard]] const json& config() const { return cfg_; }
    [[nodiscard]] const typename W::config& task_config() const { return tcfg_; }
    [[nodiscard]] const task_spec& spec() const { return spec_; }
    [[nodiscard]] const loop_config& loop() const { return lcfg_; }
    [[nodiscard]] const ppo_config& ppo_settings() const { return pcfg_; }
    [[nodiscard]] const run_settings& settings() const { return run_; }
    [[nodiscard]] const demo_set& demos() const { return demos_; }
    /// The demonstrations' reached states, one obs_dim x T matrix per trajectory.
    [[nodiscard]] const demo_states& demo_trajectories() const { return states_; }
    [[nodiscard]] std::string variant() const {
        const json& t = config_section(cfg_, "task");
        return t.is_object() ? t.value("variant", "original") : "original";
    }

    /// A vectorised environment of `n` worlds with the loop's threads.
    [[nodiscard]] std::unique_ptr<env_type> make_env(int n, std::uint64_t seed) const {
        return std::make_unique<env_type>(tcfg_, vec_env_options{.num_envs = n, .threads = lcfg_.threads, .seed = seed});
    }
    [[nodiscard]] ppo make_ppo(std::uint64_t seed) const { return ppo(spec_.obs_dim, spec_.act_dim, pcfg_, seed); }
    /// PNG of a policy's behaviour, drawn as the demonstration is (empty for a World that cannot be drawn).
    [[nodiscard]] std::string render(const act_fn& act) const {
        if constexpr (RenderableWorld<W>) {
            demo::visual_options vo;
            return render::encode_png(demo::picture_of_policy<W>(tcfg_, act, derive_seed(lcfg_.seed, run_seeds::demos), vo));
        } else {
            return {};
        }
    }
    /// The loops' hooks: pictures of policies when the World can be drawn; a person's notes
    /// before the reflections (`set_note_provider`), and when the run replays a recording
    /// (`run.vlm = replay:DIR`), the notes recorded in DIR for the iterations given none.
    [[nodiscard]] loop_callbacks callbacks() const {
        loop_callbacks cb;
        if constexpr (RenderableWorld<W>) cb.render_policy = [this](const act_fn& a) { return render(a); };
        std::filesystem::path replayed;
        if (run_.vlm.rfind("replay:", 0) == 0) {
            replayed = run_.vlm.substr(7);
            // replay:DIR names a run directory or the recording inside one (RUN/vlm).
            if (std::filesystem::exists(replayed / "backend.json")) replayed = replayed.parent_path();
        }
        if (notes_ || !replayed.empty())
            cb.human_note = [given = notes_, replayed, offline = run_.vlm == "offline"](const note_request& q) {
                std::string note = given ? trimmed_note(given(q)) : std::string();
                if (note.empty() && !replayed.empty() && std::filesystem::exists(replayed / note_file(q.iteration)))
                    note = trimmed_note(read_file(replayed / note_file(q.iteration)));
                if (!note.empty() && offline && !vlm::parse_note_directives(note).any())
                    std::cerr << "elemental: the offline feature engineer reads only `drop NAME`, `keep NAME` and `rescale NAME "
                                 "FACTOR` lines, and this note has none: it goes into the prompt, and changes nothing\n";
                return note;
            };
        return cb;
    }
    /// Where a person's notes come from (loop/human_note.hpp): asked before each reflection that
    /// is not recorded yet; "" = no note.
    void set_note_provider(note_provider p) { notes_ = std::move(p); }

    /// The context the model drafts from: observation code, task text, and the demonstration
    /// as the run's demo input has it (picture, random picture, text, or none).
    [[nodiscard]] draft_context context(bool with_demonstration = true) const {
        draft_context ctx;
        ctx.spec = &spec_;
        ctx.observation_source = observation_source_for<W>(tcfg_);
        ctx.description = spec_.description;
        ctx.show_layout = run_.prompt_layout;
        if (!with_demonstration) return ctx;
        ctx.demo_obs = demos_.states();
        ctx.text_demo = demo::text_demo(demos_);
        const demo_input in = run_.input();
        if (in == demo_input::visual && dir_.exists("demo.png")) ctx.demo_image_png = dir_.read("demo.png");
        if (in == demo_input::random_visual && dir_.exists("random_demo.png")) ctx.demo_image_png = dir_.read("random_demo.png");
        return ctx;
    }

    /// Probe states for the JIT: the demonstrations' and a random policy's (so a feature is also
    /// checked on states the demonstration never visits), with the actions taken there.
    void probe_states(Eigen::MatrixXf& obs, Eigen::MatrixXf& actions) const {
        rollout_options ro;
        ro.num_demos = 4;
        ro.seed = derive_seed(lcfg_.seed, run_seeds::probe);
        const demo_set rnd = rollout_demos<W>(tcfg_, random_policy(ro.seed), ro);
        int total = 0;
        for (const demo_set* set : {&demos_, &rnd})
            for (const auto& t : set->trajectories) total += t.length();
        obs.resize(spec_.obs_dim, total);
        actions.resize(spec_.act_dim, total);
        int at = 0;
        for (const demo_set* set : {&demos_, &rnd})
            for (const auto& t : set->trajectories) {
                obs.middleCols(at, t.length()) = t.next_obs;
                actions.middleCols(at, t.length()) = t.actions;
                at += t.length();
            }
    }
    [[nodiscard]] Eigen::MatrixXf probe_states() const {
        Eigen::MatrixXf obs, act;
        probe_states(obs, act);
        return obs;
    }

    /// The backend stack for `run.vlm`. `offline` makes the offline engineer over `offline_demos`
    /// (its stand-in for seeing the picture); anything else goes through the backend registry.
    [[nodiscard]] vlm_stack make_vlm(std::unique_ptr<vlm::backend> offline) const {
        std::unique_ptr<vlm::backend> inner;
        if (run_.vlm == "offline") inner = std::move(offline);
        else inner = vlm::backend_registry::global().make(run_.vlm, config_section(cfg_, "vlm"));
        vlm_stack s;
        s.is_language_model = inner->is_language_model();
        s.name = inner->name();
        s.ledger = std::make_shared<vlm::accounting>(run_.max_cost);
        if (dir_.exists("vlm_usage.json")) s.ledger->restore(dir_.read_json("vlm_usage.json"));
        s.backend = std::make_shared<vlm::recording_backend>(std::move(inner), dir_.path(vlm::recording_subdir));
        return s;
    }
    /// A reflector over `stack` with `prompts`, booking every exchange in the ledger.
    [[nodiscard]] vlm_reflector make_reflector(const vlm_stack& stack, prompt_set prompts, demo_input input) const {
        vlm_reflector r(stack.backend, std::move(prompts), input);
        r.on_exchange([acct = stack.ledger, dir = dir_, name = stack.name](const vlm::conversation&, const vlm::reply_set& rs) {
            acct->add(rs, "", name);
            dir.write_json("vlm_usage.json", acct->to_json());
            acct->ensure_budget();
        });
        return r;
    }

    /// The summary's common part: what ran, on what, learned from what.
    [[nodiscard]] run_summary summary_head(const std::string& method) const {
        run_summary s;
        s.task = spec_.name;
        s.variant = variant();
        s.method = method;
        s.seed = lcfg_.seed;
        s.success_name = spec_.success_name;
        s.config = lcfg_.to_json();
        s.demo_input = run_.demo_input;
        s.prompt_layout = run_.prompt_layout && spec_.layout_withheld.empty();
        if (run_.prompt_layout && !spec_.layout_withheld.empty())
            s.prompt_layout_note = "--prompt-layout asked for, the layout block withheld: " + spec_.layout_withheld;
        s.demo_picture_of = run_.demo_picture_of;
        s.demo_best_of = demos_.rolled_out;
        s.demo_success = demos_.stats().mean_success;
        s.demo_episode_length = demos_.stats().mean_length;
        return s;
    }

private:
    /// DIR/demos when recorded (resume); else the user's dataset (`run.demos`, with the picture
    /// `run.demo_picture` when given); else the task's committed expert (a variant's own expert
    /// when the task ships one). Saved to DIR/demos with the pictures beside it.
    demo_set load_or_make_demos() {
        if (dir_.exists("demos/demos.json")) return load_demos(dir_.path("demos"), spec_);
        demo_set d;
        int pictured = 0; // the demonstration the picture and the text demonstration show
        const std::uint64_t seed = derive_seed(lcfg_.seed, run_seeds::demos);
        if (!run_.demos.empty()) {
            d = load_demos(run_.demos, spec_);
            if (!run_.demo_picture.empty()) {
                const std::string png = read_file(run_.demo_picture);
                if (png.size() < 8 || png.compare(1, 3, "PNG") != 0)
                    throw io_error("elemental.io.demo_picture", run_.demo_picture + " is not a PNG file");
                dir_.write("demo.png", png);
            }
        } else {
            const std::filesystem::path expert = expert_path();
            ppo p = ppo::from_json(read_json_file(expert));
            if (p.obs_dim() != spec_.obs_dim || p.act_dim() != spec_.act_dim)
                throw io_error("elemental.io.policy", expert.string() + " is a policy for another task (" + std::to_string(p.obs_dim()) +
                                                          " -> " + std::to_string(p.act_dim()) + ")");
            rollout_options ro;
            ro.seed = seed;
            ro.policy_name = expert.string();
            ro.best_of = run_.demo_best_of;
            ro.check();
            if constexpr (RenderableWorld<W>) {
                auto rec = demo::record_demos<W>(tcfg_, policy_from(std::move(p), "mean", ro.seed), ro, demo::visual_options{},
                                                 demo::picture_choice::parse(run_.demo_picture_of, "run.demo_picture_of"));
                d = std::move(rec.demos);
                pictured = rec.pictured;
                dir_.write("demo.png", render::encode_png(rec.picture));
            } else {
                d = rollout_demos<W>(tcfg_, policy_from(std::move(p), "mean", ro.seed), ro);
            }
        }
        save_demos(dir_.path("demos"), d);
        if constexpr (RenderableWorld<W>)
            dir_.write("random_demo.png",
                       render::encode_png(demo::picture_of_policy<W>(tcfg_, random_policy(seed), seed, demo::visual_options{})));
        dir_.write("text_demo.txt", demo::text_demo(d, pictured));
        return d;
    }

    std::filesystem::path expert_path() const {
        const std::filesystem::path tdir = data_root() / "tasks" / spec_.name;
        std::filesystem::path expert = tdir / "expert.json";
        if constexpr (requires { tcfg_.variant; })
            if (const auto v = tdir / ("expert_" + tcfg_.variant + ".json"); std::filesystem::exists(v)) expert = v;
        if (!std::filesystem::exists(expert))
            throw io_error("elemental.io.missing", "no demonstrations for task " + spec_.name + ": no expert at " + expert.string() +
                                                       " (give your own with --demos DIR, or train one: elemental train --task " +
                                                       spec_.name + " --reward gt)");
        return expert;
    }

    run_dir dir_;
    json cfg_;
    typename W::config tcfg_;
    task_spec spec_;
    loop_config lcfg_;
    ppo_config pcfg_;
    run_settings run_;
    demo_set demos_;
    demo_states states_;
    note_provider notes_;
};

} // namespace elemental
