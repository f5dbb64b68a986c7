#pragma once
/// \file
/// What goes to a vision-language model and what comes back: a conversation of role-tagged
/// messages whose content is text and PNG images, and a set of n sampled completions with the
/// tokens they cost. Plain data, no I/O: every backend (openai, replay, offline) speaks it.
#include <optional>
#include <string>
#include <string_view>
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
    /// Empty for a usable choice; else the stable tag of what is wrong with it (see
    /// `choice_faults`). A faulty choice is a failed *sample*, not a failed call: the other
    /// choices of the same call are used, and the loop re-prompts this one within its repairs.
    std::string fault;
    std::string fault_text;     ///< what was wrong, in words that can go back to the model

    [[nodiscard]] bool usable() const noexcept { return fault.empty(); }
};

/// The tags of a faulty choice (`completion::fault`):
/// - `elemental.vlm.missing_choices`: the server sent no choices at all (`"choices": []`);
/// - `elemental.vlm.empty_content`: the choice's content is empty;
/// - `elemental.vlm.content_filter`: the server's content filter stopped it;
/// - `elemental.vlm.length`: it was cut off at the token limit (`finish_reason: length`), so its
///   code is incomplete;
/// - `elemental.vlm.refusal`: the model refused;
/// - `elemental.vlm.malformed_choice`: the choice has no message object.
namespace choice_faults {
inline constexpr const char* missing_choices = "elemental.vlm.missing_choices";
inline constexpr const char* empty_content = "elemental.vlm.empty_content";
inline constexpr const char* content_filter = "elemental.vlm.content_filter";
inline constexpr const char* length = "elemental.vlm.length";
inline constexpr const char* refusal = "elemental.vlm.refusal";
inline constexpr const char* malformed_choice = "elemental.vlm.malformed_choice";
} // namespace choice_faults

/// A faulty choice as text. Replies travel through the loops as strings (a Reflector returns
/// strings; they are recorded in `iter_<i>/replies.json` and `attempt_<a>/reply.txt`), so a
/// faulty choice is written as one marker line, `#elemental.choice_fault [TAG] TEXT`, followed by
/// whatever text the model did send. `parse_faulty_reply` reads it back.
inline constexpr std::string_view faulty_reply_marker = "#elemental.choice_fault ";

/// The string a loop gets for choice `c`: its text when usable, else the marker line + its text.
inline std::string reply_string(const completion& c) {
    if (c.usable()) return c.text;
    std::string line = c.fault_text;
    for (char& ch : line)
        if (ch == '\n' || ch == '\r') ch = ' ';
    return std::string(faulty_reply_marker) + "[" + c.fault + "] " + line + "\n" + c.text;
}

/// A reply string that carries a faulty choice: its tag, the text saying why, and the model's
/// own text (without the marker; may be empty).
struct faulty_reply {
    std::string tag, text, model_text;
};

/// The fault a reply string carries (see `reply_string`), or nothing for an ordinary reply.
inline std::optional<faulty_reply> parse_faulty_reply(std::string_view reply) {
    if (reply.substr(0, faulty_reply_marker.size()) != faulty_reply_marker) return std::nullopt;
    const auto eol = reply.find('\n');
    std::string_view line = reply.substr(faulty_reply_marker.size(), eol == std::string_view::npos ? std::string_view::npos
                                                                                                     : eol - faulty_reply_marker.size());
    faulty_reply f;
    if (line.size() > 2 && line.front() == '[') {
        if (const auto close = line.find("] "); close != std::string_view::npos) {
            f.tag = std::string(line.substr(1, close - 1));
            f.text = std::string(line.substr(close + 2));
        }
    }
    if (f.tag.empty()) {
        f.tag = "elemental.vlm.faulty_choice";
        f.text = std::string(line);
    }
    if (eol != std::string_view::npos) f.model_text = std::string(reply.substr(eol + 1));
    return f;
}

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
