#pragma once
/// \file
/// The probe: before the host calls a freshly compiled module, a forked child under the
/// sandbox's limits (sandbox.hpp) loads it, runs it on a batch of real observations of the task
/// (demonstration states, or states of random rollouts), runs it a second time to check that it
/// keeps no state, and sends the names and values back through a pipe. The parent turns every
/// way this can go wrong into one diagnostic with a stable tag and a short text for the
/// re-prompt:
///
/// | tag                                | what happened                                           |
/// |------------------------------------|---------------------------------------------------------|
/// | elemental.probe.load               | dlopen failed, no descriptor, wrong ABI or obs size     |
/// | elemental.probe.crash              | a signal (name given; the observation it was on)        |
/// | elemental.probe.out_of_bounds      | a read past either end of obs_buf (the index, NUM_OBS)  |
/// | elemental.probe.syscall            | a forbidden system call (SIGSYS) or a file write        |
/// | elemental.probe.hang               | wall-clock timeout or CPU limit                          |
/// | elemental.probe.exception          | the code threw (what() given)                            |
/// | elemental.probe.no_features        | the function returned before defining anything           |
/// | elemental.probe.too_many_features  | more than max_features                                   |
/// | elemental.probe.empty_name         | f("") used                                               |
/// | elemental.probe.long_name          | a name longer than max_feature_name_length              |
/// | elemental.probe.bad_name           | control characters, quotes or backslashes in a name     |
/// | elemental.probe.duplicate_name     | the same name twice                                      |
/// | elemental.probe.names_changed      | names or their number differ between observations       |
/// | elemental.probe.non_finite         | NaN/inf (which feature, which observation, its values)  |
/// | elemental.probe.nondeterministic   | two calls on the same observation disagree (state)      |
///
/// Reads outside the observation: in the per-observation pass each observation is copied twice,
/// once against an inaccessible guard region after it and once against one before it
/// (fault.hpp), so `obs_buf[k]` with k >= NUM_OBS or k < 0 faults, and the faulting address
/// gives k back. Without this, a read past the end would silently see the next observation's
/// numbers in every batch the loop evaluates.
#include <elemental/feature_api.hpp>
#include <elemental/features/contract.hpp>
#include <elemental/features/diagnostic.hpp>
#include <elemental/features/fault.hpp>
#include <elemental/features/sandbox.hpp>
#include <elemental/features/text.hpp>

#include <Eigen/Core>

#include <dlfcn.h>
#include <sys/mman.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <iterator>
#include <new>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace elemental {

/// What the probe learnt about a module.
struct probe_report {
    diagnostic diag;                ///< empty when the module is usable
    std::vector<std::string> names; ///< output names, in row order
    Eigen::MatrixXf values;         ///< num_outputs x N, the module's outputs on the probe batch
    std::vector<std::string> warnings; ///< usable but suspicious: constant features, huge values
    std::string sandbox_note;       ///< empty when seccomp was on, else why not
    double seconds = 0;
    [[nodiscard]] bool ok() const noexcept { return diag.ok(); }
};

