#pragma once
/// \file
/// The iteration protocol ElementalLoop and the EUREKA loop share (public, so that a user's own
/// loop can run it too): where an iteration's model replies come from, how a reply is built
/// with repairs, and the iterations themselves, all replayed from the run directory on resume.
///
///   per iteration: n replies (drafted, or reflected on the previous iteration's best and its
///   feedback) -> one candidate_result per reply -> the best usable one by the selection -> the
///   code execution rates -> iter_<i>/summary.json.
#include <elemental/concepts.hpp>
#include <elemental/loop/human_note.hpp>
#include <elemental/loop/prompts.hpp>
#include <elemental/loop/results.hpp>
#include <elemental/util/error.hpp>
#include <elemental/util/run_dir.hpp>
#include <elemental/vlm/message.hpp>

#include <exception>
#include <functional>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace elemental {

/// The result of building one reply into features (or a reward): usable, or the diagnostic
/// that goes back to the model.
template <class F>
struct feature_build {
    std::optional<F> features;
    std::string source;     ///< the extracted source (may be empty when extraction failed)
    std::string tag;        ///< stable error tag of the diagnostic
    std::string diagnostic; ///< short text for the re-prompt
};

/// Where lines of progress go.
using log_fn = std::function<void(const std::string&)>;

/// Names a loop's lines of progress and its units, so that the log says what the run
/// directory says: iteration i is `iter_<i>` and sample s is `sample_<s>`, both from 0.
inline std::string unit_name(int it) { return "iter_" + std::to_string(it); }
inline std::string unit_name(int it, int s) { return unit_name(it) + "/sample_" + std::to_string(s); }

/// The n replies of iteration `it`: from DIR/iter_<it>/replies.json when recorded, else drafted
/// (first iteration, or nothing to reflect on) or reflected on `best_reply` with its feedback;
/// recorded before they are returned. `what` names the lines of progress.
template <class Reflector>
std::vector<std::string> replies_for(const run_dir& dir, Reflector& reflector, const draft_context& ctx, int it, int samples,
                                     const std::string& best_reply, const std::string& best_feedback, const log_fn& log,
                                     const std::string& draft_line, const std::string& reflect_line) {
    const std::string file = unit_name(it) + "/replies.json";
    if (dir.exists(file)) {
        auto v = dir.read_json(file).at("replies").get<std::vector<std::string>>();
        if (static_cast<int>(v.size()) >= samples) return v;
    }
    std::vector<std::string> v;
    if (it == 0 || best_reply.empty()) {
        log(draft_line);
        v = reflector.draft(ctx, samples);
    } else {
        log(reflect_line);
        v = reflector.reflect(ctx, reflection_context{best_reply, best_feedback, false}, samples);
    }
    if (static_cast<int>(v.size()) < samples)
        throw vlm_error("elemental.vlm.too_few_replies",
                        "asked for " + std::to_string(samples) + " replies, got " + std::to_string(v.size()));
    v.resize(static_cast<std::size_t>(samples));
    dir.write_json(file, {{"replies", v}});
    return v;
}

/// The diagnostic for a reply that carries a faulty choice (vlm/message.hpp, `reply_string`):
/// what happened, in words for the re-prompt.
inline std::string faulty_reply_diagnostic(const vlm::faulty_reply& f) {
    namespace cf = vlm::choice_faults;
    std::string what;
    if (f.tag == cf::length)
        what = "the reply was cut off at the token limit before its code was complete. Give a shorter reply: the whole "
               "function in one code block, with little prose around it";
    else if (f.tag == cf::content_filter)
        what = "the reply was stopped by the server's content filter before it was complete. Give the function again, "
               "plain C++ over the observation only";
    else if (f.tag == cf::refusal)
        what = "the reply was a refusal, without code. The task is only to write a C++ function over the observation";
    else
        what = "the reply held no code (it was empty). Give the whole function in one code block";
    return what + " (" + f.text + ")";
}

/// What `build_with_repairs` gives: the built object (or nothing when every attempt failed),
/// the reply and source of the last attempt, and every attempt's record.
template <class T>
struct repaired_build {
    std::optional<T> built;
    std::string final_reply, source;
    std::vector<attempt_record> attempts;
};

