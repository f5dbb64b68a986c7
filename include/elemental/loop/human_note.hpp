#pragma once
/// \file
/// A person in the loop (the paper's conclusion: "incorporating human feedback in the
/// self-reflection process"). Before a reflection, a note from a person (a file, or typed at the
/// terminal after seeing the Box 2 feedback and the picture of the best candidate's policy) can
/// join the feedback: it goes into the reflection message under its own heading
/// (prompts/human_note.txt), after Box 2 and its tips and before the code-output instruction.
///
/// The note that shaped iteration i is recorded as DIR/iter_<i>/note.md, before that
/// iteration's replies are asked for; a recorded note is used again on resume and never asked
/// for twice, and an iteration whose replies were recorded without a note keeps having none.
/// With no note the reflection message is byte for byte the paper's.
#include <elemental/loop/prompts.hpp>
#include <elemental/util/run_dir.hpp>

#include <filesystem>
#include <functional>
#include <istream>
#include <ostream>
#include <string>

namespace elemental {

/// What a person is shown before a reflection.
struct note_request {
    int iteration = 0;                   ///< the iteration the note will shape (>= 1)
    std::string best_dir;                ///< the candidate reflected on, e.g. "iter_0/sample_1"
    std::string feedback_text;           ///< its Box 2 feedback (the reflection message without a note)
    std::filesystem::path policy_picture; ///< its policy.png (may not exist for a World that cannot be drawn)
};

/// Gives the note for a reflection ("" = none). Called once per reflection that is not recorded.
using note_provider = std::function<std::string(const note_request&)>;

/// Where the note that shaped iteration `it` is recorded.
inline std::string note_file(int it) { return "iter_" + std::to_string(it) + "/note.md"; }

/// The note with surrounding blank lines removed and line endings normalised ("" when blank).
inline std::string trimmed_note(std::string s) {
    std::string out;
    out.reserve(s.size());
    for (std::size_t i = 0; i < s.size(); ++i)
        if (s[i] != '\r') out.push_back(s[i]);
    const auto b = out.find_first_not_of(" \t\n");
    if (b == std::string::npos) return "";
    const auto e = out.find_last_not_of(" \t\n");
    return out.substr(b, e - b + 1);
}

/// The note's block as the model reads it (prompts/human_note.txt filled).
inline std::string human_note_block(const prompt_set& p, const std::string& note) {
    if (p.human_note.empty())
        throw config_error("elemental.prompt.missing", "a note was given but the prompts have no human_note.txt");
    return fill_template(p.human_note, {{"note", note}}, "human_note.txt");
}

/// The reflection message with the person's note: Box 2 and its tips, the note's block, then the
/// code-output instruction (a message without that instruction gets the block at its end).
/// An empty note leaves the message unchanged.
inline std::string with_human_note(const prompt_set& p, const std::string& feedback, const std::string& note) {
    if (note.empty()) return feedback;
    const std::string block = human_note_block(p, note);
    const std::string tail = "\n" + fill_template(p.code_output, {}, "code_output.txt");
    if (feedback.size() >= tail.size() && feedback.compare(feedback.size() - tail.size(), tail.size(), tail) == 0)
        return feedback.substr(0, feedback.size() - tail.size()) + "\n" + block + tail;
    return feedback + (feedback.empty() || feedback.back() == '\n' ? "\n" : "\n\n") + block;
}

/// The note for iteration `it`, reflecting on `best_dir` with `feedback`: the recorded one, none
/// when the iteration's replies were recorded without one, else the provider's (recorded before
/// it is returned).
inline std::string note_for_iteration(const run_dir& dir, int it, const std::string& best_dir, const std::string& feedback,
                                      const note_provider& provider) {
    const std::string file = note_file(it);
    if (dir.exists(file)) return trimmed_note(dir.read(file));
    if (!provider || dir.exists("iter_" + std::to_string(it) + "/replies.json")) return "";
    const std::string note =
        trimmed_note(provider(note_request{it, best_dir, feedback, dir.path(best_dir + "/policy.png")}));
    if (!note.empty()) dir.write(file, note + "\n");
    return note;
}

/// `--ask`: shows `q` on `out` (the Box 2 feedback without the code-output instruction, and
/// where the picture of the best candidate's policy is), then reads the note from `in` until a
/// line holding only "." or the end of input. An empty note adds nothing.
inline std::string ask_note(std::istream& in, std::ostream& out, const note_request& q, const prompt_set& p) {
    std::string shown = q.feedback_text;
    const std::string tail = "\n" + fill_template(p.code_output, {}, "code_output.txt");
    if (shown.size() >= tail.size() && shown.compare(shown.size() - tail.size(), tail.size(), tail) == 0)
        shown.resize(shown.size() - tail.size());
    out << "\n=== before the reflection of iter_" << q.iteration << ": the feedback on " << q.best_dir << " ===\n"
        << shown << "\n=== the picture of its policy: "
        << (std::filesystem::exists(q.policy_picture) ? q.policy_picture.string() : std::string("(none: the task cannot be drawn)"))
        << "\n=== your note for this reflection (the offline engineer reads lines `drop NAME`, `keep NAME`, "
           "`rescale NAME FACTOR`; a VLM reads it all);\n=== end with a line holding only \".\" or with Ctrl-D; "
           "an empty note adds nothing:\n"
        << std::flush;
    std::string note, line;
    while (std::getline(in, line)) {
        if (line == "." || line == ".\r") break;
        note += line + "\n";
    }
    in.clear();
    return note;
}

} // namespace elemental
