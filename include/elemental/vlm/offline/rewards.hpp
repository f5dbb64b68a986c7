#pragma once
/// \file
/// The offline engineer's answer to the EUREKA baseline's contract: a *reward* function in C++
/// (`float compute_reward(const float* obs_buf, const float* action, elemental::RewardTerms&)`)
/// with named components, written deterministically, NOT by a language model. The offline
/// backend (vlm/offline.hpp) hands a conversation to this engineer when its system message shows
/// the reward contract, so `elemental run --method eureka` runs with no network.
///
/// What it knows: what EUREKA gets and nothing else: the task text and the observation code, for
/// which this engineer (which cannot read code) takes the task's declared layout as its stand-in
/// (field names, index ranges, units, failure limits). It never sees a demonstration: changing the
/// demonstrations changes no byte of its rewards (tests/baselines_test.cpp). Its reading of the
/// task text is one documented rule: a text that asks to move "forward" or "backward" (Ant) gets a
/// linear term along the field whose meaning names "x forward", with that sign; every other
/// quantity gets a bounded closeness to the middle of its failure limits (zero when it has none),
/// scaled by half the distance between the limits, or by 1 in the field's own unit. Tables label
/// such rows as not made by a language model.
///
/// - draft, sample k: one family of bounded components, as the feature engineer's families
///   (0: 1/(1+|z|) per index; 1: exp(-z^2/2) per index; 2: 1/(1+z^2) per index; the direction
///   the text asks for is a clipped linear term in every family), wide fields (joint vectors,
///   sensors) aggregated into one term. The reward's weights follow a *fixed rule*, not
///   learning: every component gets 1/K.
/// - reflect (EUREKA's reward reflection: component values along training, success): sample k
///   applies one of EUREKA's tips mechanically: (0) tip 2a, change the temperature of components
///   whose values stayed nearly constant (narrow a saturated closeness, widen an unreached one,
///   steepen a linear term); (1) tip 3, rescale the weights so every component contributes a
///   similar magnitude (w_k proportional to 1 / mean_k, then normalised to sum 1); (2) tip 2c,
///   drop the nearly constant components. Tip 1 applies to all: when success was zero
///   throughout, the whole reward is rewritten as the next draft family.
/// Every source carries its spec in `// offline-reward-spec:` lines, from which a reflection
/// rebuilds what was written before.
#include <elemental/sim/task_spec.hpp>
#include <elemental/vlm/message.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace elemental::vlm {

/// One component of an offline reward.
struct offline_reward_term {
    enum class form { laplace, gaussian, cauchy, linear, aggregate };
    std::string name;
    form kind = form::laplace;
    float weight = 1.0f;
    std::vector<int> index;
    std::vector<float> center, scale;
};

/// True when the conversation asks for a reward function (its system message shows the
/// EUREKA contract's signature) rather than a feature function.
inline bool is_reward_conversation(const conversation& c) {
    for (const auto& m : c)
        if (m.role == "system" && joined_text(m).find("float compute_reward(") != std::string::npos) return true;
    return false;
}

namespace offline_detail {

inline const char* reward_form_name(offline_reward_term::form f) {
    switch (f) {
    case offline_reward_term::form::laplace: return "laplace";
    case offline_reward_term::form::gaussian: return "gaussian";
    case offline_reward_term::form::cauchy: return "cauchy";
    case offline_reward_term::form::linear: return "linear";
    case offline_reward_term::form::aggregate: return "aggregate";
    }
    return "laplace";
}
inline bool parse_reward_form(const std::string& s, offline_reward_term::form& f) {
    using F = offline_reward_term::form;
    for (auto k : {F::laplace, F::gaussian, F::cauchy, F::linear, F::aggregate})
        if (s == reward_form_name(k)) {
            f = k;
            return true;
        }
    return false;
}
inline std::string cfloat(float v) {
    char b[48];
    std::snprintf(b, sizeof b, "%.6gf", static_cast<double>(v));
    std::string s = b;
    if (s.find_first_of(".en") == std::string::npos) s.insert(s.size() - 1, ".0");
    return s;
}

} // namespace offline_detail

