#pragma once
/// \file
/// Reflectors (the fourth policy of the loop). `vlm_reflector` builds the paper's conversations
/// over any `vlm::backend`: draft = system + initial user (+ the demonstration image); reflect =
/// system + initial user + the best reply + its feedback (or the repair request after a failed
/// check). `no_reflection` is the ablation: feedback is ignored and the model drafts afresh;
/// repairs still get their diagnostic, since the ablation removes self-reflection, not retries.
#include <elemental/concepts.hpp>
#include <elemental/loop/prompts.hpp>
#include <elemental/vlm/backend.hpp>

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace elemental {

/// Called with every exchange: the conversation sent and the replies that came back.
using exchange_sink = std::function<void(const vlm::conversation&, const vlm::reply_set&)>;

class vlm_reflector {
public:
    vlm_reflector(std::shared_ptr<vlm::backend> backend, prompt_set prompts, demo_input input = demo_input::visual)
        : backend_(std::move(backend)), prompts_(std::move(prompts)), input_(input) {}

    void on_exchange(exchange_sink sink) { sink_ = std::move(sink); }
    [[nodiscard]] vlm::backend& backend() { return *backend_; }
    [[nodiscard]] const prompt_set& prompts() const { return prompts_; }
    [[nodiscard]] demo_input input() const { return input_; }

    std::vector<std::string> draft(const draft_context& c, int n) { return ask(opening(c), n); }

    std::vector<std::string> reflect(const draft_context& c, const reflection_context& f, int n) {
        vlm::conversation conv = opening(c);
        conv.push_back(vlm::text_message("assistant", f.best_reply));
        conv.push_back(vlm::text_message("user", f.feedback_text));
        return ask(conv, n);
    }

    /// System + initial user message (with the image unless the input is none or text).
    [[nodiscard]] vlm::conversation opening(const draft_context& c) const {
        vlm::conversation conv;
        conv.push_back(vlm::text_message("system", fill_template(prompts_.system, {}, "system.txt")));
        vlm::message user{"user", {vlm::text_part(initial_user_text(prompts_, *c.spec, c.observation_source, input_, c.text_demo, c.show_layout))}};
        const bool image = (input_ == demo_input::visual || input_ == demo_input::random_visual) && !c.demo_image_png.empty();
        if (image) user.content.push_back(vlm::image_part(c.demo_image_png));
        conv.push_back(std::move(user));
        return conv;
    }

private:
    std::vector<std::string> ask(const vlm::conversation& conv, int n) {
        const vlm::reply_set r = backend_->complete(conv, n);
        if (sink_) sink_(conv, r);
        // A faulty choice (empty, filtered, cut off ...) travels as its marked text, so that it
        // fails its own sample (build_with_repairs re-prompts it), not the others.
        std::vector<std::string> out;
        for (const auto& ch : r.choices) out.push_back(vlm::reply_string(ch));
        return out;
    }

    std::shared_ptr<vlm::backend> backend_;
    prompt_set prompts_;
    demo_input input_;
    exchange_sink sink_;
};

/// The no-self-reflection ablation over any Reflector.
template <class R>
class no_reflection {
public:
    explicit no_reflection(R inner) : inner_(std::move(inner)) {}
    std::vector<std::string> draft(const draft_context& c, int n) { return inner_.draft(c, n); }
    std::vector<std::string> reflect(const draft_context& c, const reflection_context& f, int n) {
        if (f.repair) return inner_.reflect(c, f, n);
        return inner_.draft(c, n);
    }
    [[nodiscard]] R& inner() { return inner_; }
    [[nodiscard]] const prompt_set& prompts() const { return inner_.prompts(); }

private:
    R inner_;
};

static_assert(Reflector<vlm_reflector>);
static_assert(Reflector<no_reflection<vlm_reflector>>);

} // namespace elemental