/// Builds `reply` with `build`, re-prompting the reflector with the diagnostic (formatted by
/// its own prompts) up to `max_repairs` times; every attempt's reply, source and diagnostic is
/// written under `cdir` and a recorded next attempt is read back instead of asked for again.
/// A reply that carries a faulty choice (empty, filtered, cut off, refused: vlm/message.hpp) is
/// a failed attempt like a compile error: it is not built, and the re-prompt says what happened.
template <class T, class Reflector, class Build>
repaired_build<T> build_with_repairs(const run_dir& dir, Reflector& reflector, const draft_context& ctx, Build& build,
                                     int max_repairs, const std::string& cdir, std::string reply, const log_fn& log) {
    repaired_build<T> out;
    for (int a = 0; a <= max_repairs; ++a) {
        const std::string adir = cdir + "/attempt_" + std::to_string(a);
        dir.write(adir + "/reply.txt", reply);
        const std::optional<vlm::faulty_reply> fault = vlm::parse_faulty_reply(reply);
        auto b = [&]() -> decltype(build(reply)) {
            if (!fault) return build(reply);
            decltype(build(reply)) failed{};
            failed.tag = fault->tag;
            failed.diagnostic = faulty_reply_diagnostic(*fault);
            return failed;
        }();
        dir.write(adir + "/source.cpp", b.source);
        if (b.features) {
            out.attempts.push_back({a, true, {}, {}});
            out.final_reply = reply;
            out.source = b.source;
            out.built = std::move(b.features);
            return out;
        }
        dir.write(adir + "/diagnostic.txt", "[" + b.tag + "] " + b.diagnostic + "\n");
        out.attempts.push_back({a, false, b.tag, b.diagnostic});
        log("  attempt " + std::to_string(a) + ": [" + b.tag + "] " + b.diagnostic.substr(0, 200));
        if (a == max_repairs) break;
        const std::string next = cdir + "/attempt_" + std::to_string(a + 1) + "/reply.txt";
        if (dir.exists(next)) {
            reply = dir.read(next);
            continue;
        }
        // The model's own words go back as its turn (a faulty choice: without our marker line).
        const std::string said = fault ? (fault->model_text.empty() ? std::string("(no reply)") : fault->model_text) : reply;
        auto fixed = reflector.reflect(ctx, reflection_context{said, repair_text(reflector.prompts(), b.diagnostic), true}, 1);
        if (fixed.empty()) break;
        reply = fixed[0];
    }
    out.final_reply = reply;
    return out;
}

/// The iterations and the best candidate over all of them (none when no candidate was usable).
struct protocol_result {
    std::vector<iteration_result> iterations;
    std::optional<candidate_result> best;

    /// {"iterations": [...], "best": {...} or null}, as the run's summary holds them.
    [[nodiscard]] json to_json() const {
        json its = json::array();
        for (const auto& it : iterations) its.push_back(it.to_json());
        return {{"iterations", its}, {"best", best ? best->to_json() : json(nullptr)}};
    }
};

/// The units of a run this process computes. By default all of them; a job of a scaled-out run
/// (experiment/jobs.hpp, `--candidate-jobs`) computes one unit: the replies of iteration `it`
/// (drafting, or reflecting on iteration it - 1, whose candidates must be recorded), or candidate
/// (it, s) (whose iteration's replies must be recorded). Everything before the unit is read back
/// from the run directory as on resume, a sibling candidate of the same iteration is left to its
/// own job, and `unit_scope_reached` is thrown once the unit is recorded, before anything after
/// it. Set once per process, before the run, by the job runner (`unit_scope::current()`).
struct unit_scope {
    enum class kind { all, replies, candidate };
    kind what = kind::all;
    int iteration = -1, sample = -1;

    [[nodiscard]] bool active() const { return what != kind::all; }
    [[nodiscard]] bool is_replies(int it) const { return what == kind::replies && iteration == it; }
    [[nodiscard]] bool is_candidate(int it, int s) const { return what == kind::candidate && iteration == it && sample == s; }
    /// This process's scope (all units unless a job runner narrowed it).
    static unit_scope& current() {
        static unit_scope scope;
        return scope;
    }
};