/// C++ source of an offline reward in the EUREKA contract, with its spec lines.
inline std::string offline_reward_source(const std::vector<offline_reward_term>& terms) {
    using offline_detail::cfloat;
    std::ostringstream s;
    s << "// Written by elemental's offline reward engineer (deterministic, not a language model).\n";
    for (const auto& t : terms) {
        s << "// offline-reward-spec: " << t.name << " " << offline_detail::reward_form_name(t.kind) << " " << t.weight;
        for (std::size_t j = 0; j < t.index.size(); ++j) s << " " << t.index[j] << ":" << t.center[j] << ":" << t.scale[j];
        s << "\n";
    }
    s << "#include <elemental/feature_api.hpp>\n#include <cmath>\n#include <algorithm>\n\n"
         "float compute_reward(const float* obs_buf, const float* action, elemental::RewardTerms& terms) {\n"
         "    (void)action;\n"
         "    float reward = 0.0f;\n";
    for (const auto& t : terms) {
        s << "    {\n";
        if (t.kind == offline_reward_term::form::aggregate) {
            s << "        float acc = 0.0f, z = 0.0f;\n";
            for (std::size_t j = 0; j < t.index.size(); ++j)
                s << "        z = (obs_buf[" << t.index[j] << "] - " << cfloat(t.center[j]) << ") / " << cfloat(t.scale[j])
                  << "; acc += z * z;\n";
            s << "        const float value = 1.0f / (1.0f + acc / " << t.index.size() << ".0f);\n";
        } else {
            s << "        const float z = (obs_buf[" << t.index[0] << "] - " << cfloat(t.center[0]) << ") / "
              << cfloat(t.scale[0]) << ";\n";
            switch (t.kind) {
            case offline_reward_term::form::laplace: s << "        const float value = 1.0f / (1.0f + std::abs(z));\n"; break;
            case offline_reward_term::form::gaussian: s << "        const float value = std::exp(-0.5f * z * z);\n"; break;
            case offline_reward_term::form::cauchy: s << "        const float value = 1.0f / (1.0f + z * z);\n"; break;
            default: s << "        const float value = std::clamp(z, -5.0f, 5.0f);\n"; break;
            }
        }
        s << "        terms(\"" << t.name << "\") = value;\n        reward += " << cfloat(t.weight) << " * value;\n    }\n";
    }
    s << "    return reward;\n}\n";
    return s.str();
}

/// Rebuilds the terms from the `// offline-reward-spec:` lines of a source or a whole reply.
inline std::vector<offline_reward_term> parse_offline_reward_spec(const std::string& text) {
    std::vector<offline_reward_term> out;
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line)) {
        const auto at = line.find("// offline-reward-spec: ");
        if (at == std::string::npos) continue;
        std::istringstream ls(line.substr(at + 24));
        offline_reward_term t;
        std::string form;
        if (!(ls >> t.name >> form >> t.weight) || !offline_detail::parse_reward_form(form, t.kind)) continue;
        std::string item;
        while (ls >> item) {
            int i = 0;
            float c = 0, w = 1;
            if (std::sscanf(item.c_str(), "%d:%f:%f", &i, &c, &w) == 3 && w != 0) {
                t.index.push_back(i);
                t.center.push_back(c);
                t.scale.push_back(w);
            }
        }
        if (!t.index.empty()) out.push_back(std::move(t));
    }
    return out;
}

/// The numbers of a EUREKA reward-reflection message: each line `name: [v0, v1, ...], Max: ..`.
struct parsed_reward_feedback {
    std::map<std::string, std::vector<double>> series; ///< components, and "task_success", "episode_length"
    bool ok = false;
};

inline parsed_reward_feedback parse_reward_feedback(const std::string& text) {
    parsed_reward_feedback p;
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line)) {
        const auto colon = line.find(": [");
        const auto close = line.find(']', colon == std::string::npos ? 0 : colon);
        if (colon == std::string::npos || close == std::string::npos || colon == 0) continue;
        const std::string name = line.substr(0, colon);
        if (name.find(' ') != std::string::npos) continue;
        std::vector<double> v;
        std::istringstream vs(line.substr(colon + 3, close - colon - 3));
        std::string item;
        while (std::getline(vs, item, ',')) {
            try {
                v.push_back(std::stod(item));
            } catch (...) {
                v.push_back(std::nan(""));
            }
        }
        if (!v.empty()) p.series[name] = std::move(v);
    }
    p.ok = !p.series.empty();
    return p;
}

/// The offline reward engineer (see the file comment).
class offline_reward_engineer {
public:
    /// Only the task: its text and its layout (no demonstration, by construction).
    explicit offline_reward_engineer(task_spec spec) : spec_(std::move(spec)) {}

