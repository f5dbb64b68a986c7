#pragma once
// `elemental run --task T`: parses flags into a run_request and calls the library (run/): the
// method named by --method on a run session, writing the run directory documented in the
// README. `--resume DIR` continues a run from its config.json. The options of the `run` and
// `loop` sections come from their field tables, so a key and its option are written once.
#include "common.hpp"

#include <elemental/run/config.hpp>
#include <elemental/run/methods.hpp>

#include <map>
#include <memory>
#include <optional>

namespace elemental::cli {

/// Adds one option per field of C that names one; the values given are collected as JSON.
template <class C>
void add_field_options(CLI::App* cmd, const config_fields<C>& table, std::map<std::string, std::optional<std::string>>& given,
                       std::map<std::string, json>& out, const std::string& skip = "") {
    for (const auto& f : table.fields()) {
        if (f.option.empty() || f.option == skip) continue;
        auto& slot = given[f.option];
        const std::string names = (f.option == "task" ? "-t," : "") + ("--" + f.option);
        if (f.is_flag) cmd->add_flag_callback(names, [&out, f] { out[f.key] = f.from_text(""); }, f.help);
        else cmd->add_option(names, slot, f.help);
    }
}
template <class C>
void collect_field_options(const config_fields<C>& table, const std::map<std::string, std::optional<std::string>>& given,
                           std::map<std::string, json>& out) {
    for (const auto& f : table.fields())
        if (auto it = given.find(f.option); !f.is_flag && it != given.end() && it->second) out[f.key] = f.from_text(*it->second);
}

struct run_cli {
    std::string config, out, resume, variant;
    std::uint64_t seed = 42;
    std::map<std::string, std::optional<std::string>> run_given, loop_given;
    std::map<std::string, json> run_values, loop_values;
};

inline void register_run(CLI::App& app) {
    auto o = std::make_shared<run_cli>();
    auto* cmd = app.add_subcommand("run", "Run ELEMENTAL or a baseline on a task (offline feature engineer by default)");
    add_field_options(cmd, run_settings::fields(), o->run_given, o->run_values);
    add_field_options(cmd, loop_config::fields(), o->loop_given, o->loop_values);
    cmd->add_option("--variant", o->variant, "Task variant (ant: reversed_obs, low_gravity, backward)");
    cmd->add_option("-c,--config", o->config, "Config JSON (default tasks/<task>/config.json)");
    cmd->add_option("-s,--seed", o->seed, "Seed of the run");
    cmd->add_option("-o,--out", o->out, "Run directory (default runs/<task>-seed<seed>)");
    cmd->add_option("--resume", o->resume, "Continue the run in this directory (its config.json is used)");
    cmd->callback([o] {
        std::filesystem::path root;
        json cfg;
        if (!o->resume.empty()) {
            root = o->resume;
            cfg = read_run_config(root);
        } else {
            collect_field_options(run_settings::fields(), o->run_given, o->run_values);
            collect_field_options(loop_config::fields(), o->loop_given, o->loop_values);
            run_request q;
            json run = json(o->run_values);
            q.run = run_settings::from_json(run);
            check_method(q.run.method);
            q.config_path = o->config;
            q.variant = o->variant;
            q.loop = json(o->loop_values);
            q.seed = o->seed;
            cfg = resolve_run_config(q);
            root = o->out.empty() ? std::filesystem::path("runs") / (q.run.task + "-seed" + std::to_string(o->seed))
                                  : std::filesystem::path(o->out);
            open_run(root, cfg);
        }
        const std::string task = run_settings::from_json(config_section(cfg, "run")).task;
        const run_summary s = with_task(task, [&]<class W>(std::type_identity<W>) { return run_method<W>(root, cfg); });
        std::cout << run_dir(root).read("summary.md") << "run directory: " << root.string() << "\n";
        if (!s.best) throw error("elemental.run.no_candidate", "no candidate feature function was usable (see " + root.string() + ")");
    });
}

} // namespace elemental::cli
