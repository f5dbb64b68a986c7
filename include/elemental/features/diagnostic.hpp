#pragma once
/// \file
/// A structured diagnostic: what goes back to the model as the paper's "traceback" when its
/// code does not run. `tag` is stable (tests and scripts match it exactly, as the error
/// hierarchy's tags), `text` is short and says what to change.
#include <string>

namespace elemental {

struct diagnostic {
    std::string tag;  ///< e.g. "elemental.probe.crash"; empty when there is nothing to report
    std::string text; ///< one paragraph (compile errors: the trimmed compiler output) for the re-prompt

    [[nodiscard]] bool ok() const noexcept { return tag.empty(); }
    /// "[tag] text", the form used in logs, run directories and the re-prompt.
    [[nodiscard]] std::string str() const { return ok() ? std::string() : "[" + tag + "] " + text; }
};

inline diagnostic make_diagnostic(std::string tag, std::string text) { return {std::move(tag), std::move(text)}; }

/// The cause to suggest when a function stops early (a crash, a trap the compiler put in, an
/// abort): said in the probe's diagnostic (the re-prompt) and in the error of a module that
/// crashes after the probe (the candidate's result and its feedback), so the model reads the same
/// words wherever its function stopped.
inline constexpr const char* undefined_behaviour_cause =
    "Undefined behaviour (a null-pointer read, an index out of range, a helper that does not return a value) "
    "lets the compiler stop the function there";

} // namespace elemental