    /// n replies to a reward conversation: drafts, or reflections on the last assistant reply.
    [[nodiscard]] reply_set complete(const conversation& c, int n) const {
        std::string last_user, last_assistant;
        for (const auto& m : c) {
            if (m.role == "user") last_user = joined_text(m);
            if (m.role == "assistant") last_assistant = joined_text(m);
        }
        const parsed_reward_feedback fb = parse_reward_feedback(last_user);
        const auto previous = parse_offline_reward_spec(last_assistant);
        reply_set r;
        for (int k = 0; k < n; ++k) {
            std::string prose;
            std::vector<offline_reward_term> terms;
            if (!previous.empty() && fb.ok) terms = reflect(previous, fb, k, prose);
            else if (!previous.empty()) terms = repair(previous, prose);
            else terms = draft(k, prose);
            completion cpl;
            cpl.text = prose + "\n```cpp\n" + offline_reward_source(terms) + "```\n";
            cpl.finish_reason = "stop";
            r.choices.push_back(std::move(cpl));
        }
        return r;
    }

    /// Draft family k % 3, weights 1/K.
    [[nodiscard]] std::vector<offline_reward_term> draft(int k, std::string& prose) const {
        using F = offline_reward_term::form;
        const int family = ((k % 3) + 3) % 3;
        std::vector<offline_reward_term> ts;
        for (const auto& field : spec_.layout) {
            const int width = field.end - field.begin;
            if (width > (family == 2 ? 3 : 4)) {
                offline_reward_term t{field.name + "_closeness", F::aggregate, 1.0f, {}, {}, {}};
                for (int i = field.begin; i < field.end; ++i) add_index(t, i);
                ts.push_back(std::move(t));
                continue;
            }
            for (int i = field.begin; i < field.end; ++i) {
                const std::string base = width > 1 ? field.name + "_" + std::to_string(i - field.begin) : field.name;
                if (direction(i) != 0) {
                    offline_reward_term l{base + "_progress", F::linear, 1.0f, {}, {}, {}};
                    add_index(l, i);
                    ts.push_back(std::move(l));
                    continue;
                }
                const F kind = family == 0 ? F::laplace : family == 1 ? F::gaussian : F::cauchy;
                offline_reward_term t{base + (family == 0 ? "_smallness" : "_closeness"), kind, 1.0f, {}, {}, {}};
                add_index(t, i);
                ts.push_back(std::move(t));
            }
        }
        if (ts.size() > 63) ts.resize(63);  // the reward row plus 63 terms fit the module's 64 outputs
        equal_weights(ts);
        prose = "Offline reward engineer (deterministic, not a language model), draft family " + std::to_string(family) +
                ": one bounded component per observation quantity (the direction the task text asks for as a "
                "linear term; the rest centred between their failure limits, or on zero), weighted equally (a fixed "
                "rule, not learned). No demonstration is read.\n";
        return ts;
    }

    /// Reflection variant k % 3 on `previous` given the reward-reflection numbers.
    [[nodiscard]] std::vector<offline_reward_term> reflect(const std::vector<offline_reward_term>& previous,
                                                           const parsed_reward_feedback& fb, int k,
                                                           std::string& prose) const {
        using F = offline_reward_term::form;
        const int variant = ((k % 3) + 3) % 3;
        std::ostringstream why;
        why << "Offline reward engineer (deterministic, not a language model), reflection variant " << variant << ":\n";
        if (const auto s = fb.series.find("task_success"); s != fb.series.end()) {
            bool all_zero = !s->second.empty();
            for (double v : s->second) all_zero = all_zero && std::isfinite(v) && std::abs(v) < 1e-9;
            if (all_zero) {
                // Tip 1: success near zero throughout: rewrite the whole reward.
                const int family = previous_family(previous);
                std::string ignored;
                auto ts = draft(family + 1 + variant, ignored);
                why << "- success stayed at zero (tip 1): the whole reward is rewritten as draft family "
                    << ((family + 1 + variant) % 3) << ".\n";
                prose = why.str();
                return ts;
            }
        }
        std::vector<offline_reward_term> out;
        for (const auto& t : previous) {
            const auto it = fb.series.find(t.name);
            const double mean = it == fb.series.end() ? std::nan("") : series_mean(it->second);
            const bool flat = it != fb.series.end() && near_constant(it->second);
            offline_reward_term g = t;
            if (variant == 0 && flat) {
                // Tip 2a: change the temperature of a component RL did not move.
                float f = 0.5f;
                if (t.kind != F::linear && std::isfinite(mean) && mean < 0.5) f = 2.0f;
                for (auto& s : g.scale) s *= f;
                why << "- " << t.name << ": nearly constant (mean " << mean << ") (tip 2a): scale x" << f << ".\n";
            } else if (variant == 2 && flat && previous.size() > 2) {
                why << "- " << t.name << ": nearly constant (mean " << mean << ") (tip 2c): dropped.\n";
                continue;
            } else if (variant != 1) {
                why << "- " << t.name << ": mean " << mean << ", kept.\n";
            }
            out.push_back(std::move(g));
        }
        if (out.empty()) out = previous;
        if (variant == 1) {
            // Tip 3: components of very different magnitude: rescale to comparable contributions.
            for (auto& t : out) {
                const auto it = fb.series.find(t.name);
                const double m = it == fb.series.end() ? std::nan("") : std::abs(series_mean(it->second));
                t.weight = static_cast<float>(1.0 / std::max(std::isfinite(m) ? m : 1.0, 0.05));
                why << "- " << t.name << ": mean magnitude " << m << " (tip 3): weight rescaled.\n";
            }
            normalise_weights(out);
        } else {
            equal_weights(out);
        }
        prose = why.str();
        return out;
    }