namespace detail {

inline constexpr std::uint32_t probe_magic = 0x504d4c45u; // "ELMP"

/// What the child sends ahead of names, message, note and values.
struct probe_wire {
    std::uint32_t magic = probe_magic;
    std::int32_t stage = 0; ///< 0 ok, 1 dlopen, 2 no entry, 3 descriptor, 4 discover, 5 compute, 6 nondeterministic
    std::int32_t status = 0;
    std::int32_t count = 0;
    std::int64_t where = -1;
    std::int32_t slot = -1;
    std::int32_t sealed = 0;
    std::uint32_t names_len = 0, message_len = 0, note_len = 0;
    std::int32_t num_outputs = 0;
    std::int64_t n_obs = 0;
};

/// Where the child is, so the parent can place a crash.
enum class probe_stage : int {
    loading = 0,
    discover = 1,   ///< the first call (observation 0, against the upper guard): names recorded
    after_end = 2,  ///< per observation, copied against the upper guard
    before_start = 3, ///< per observation, copied against the lower guard
    batch = 4,      ///< the whole batch again (the state check)
};

/// Progress shared with the child (MAP_SHARED), so a crash can be placed on an observation.
struct probe_progress {
    std::atomic<std::int64_t> index{-1};
    std::atomic<int> stage{0};
    fault_record fault;
    /// The outputs of the very first call, pre-filled with `unwritten`: after a crash in it,
    /// the leading written slots are the outputs defined before the crash (`f("a") = e;`
    /// evaluates e before it calls f, so a crash in e leaves slot "a" unwritten).
    std::uint32_t first_call[max_features + 1] = {};
    static constexpr std::uint32_t unwritten = 0x7fc0dea1u; // a quiet NaN with a payload
    [[nodiscard]] int defined_before_crash(int first) const noexcept {
        int k = first;
        while (k < max_features + 1 && first_call[k] != unwritten) ++k;
        return k - first;
    }
};

inline std::string fmt_float(float x) {
    std::ostringstream s;
    s.precision(4);
    s << x;
    return s.str();
}

inline std::string describe_obs(const Eigen::MatrixXf& obs, Eigen::Index i) {
    std::string s = "obs_buf = [";
    const Eigen::Index m = std::min<Eigen::Index>(obs.rows(), 16);
    for (Eigen::Index k = 0; k < m; ++k) s += (k ? ", " : "") + fmt_float(obs(k, i));
    if (obs.rows() > m) s += ", ...";
    return s + "]";
}

inline std::string signal_hint(int sig, int obs_dim) {
    switch (sig) {
    case SIGSEGV:
    case SIGBUS:
        return " (invalid memory access: obs_buf has " + std::to_string(obs_dim) + " floats, obs_buf[0] .. obs_buf[" +
               std::to_string(obs_dim - 1) + "]; also check array indices and recursion depth)";
    case SIGFPE: return " (arithmetic trap: an integer division by zero or an integer overflow in a division)";
    case SIGILL:
    case SIGTRAP:
        return " (a trap the compiler put where the code has undefined behaviour: a read or write through a null pointer, "
               "an index out of range, or a helper that ends without returning a value)";
    case SIGABRT: return " (aborted: an assertion, or an exception that escaped a noexcept function)";
    case SIGSYS: return " (a system call that is not allowed: I/O, files, time, threads or processes)";
    case SIGXFSZ: return " (a file write: no I/O is allowed)";
    default: return "";
    }
}

} // namespace detail

