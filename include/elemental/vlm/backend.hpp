#pragma once
/// \file
/// The VLM boundary (DESIGN.md, "The VLM"): one small interface, chosen at run time with
/// `--vlm openai|replay:DIR|offline`. This is one of the two places elemental uses runtime
/// polymorphism; everything else is a compile-time policy.
#include <elemental/vlm/message.hpp>

#include <nlohmann/json.hpp>

#include <string>

namespace elemental::vlm {

/// A source of n sampled replies to a conversation.
///
/// `complete` returns exactly `n` choices or throws `elemental::vlm_error` with a tag
/// `[elemental.vlm.*]`; it never returns a partial set silently. A choice that holds no usable
/// reply (empty, filtered, cut off ...) is returned with its `fault` set rather than failing
/// the call: it fails its own sample only. A backend throws only for what fails the whole call
/// on every attempt, or what no retry can mend (a rejected key, an exhausted quota).
class backend {
public:
    virtual ~backend() = default;

    /// n sampled replies to `c` (n >= 1).
    virtual reply_set complete(const conversation& c, int n) = 0;

    /// What answers, for logs and run summaries: "openai:gpt-4o@http://127.0.0.1:8000/v1",
    /// "replay:DIR", "offline". Never contains a key.
    virtual std::string name() const = 0;

    /// False for deterministic engineers that are not language models (the offline backend),
    /// so reports can say so.
    virtual bool is_language_model() const { return true; }

    /// The settings that change what the backend answers (model, temperature, max_tokens,
    /// seed ...), as JSON. They enter the request hash of the cache (cache.hpp), so a recorded
    /// exchange is only served to the same request under the same settings. Addresses, keys and
    /// timeouts do not belong here.
    virtual nlohmann::json request_params() const { return nlohmann::json::object({{"backend", name()}}); }
};

} // namespace elemental::vlm