    /// A reply to a repair request: the offline engineer's code does not fail its checks, so the
    /// previous reward is written again (same terms).
    [[nodiscard]] std::vector<offline_reward_term> repair(const std::vector<offline_reward_term>& previous,
                                                          std::string& prose) const {
        prose = "Offline reward engineer (deterministic, not a language model): the reward is written again.\n";
        return previous;
    }

private:
    /// +1 / -1 when the task text asks to move forward / backward and index i is the x component
    /// of a field whose meaning names "x forward"; 0 otherwise.
    int direction(int i) const {
        const std::string& text = spec_.description;
        const int sign = text.find("backward") != std::string::npos ? -1 : text.find("forward") != std::string::npos ? 1 : 0;
        if (sign == 0) return 0;
        const obs_field* f = spec_.field_of(i);
        return f && i == f->begin && f->meaning.find("x forward") != std::string::npos ? sign : 0;
    }

    /// Centre and scale of index i for t's form: a linear term along the direction asked for
    /// (scale 1 in the field's unit, signed); a closeness centred between the field's failure
    /// limits with half their distance as the scale, or on zero with scale 1.
    void add_index(offline_reward_term& t, int i) const {
        t.index.push_back(i);
        if (t.kind == offline_reward_term::form::linear) {
            t.center.push_back(0.0f);
            t.scale.push_back(static_cast<float>(direction(i) < 0 ? -1.0 : 1.0));
            return;
        }
        const obs_field* f = spec_.field_of(i);
        const bool limited = f && std::isfinite(f->fail_below) && std::isfinite(f->fail_above);
        t.center.push_back(limited ? static_cast<float>(0.5 * (f->fail_below + f->fail_above)) : 0.0f);
        t.scale.push_back(limited ? static_cast<float>(std::max(0.5 * (f->fail_above - f->fail_below), 1e-3)) : 1.0f);
    }

    static int previous_family(const std::vector<offline_reward_term>& ts) {
        for (const auto& t : ts) {
            if (t.kind == offline_reward_term::form::gaussian || t.kind == offline_reward_term::form::linear) return 1;
            if (t.kind == offline_reward_term::form::cauchy) return 2;
            if (t.kind == offline_reward_term::form::laplace) return 0;
        }
        return 0;
    }
    static double series_mean(const std::vector<double>& v) {
        double s = 0;
        int n = 0;
        for (double x : v)
            if (std::isfinite(x)) {
                s += x;
                ++n;
            }
        return n ? s / n : std::nan("");
    }
    /// Values along training within 5% of their mean magnitude (EUREKA's "near identical").
    static bool near_constant(const std::vector<double>& v) {
        double lo = INFINITY, hi = -INFINITY;
        for (double x : v)
            if (std::isfinite(x)) {
                lo = std::min(lo, x);
                hi = std::max(hi, x);
            }
        if (!std::isfinite(lo)) return false;
        return hi - lo <= 0.05 * std::max(std::abs(series_mean(v)), 1e-6);
    }
    static void equal_weights(std::vector<offline_reward_term>& ts) {
        for (auto& t : ts) t.weight = 1.0f / static_cast<float>(std::max<std::size_t>(ts.size(), 1));
    }
    static void normalise_weights(std::vector<offline_reward_term>& ts) {
        double s = 0;
        for (const auto& t : ts) s += t.weight;
        if (s <= 0) return equal_weights(ts);
        for (auto& t : ts) t.weight = static_cast<float>(t.weight / s);
    }

    task_spec spec_;
};

} // namespace elemental::vlm
