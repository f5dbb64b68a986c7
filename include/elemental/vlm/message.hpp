#pragma once
/// \file
/// What goes to a vision-language model and what comes back: a conversation of role-tagged
/// messages whose content is text and PNG images, and a set of n sampled completions with the
/// tokens they cost. Plain data, no I/O: every backend (openai, replay, offline) speaks it.
#include <string>
#include <utility>
#include <vector>

namespace elemental::vlm {

/// One piece of a message: text, or a PNG image (raw PNG bytes, not base64).
struct content_part {
    enum class kind { text, image } type = kind::text;
    std::string text;             ///< the text when `type == kind::text`
    std::string png;              ///< the PNG bytes when `type == kind::image`
    std::string detail = "high";  ///< OpenAI's image detail: "low", "high" or "auto"
};

/// One turn: role is "system", "user" or "assistant".
struct message {
    std::string role;
    std::vector<content_part> content;
};

/// The whole exchange shown to the model, oldest turn first.
using conversation = std::vector<message>;

/// Tokens a call consumed and what they are estimated to cost.
struct usage {
    long prompt_tokens = 0;
    long completion_tokens = 0;
    double cost_usd = 0;  ///< estimated from the backend's price table; 0 for free or replayed calls
    bool priced = true;   ///< false when the model had no entry in the price table (cost unknown)

    usage& operator+=(const usage& o) {
        prompt_tokens += o.prompt_tokens;
        completion_tokens += o.completion_tokens;
        cost_usd += o.cost_usd;
        priced = priced && o.priced;
        return *this;
    }
};

/// One sampled reply.
struct completion {
    std::string text;
    std::string finish_reason;  ///< "stop", "length" (cut by max_tokens), ... as the server said
};

/// The n replies of one `backend::complete` call.
struct reply_set {
    std::vector<completion> choices;
    usage used;                ///< summed over every HTTP request the call needed
    std::string request_hash;  ///< SHA-256 of the canonical request (see cache.hpp); may be empty
};

/// A text part.
inline content_part text_part(std::string text) {
    content_part p;
    p.type = content_part::kind::text;
    p.text = std::move(text);
    return p;
}

/// An image part from PNG bytes.
inline content_part image_part(std::string png, std::string detail = "high") {
    content_part p;
    p.type = content_part::kind::image;
    p.png = std::move(png);
    p.detail = std::move(detail);
    return p;
}

/// A message holding a single text part.
inline message text_message(std::string role, std::string text) {
    return message{std::move(role), {text_part(std::move(text))}};
}

/// All text parts of a message joined (images skipped); handy for logs and offline backends.
inline std::string joined_text(const message& m) {
    std::string s;
    for (const auto& p : m.content)
        if (p.type == content_part::kind::text) s += p.text;
    return s;
}

} // namespace elemental::vlm