/// Probes the module at `so` for contract `c` on `obs` (obs_dim x N; the reward contract also
/// reads `actions`, act_dim x N). Never throws for faults of the module.
inline probe_report probe_module(const std::filesystem::path& so, const contract& c, const Eigen::MatrixXf& obs,
                                 const sandbox_limits& limits = {}, const Eigen::MatrixXf* actions = nullptr) {
    probe_report rep;
    const auto n = static_cast<std::int64_t>(obs.cols());
    const int obs_dim = static_cast<int>(obs.rows());
    const int act_dim = actions != nullptr ? static_cast<int>(actions->rows()) : 0;
    const std::string noun(c.output_noun);
    if (n < 1 || obs_dim < 1)
        throw probe_error("elemental.probe.no_states", "the probe needs at least one observation (got " +
                                                           std::to_string(obs.rows()) + "x" + std::to_string(obs.cols()) + ")");
    if (c.takes_action && (actions == nullptr || actions->cols() != obs.cols()))
        throw probe_error("elemental.probe.no_states", "the reward contract's probe needs one action per observation");
    void* shared = ::mmap(nullptr, sizeof(detail::probe_progress), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    if (shared == MAP_FAILED) throw io_error("elemental.io.mmap", "cannot map the probe's progress page");
    auto* progress = new (shared) detail::probe_progress;
    std::fill(std::begin(progress->first_call), std::end(progress->first_call), detail::probe_progress::unwritten);
    struct unmap {
        void* p;
        ~unmap() { ::munmap(p, sizeof(detail::probe_progress)); }
    } unmapper{shared};

    const std::string path = so.string();
    const int expect_contract = static_cast<int>(c.kind);
    // Mapped before the fork, so parent and child agree on its addresses.
    const detail::guarded_window window(obs_dim);
    float* const after = window.at_end();
    float* const before = window.at_start();
    auto body = [&](sandbox_child& child) -> int {
        detail::probe_wire w;
        std::string names, message, note;
        std::vector<float> out;
        auto send = [&] {
            w.names_len = static_cast<std::uint32_t>(names.size());
            w.message_len = static_cast<std::uint32_t>(message.size());
            w.note_len = static_cast<std::uint32_t>(note.size());
            w.sealed = child.sealed && child.seal_note.empty() ? 1 : 0;
            bool ok = child.write(&w, sizeof w) && child.write(names.data(), names.size()) &&
                      child.write(message.data(), message.size()) && child.write(note.data(), note.size()) &&
                      child.write(out.data(), out.size() * sizeof(float));
            return ok ? 0 : 3;
        };
        void* h = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
        if (h == nullptr) {
            w.stage = 1;
            const char* e = ::dlerror();
            message = e != nullptr ? e : "dlopen failed";
            return send();
        }
        auto entry = reinterpret_cast<elemental_module_entry_fn>(::dlsym(h, ELEMENTAL_MODULE_ENTRY));
        if (entry == nullptr) {
            w.stage = 2;
            return send();
        }
        const elemental_module_desc* d = entry();
        if (d == nullptr || d->abi_version != ELEMENTAL_MODULE_ABI_VERSION || d->struct_size < sizeof(elemental_module_desc) ||
            d->contract != expect_contract || d->obs_dim != obs_dim || d->discover == nullptr || d->compute == nullptr) {
            w.stage = 3;
            message = d == nullptr ? "null descriptor"
                                   : "ABI " + std::to_string(d->abi_version) + ", contract " + std::to_string(d->contract) +
                                         ", obs_dim " + std::to_string(d->obs_dim);
            return send();
        }
        // Everything that needs the file system is done: seal the sandbox.
        detail::catch_faults(&progress->fault);
        child.seal();
        note = child.seal_note;
        std::vector<char> nb(std::size_t{1} << 16);
        char msg[512] = {};
        const float* act = actions != nullptr ? actions->data() : nullptr;
        auto place = [&](float* at, std::int64_t i, detail::probe_stage st) {
            std::memcpy(at, obs.data() + i * obs_dim, static_cast<std::size_t>(obs_dim) * sizeof(float));
            progress->index.store(i);
            progress->stage.store(static_cast<int>(st));
            return at;
        };
        // The first call writes into the shared slots under blank names (the names are checked
        // only after the function returns), so a crash in it tells how far it got.
        {
            const std::string blanks(static_cast<std::size_t>(d->max_outputs), '\0');
            std::int64_t ignored_where = -1;
            std::int32_t ignored_slot = -1;
            (void)d->compute(place(after, 0, detail::probe_stage::discover), act, 1, blanks.data(),
                             std::min<std::int32_t>(d->max_outputs, max_features + 1), reinterpret_cast<float*>(progress->first_call),
                             &ignored_where, &ignored_slot, msg, sizeof msg);
        }
        w.status = d->discover(place(after, 0, detail::probe_stage::discover), act, nb.data(), static_cast<std::int32_t>(nb.size()),
                               &w.count, msg, sizeof msg);
        if (w.status != ELEMENTAL_STATUS_OK || w.count <= (c.kind == contract_kind::reward ? 1 : 0)) {
            w.stage = 4;
            message = msg;
            if (w.status == ELEMENTAL_STATUS_OK) {
                std::size_t len = 0;
                for (int k = 0; k < w.count; ++k) len += std::strlen(nb.data() + len) + 1;
                names.assign(nb.data(), len);
            }
            return send();
        }
        std::size_t len = 0;
        for (int k = 0; k < w.count; ++k) len += std::strlen(nb.data() + len) + 1;
        names.assign(nb.data(), len);
        w.num_outputs = w.count;
        w.n_obs = n;
        out.assign(static_cast<std::size_t>(w.count) * static_cast<std::size_t>(n), 0.0f);
        // Pass 1 one observation at a time, so a crash names its observation; each observation
        // twice, against the guard after it and against the one before it.
        std::vector<float> twice(static_cast<std::size_t>(w.count));
        for (std::int64_t i = 0; i < n; ++i) {
            const float* a = act != nullptr ? act + i * act_dim : nullptr;
            float* o = out.data() + i * w.count;
            w.status = d->compute(place(after, i, detail::probe_stage::after_end), a, 1, names.data(), w.count, o, &w.where,
                                  &w.slot, msg, sizeof msg);
            if (w.status == ELEMENTAL_STATUS_OK)
                w.status = d->compute(place(before, i, detail::probe_stage::before_start), a, 1, names.data(), w.count,
                                      twice.data(), &w.where, &w.slot, msg, sizeof msg);
            if (w.status != ELEMENTAL_STATUS_OK) {
                w.stage = 5;
                w.where = i;
                message = msg;
                out.clear();
                return send();
            }
            for (int k = 0; k < w.count; ++k)
                if (std::memcmp(&o[k], &twice[static_cast<std::size_t>(k)], sizeof(float)) != 0 &&
                    !(std::isnan(o[k]) && std::isnan(twice[static_cast<std::size_t>(k)]))) {
                    w.stage = 6;
                    w.where = i;
                    w.slot = k;
                    message = detail::fmt_float(o[k]) + " then " + detail::fmt_float(twice[static_cast<std::size_t>(k)]);
                    return send();
                }
        }
        progress->index.store(-2); // the batch pass: crashes here are not per observation
        progress->stage.store(static_cast<int>(detail::probe_stage::batch));
        std::vector<float> again(out.size());
        w.status = d->compute(obs.data(), act, n, names.data(), w.count, again.data(), &w.where, &w.slot, msg, sizeof msg);
        if (w.status != ELEMENTAL_STATUS_OK) {
            w.stage = 5;
            message = msg;
            out.clear();
            return send();
        }
        for (std::size_t k = 0; k < out.size(); ++k)
            if (std::memcmp(&out[k], &again[k], sizeof(float)) != 0 && !(std::isnan(out[k]) && std::isnan(again[k]))) {
                w.stage = 6;
                w.where = static_cast<std::int64_t>(k / static_cast<std::size_t>(w.count));
                w.slot = static_cast<std::int32_t>(k % static_cast<std::size_t>(w.count));
                message = detail::fmt_float(out[k]) + " then " + detail::fmt_float(again[k]);
                break;
            }
        return send();
    };

    const sandbox_result sr = run_sandboxed(body, limits);
    rep.seconds = sr.seconds;
    const std::int64_t at = progress->index.load();
    auto on_obs = [&](std::int64_t i) {
        return (i >= 0 && i < n) ? " on observation " + std::to_string(i) + " (" + detail::describe_obs(obs, i) + ")"
                                 : std::string();
    };
    auto fail = [&](const char* tag, std::string text) {
        rep.diag = make_diagnostic(tag, std::move(text));
        return rep;
    };
    if (sr.timed_out)
        return fail("elemental.probe.hang", "the function did not finish within " + detail::fmt_float(static_cast<float>(limits.wall_seconds)) +
                                                " s of wall-clock time" + on_obs(at) + "; look for a loop that never ends.");
    if (sr.signal == SIGXCPU || (sr.signal == SIGKILL && !sr.timed_out))
        return fail("elemental.probe.hang", "the function used more than " + detail::fmt_float(static_cast<float>(limits.cpu_seconds)) +
                                                " s of CPU" + on_obs(at) + "; look for a loop that never ends.");
    if (sr.signal == SIGSYS)
        return fail("elemental.probe.syscall", "the function made a system call that is not allowed (I/O, files, time, "
                                               "threads or processes)" + on_obs(at) +
                                                   "; a " + noun + " function only computes from its arguments.");
    if (sr.signal == SIGXFSZ)
        return fail("elemental.probe.syscall", "the function tried to write a file" + on_obs(at) + "; no I/O is allowed.");
    const auto stage = static_cast<detail::probe_stage>(progress->stage.load());
    if ((sr.signal == SIGSEGV || sr.signal == SIGBUS) && progress->fault.signal.load(std::memory_order_acquire) == sr.signal &&
        (stage == detail::probe_stage::discover || stage == detail::probe_stage::after_end ||
         stage == detail::probe_stage::before_start)) {
        const float* start = stage == detail::probe_stage::before_start ? before : after;
        if (const auto k = window.index_of(progress->fault.address.load(), start); k.has_value()) {
            const std::string last = std::to_string(obs_dim - 1);
            return fail("elemental.probe.out_of_bounds",
                        "the function read obs_buf[" + std::to_string(*k) + "]" + on_obs(at) + ", " +
                            (*k < 0 ? "before the start" : "past the end") + " of the observation: obs_buf has NUM_OBS = " +
                            std::to_string(obs_dim) + " floats, obs_buf[0] .. obs_buf[" + last +
                            "]. Out of range it reads another observation's numbers; keep every index (also one computed "
                            "from a value of the observation) within 0 .. " +
                            last + ".");
        }
    }
    if (sr.signal != 0) {
        // A crash on the very first call: nothing was returned yet, and the usual cause is code
        // the compiler replaced by a trap because it has undefined behaviour.
        const bool first_call = stage == detail::probe_stage::discover;
        const int defined = first_call ? progress->defined_before_crash(c.kind == contract_kind::reward ? 1 : 0) : -1;
        const bool null_read = progress->fault.null_page(sr.signal);
        std::string text = defined == 0   ? "the function stopped before defining any " + noun + ": it crashed with "
                           : defined > 0 ? "on its first call the function defined " + std::to_string(defined) + " " + noun +
                                               (defined == 1 ? "" : "s") + ", then crashed with "
                                         : "the function crashed with ";
        text += signal_name(sr.signal);
        text += null_read ? " (a read or write through a null pointer)" : detail::signal_hint(sr.signal, obs_dim);
        text += on_obs(at);
        if (defined == 0) text += std::string(". ") + undefined_behaviour_cause;
        return fail("elemental.probe.crash", text + ".");
    }

    detail::probe_wire w;
    if (sr.data.size() < sizeof w)
        return fail("elemental.probe.crash", "the probe ended (exit status " + std::to_string(sr.exit_code) +
                                                 ") without a result" + on_obs(at) + ".");
    std::memcpy(&w, sr.data.data(), sizeof w);
    const std::size_t body_len = std::size_t{w.names_len} + w.message_len + w.note_len;
    const std::size_t values_len = w.stage == 0 || w.stage == 6
                                       ? static_cast<std::size_t>(w.num_outputs) * static_cast<std::size_t>(w.n_obs) * sizeof(float)
                                       : 0;
    if (w.magic != detail::probe_magic || sr.data.size() != sizeof w + body_len + values_len)
        return fail("elemental.probe.crash", "the probe sent a malformed result (exit status " + std::to_string(sr.exit_code) + ").");
    const char* p = sr.data.data() + sizeof w;
    const std::string names_blob(p, w.names_len);
    const std::string message(p + w.names_len, w.message_len);
    rep.sandbox_note = std::string(p + w.names_len + w.message_len, w.note_len);
    for (std::size_t b = 0; b < names_blob.size();) {
        std::size_t e = names_blob.find('\0', b);
        if (e == std::string::npos) e = names_blob.size();
        rep.names.emplace_back(names_blob.substr(b, e - b));
        b = e + 1;
    }
    auto name_at = [&](int k) {
        return k >= 0 && k < static_cast<int>(rep.names.size()) ? "\"" + rep.names[static_cast<std::size_t>(k)] + "\""
                                                                : "#" + std::to_string(k + 1);
    };
    const int first_named = c.kind == contract_kind::reward ? 1 : 0;
    switch (w.stage) {
    case 1: return fail("elemental.probe.load", "the module could not be loaded: " + detail::strip_paths(message));
    case 2: return fail("elemental.probe.load", "the module exports no " ELEMENTAL_MODULE_ENTRY " descriptor");
    case 3: return fail("elemental.probe.load", "the module's descriptor does not match (" + message + ")");
    default: break;
    }
    if (w.stage == 4 || w.stage == 5) {
        const std::int64_t obs_i = w.stage == 4 ? 0 : w.where;
        switch (w.status) {
        case ELEMENTAL_STATUS_EXCEPTION:
            return fail("elemental.probe.exception", "the function threw an exception (" + message + ")" + on_obs(obs_i) + ".");
        case ELEMENTAL_STATUS_TOO_MANY:
            return fail("elemental.probe.too_many_features",
                        "the function defines " + std::to_string(w.count - (c.kind == contract_kind::reward ? 1 : 0)) + " " +
                            noun + "s; at most " + std::to_string(max_features) + " are allowed. Keep the most informative ones.");
        case ELEMENTAL_STATUS_DYNAMIC_NAMES:
            return fail("elemental.probe.bad_name", "several " + noun + "s were named through the same char buffer; write each "
                                                    "name as a string literal, f(\"name\") = value;");
        case ELEMENTAL_STATUS_NAME_BUFFER:
            return fail("elemental.probe.long_name", "a " + noun + " name is far too long; names are at most " +
                                                         std::to_string(max_feature_name_length) + " characters.");
        case ELEMENTAL_STATUS_NAMES_CHANGED: {
            std::string what;
            const int slot = w.slot;
            what = "on observation " + std::to_string(w.where) + ", ";
            what += slot >= static_cast<int>(rep.names.size())
                        ? "the function defined more than the " + std::to_string(rep.names.size()) + " " + noun +
                              "s of the first observation"
                        : noun + " #" + std::to_string(slot + 1 - first_named) + " was not " + name_at(slot) +
                              " as on the first observation (or the function stopped early)";
            return fail("elemental.probe.names_changed",
                        what + ". Every call must define the same " + noun +
                            "s with the same names in the same order: compute values conditionally, never the names (" +
                            detail::describe_obs(obs, std::max<std::int64_t>(0, w.where)) + ").");
        }
        case ELEMENTAL_STATUS_OK:
            if (w.stage == 4)
                return fail("elemental.probe.no_features",
                            "the function returned before defining any " + noun + " (it must call f(\"name\") = value; for each). "
                            "If its code does call f, it stopped before reaching those calls: undefined behaviour (a null-pointer "
                            "read, an index out of range, a helper that does not return a value, an endless loop) lets the "
                            "compiler remove the code after it.");
            [[fallthrough]];
        default:
            return fail("elemental.probe.crash", "the module returned status " + std::to_string(w.status) + " " + message);
        }
    }

    // Names: empty, too long, strange characters, duplicates (the discover pass's list).
    std::set<std::string> seen;
    for (int k = first_named; k < static_cast<int>(rep.names.size()); ++k) {
        const std::string& nm = rep.names[static_cast<std::size_t>(k)];
        if (nm.empty())
            return fail("elemental.probe.empty_name", noun + " #" + std::to_string(k + 1 - first_named) +
                                                          " has an empty name; give every " + noun + " a snake_case name.");
        if (nm.size() > static_cast<std::size_t>(max_feature_name_length))
            return fail("elemental.probe.long_name", noun + " name \"" + nm.substr(0, 80) + "...\" has " +
                                                         std::to_string(nm.size()) + " characters; at most " +
                                                         std::to_string(max_feature_name_length) + " are allowed.");
        for (char ch : nm)
            if (static_cast<unsigned char>(ch) < 0x20 || static_cast<unsigned char>(ch) > 0x7e || ch == '"' || ch == '\\')
                return fail("elemental.probe.bad_name", noun + " name \"" + detail::printable(nm) +
                                                            "\" has control characters, quotes or backslashes; use snake_case.");
        if (!seen.insert(nm).second)
            return fail("elemental.probe.duplicate_name",
                        noun + " \"" + nm + "\" is defined twice; each f(\"name\") call defines a new " + noun +
                            ", so every name must be unique (to combine terms, compute them in a local variable first).");
    }

    const int m = w.num_outputs;
    rep.values.resize(m, static_cast<Eigen::Index>(w.n_obs));
    std::memcpy(rep.values.data(), p + body_len, values_len);
    if (w.stage == 6)
        return fail("elemental.probe.nondeterministic",
                    noun + " " + name_at(w.slot) + " gave two different values (" + message + ") for the same observation " +
                        std::to_string(w.where) + "; the function must not keep state between calls (no static or global variables) "
                        "nor read outside obs_buf[0] .. obs_buf[" + std::to_string(obs_dim - 1) + "].");
    // Non-finite values: the first one, and how often per feature.
    for (Eigen::Index i = 0; i < rep.values.cols(); ++i)
        for (int k = 0; k < m; ++k)
            if (!std::isfinite(rep.values(k, i))) {
                const auto bad = (!rep.values.row(k).array().isFinite()).count();
                return fail("elemental.probe.non_finite",
                            noun + " " + name_at(k) + " is " + detail::fmt_float(rep.values(k, i)) + on_obs(i) + " (non-finite on " +
                                std::to_string(bad) + " of " + std::to_string(rep.values.cols()) +
                                " observations); guard divisions, sqrt, log, acos and asin against zero or out-of-range arguments.");
            }
    for (int k = first_named; k < m; ++k) {
        const float lo = rep.values.row(k).minCoeff(), hi = rep.values.row(k).maxCoeff();
        if (lo == hi && rep.values.cols() > 1)
            rep.warnings.push_back(noun + " " + name_at(k) + " is constant (" + detail::fmt_float(lo) + ") on all " +
                                   std::to_string(rep.values.cols()) + " probe observations");
        else if (std::max(std::abs(lo), std::abs(hi)) > 1e6f)
            rep.warnings.push_back(noun + " " + name_at(k) + " reaches " + detail::fmt_float(std::max(std::abs(lo), std::abs(hi))) +
                                   "; rescale it towards [-1, 1]");
    }
    return rep;
}

} // namespace elemental
