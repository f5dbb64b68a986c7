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
    std::string config, out, resume, variant, feedback;
    bool ask = false;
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
    cmd->add_option("--resume", o->resume,
                    "Continue the run in this directory (its config.json is used; --iterations N adds iterations to it)");
    cmd->add_option("--feedback", o->feedback,
                    "A person's note (text or Markdown) for the next reflection, under its own heading in the prompt");
    cmd->add_flag("--ask", o->ask,
                  "Before each reflection show the feedback and the best policy's picture, and read a note from the terminal");
    cmd->callback([o] {
        std::filesystem::path root;
        json cfg;
        // A note's source is checked before anything runs: a note that cannot be read, or asked
        // for with no terminal, is one line and no work.
        std::string file_note;
        if (!o->feedback.empty()) {
            if (o->ask) throw config_error("elemental.feedback.both", "--feedback " + o->feedback + " and --ask: give one of them");
            std::error_code ec;
            if (!std::filesystem::is_regular_file(o->feedback, ec))
                throw io_error("elemental.feedback.file", "--feedback " + o->feedback + ": no such file");
            file_note = trimmed_note(read_file(o->feedback));
            if (file_note.empty()) throw config_error("elemental.feedback.empty", "--feedback " + o->feedback + ": the file holds no note");
        }
        if (o->ask && ::isatty(0) != 1)
            throw config_error("elemental.feedback.no_terminal",
                               "--ask reads the note from a terminal, and standard input is not one: write the note to a file "
                               "and pass --feedback FILE");
        if (!o->resume.empty()) {
            root = o->resume;
            cfg = read_run_config(root);
            // With --resume only --iterations counts (more of them continue a finished run); the
            // run's other settings are its config.json's.
            collect_field_options(loop_config::fields(), o->loop_given, o->loop_values);
            if (const auto n = o->loop_values.find("iterations"); n != o->loop_values.end())
                cfg = config_with_iterations(root, cfg, loop_config::from_json(json{{"iterations", n->second}}).iterations);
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
        }
        note_provider notes;
        if (!file_note.empty() || o->ask) {
            check_note_has_a_reflection(root, cfg, o->ask ? std::string("--ask") : "--feedback " + o->feedback);
            if (o->ask) {
                notes = [](const note_request& q) { return ask_note(std::cin, std::cerr, q, prompt_set::load()); };
            } else {
                // The file's note shapes the next reflection this command makes, and only that one.
                notes = [file_note, used = std::make_shared<bool>(false)](const note_request&) {
                    if (*used) return std::string();
                    *used = true;
                    return file_note;
                };
            }
        }
        if (o->resume.empty()) open_run(root, cfg);
        else if (cfg != read_run_config(root)) run_dir(root).write_json("config.json", cfg);  // more iterations
        const std::string task = run_settings::from_json(config_section(cfg, "run")).task;
        const run_summary s = cli_task_named(task).run(root, cfg, notes);
        std::cout << run_dir(root).read("summary.md") << "run directory: " << root.string() << "\n";
        if (!s.best) throw error("elemental.run.no_candidate", "no candidate feature function was usable (see " + root.string() + ")");
    });
}

} // namespace elemental::cli
