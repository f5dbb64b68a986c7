#pragma once
/// \file
/// The prompts of the paper's appendix, rewritten for the C++ contract, kept as files under
/// `prompts/` (task-independent) and filled here. A `{name}` in a template is replaced by its
/// value; an unknown placeholder left in a filled prompt is an error (a typo must not reach a
/// model).
#include <elemental/sim/task_spec.hpp>
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/error.hpp>
#include <elemental/util/paths.hpp>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <sstream>
#include <string>

namespace elemental {

/// Replaces every {key} of `tmpl` by its value; throws on a placeholder with no value.
inline std::string fill_template(const std::string& tmpl, const std::map<std::string, std::string>& values,
                                 const std::string& what = "prompt") {
    std::string out;
    out.reserve(tmpl.size() * 2);
    std::size_t i = 0;
    while (i < tmpl.size()) {
        const char c = tmpl[i];
        if (c == '{') {
            const auto close = tmpl.find('}', i);
            if (close != std::string::npos) {
                const std::string key = tmpl.substr(i + 1, close - i - 1);
                const bool ident = !key.empty() && key.find_first_not_of("abcdefghijklmnopqrstuvwxyz_0123456789") == std::string::npos;
                if (ident) {
                    const auto it = values.find(key);
                    if (it == values.end())
                        throw config_error("elemental.prompt.placeholder", what + " has {" + key + "} but no value for it");
                    out += it->second;
                    i = close + 1;
                    continue;
                }
            }
        }
        out.push_back(c);
        ++i;
    }
    return out;
}

/// The prompt templates: the paper's five, and the block a person's note is given under
/// (human_note.txt; loop/human_note.hpp), used only when a run has a note.
struct prompt_set {
    std::string system, initial_user, code_output, reflection, repair;
    std::string human_note;

    static prompt_set load(const std::filesystem::path& dir = data_root() / "prompts") {
        prompt_set p;
        p.system = read_file(dir / "system.txt");
        p.initial_user = read_file(dir / "initial_user.txt");
        p.code_output = read_file(dir / "code_output.txt");
        p.reflection = read_file(dir / "reflection.txt");
        p.repair = read_file(dir / "repair.txt");
        // A prompt directory of its own (prompts/eureka) may leave the note's block to the main one.
        const auto note = std::filesystem::exists(dir / "human_note.txt") ? dir / "human_note.txt"
                                                                          : data_root() / "prompts" / "human_note.txt";
        if (std::filesystem::exists(note)) p.human_note = read_file(note);
        return p;
    }
};

/// The layout as the prompt shows it: "[2:3) pole_angle: pole angle from upright (rad)".
inline std::string format_layout(const task_spec& spec) {
    std::ostringstream s;
    for (const auto& f : spec.layout) {
        s << "obs_buf[" << f.begin;
        if (f.end - f.begin > 1) s << ".." << (f.end - 1);
        s << "] " << f.name << ": " << f.meaning << "\n";
    }
    return s.str();
}

/// The layout block of the initial prompt: empty unless `show` (run.prompt_layout, an addition of
/// ours: the paper's model reads the observation code) and the task does not withhold it (a
/// variant that permutes the observation: the code the model reads shows the permutation, and
/// labelled index ranges would give it away).
inline std::string layout_block(const task_spec& spec, bool show) {
    if (!show || !spec.layout_withheld.empty()) return "";
    return "\nObservation layout (index ranges and meaning):\n" + format_layout(spec);
}

/// Which demonstration the initial prompt describes (the paper's visual-input ablations).
enum class demo_input { visual, none, text, random_visual };

/// The sentence that introduces the demonstration in the initial user prompt.
inline std::string demo_sentence(const task_spec& spec, demo_input in, const std::string& text_demo) {
    switch (in) {
    case demo_input::none: return "";
    case demo_input::text:
        return "A demonstration of how to accomplish the task is given as observation vectors, evenly sampled along "
               "one episode:\n" + text_demo;
    case demo_input::visual:
    case demo_input::random_visual:
        break;
    }
    if (spec.visual == visual_demo_kind::keyframes)
        return "Four keyframes of a demonstration of how to accomplish the task are shown in the image, in order.";
    return "A demonstration of how to accomplish the task is shown in the image: frames along the episode are "
           "superimposed, earlier frames fainter, later frames more solid.";
}

/// Text of the initial user message (the image, if any, is attached by the caller).
inline std::string initial_user_text(const prompt_set& p, const task_spec& spec, std::string_view obs_code,
                                     demo_input in, const std::string& text_demo, bool show_layout = false) {
    return fill_template(p.initial_user, {{"task_obs_code", std::string(obs_code)},
                                          {"task_obs_layout_block", layout_block(spec, show_layout)},
                                          {"task_description", spec.description},
                                          {"demo_sentence", demo_sentence(spec, in, text_demo)}},
                         "initial_user.txt") +
           "\n" + fill_template(p.code_output, {}, "code_output.txt");
}

/// Text of a repair request after a failed check (the paper's "traceback" re-prompt).
inline std::string repair_text(const prompt_set& p, const std::string& diagnostic) {
    return fill_template(p.repair, {{"diagnostic", diagnostic}}, "repair.txt") + "\n" +
           fill_template(p.code_output, {}, "code_output.txt");
}

} // namespace elemental