/// Thrown by `run_iterations` when the process's unit (unit_scope) is recorded: the job's work is
/// done. Not an `elemental::error`: it is not a failure.
struct unit_scope_reached : std::exception {
    [[nodiscard]] const char* what() const noexcept override { return "the job's unit is recorded"; }
};

/// Called once per iteration, after its replies and before its candidates, with the replies: a
/// loop may compute the candidates ahead, side by side, and hand the results to `candidate`
/// (elemental_loop's `candidate_threads`). Not called in a job's unit scope.
using prepare_fn = std::function<void(int it, const std::vector<std::string>& replies)>;

/// Runs the protocol: `replies(it, best_reply, best_feedback, note)` gives the iteration's
/// replies (`note`: a person's note on the reflection, "" when none; loop/human_note.hpp),
/// `candidate(it, s, reply)` one candidate's result, `better(a, b)` the selection; each
/// iteration's summary is written to iter_<it>/summary.json. `notes` is asked before each
/// reflection that is not recorded yet. A `replies` that takes three arguments runs without
/// notes. Honours `unit_scope::current()`.
template <class Replies, class Candidate, class Better>
protocol_result run_iterations(const run_dir& dir, int iterations, int samples, Replies&& replies, Candidate&& candidate,
                               Better&& better, const note_provider& notes = {}, const prepare_fn& prepare = {}) {
    constexpr bool takes_note =
        std::is_invocable_v<Replies&, int, const std::string&, const std::string&, const std::string&>;
    protocol_result out;
    std::string best_reply, best_feedback, best_dir;
    const unit_scope scope = unit_scope::current();
    for (int it = 0; it < iterations; ++it) {
        if (scope.active() && !scope.is_replies(it) && !dir.exists(unit_name(it) + "/replies.json"))
            throw error("elemental.jobs.not_ready", dir.path(unit_name(it)).string() +
                                                        ": the replies of this iteration are not recorded (its replies job has not finished)");
        const std::string note =
            it > 0 && !best_reply.empty() ? note_for_iteration(dir, it, best_dir, best_feedback, notes) : std::string();
        const std::vector<std::string> rs = [&] {
            if constexpr (takes_note) {
                return replies(it, best_reply, best_feedback, note);
            } else {
                if (!note.empty())
                    throw config_error("elemental.feedback.unsupported", "this loop's replies take no note from a person (" +
                                                                             note_file(it) + ")");
                return replies(it, best_reply, best_feedback);
            }
        }();
        if (scope.is_replies(it)) throw unit_scope_reached{};
        if (prepare && !scope.active()) prepare(it, rs);
        iteration_result ir;
        ir.iteration = it;
        ir.note = note;
        int usable = 0, usable_first = 0;
        for (int s = 0; s < samples; ++s) {
            if (scope.active() && !scope.is_candidate(it, s) && !dir.exists(unit_name(it, s) + "/result.json")) {
                if (scope.what == unit_scope::kind::candidate && scope.iteration == it) continue;  // a sibling's own job
                throw error("elemental.jobs.not_ready",
                            dir.path(unit_name(it, s)).string() + ": this candidate is not recorded (its job has not finished)");
            }
            candidate_result res = candidate(it, s, rs[static_cast<std::size_t>(s)]);
            if (scope.is_candidate(it, s)) throw unit_scope_reached{};
            if (res.usable) {
                ++usable;
                if (ir.best_sample < 0 || better(res, ir.candidates[static_cast<std::size_t>(ir.best_sample)])) ir.best_sample = s;
            }
            if (res.usable_first_try) ++usable_first;
            ir.candidates.push_back(std::move(res));
        }
        ir.code_execution_rate = static_cast<double>(usable) / samples;
        ir.code_execution_rate_first_try = static_cast<double>(usable_first) / samples;
        if (ir.best_sample >= 0) {
            const candidate_result& b = ir.candidates[static_cast<std::size_t>(ir.best_sample)];
            best_reply = dir.read(b.dir + "/reply.txt");
            best_feedback = dir.read(b.dir + "/feedback.txt");
            best_dir = b.dir;
            if (!out.best || better(b, *out.best)) out.best = b;
        }
        dir.write_json(unit_name(it) + "/summary.json", ir.to_json());
        out.iterations.push_back(std::move(ir));
    }
    return out;
}

} // namespace elemental
