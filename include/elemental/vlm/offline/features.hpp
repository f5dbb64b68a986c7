#pragma once
/// \file
/// The offline backend: a deterministic feature engineer that is NOT a language model, so that
/// the whole loop runs on a fresh machine with no key and no network (DESIGN.md, "The VLM").
///
/// It answers the same conversations a VLM gets and replies in the same shape (prose, then one
/// ```cpp block in the feature contract), but it does not read the prose or the picture. It reads
/// the task's declared observation layout (with any failure limits a field declares) and the
/// demonstration trajectories it is built with. Every closeness feature is centred where the
/// demonstrations *settle* (the mean over the second half of each trajectory; zero for a quantity
/// they keep around zero) and scaled by the demonstrations' whole range around that centre, start
/// transient included, or by the distance to the nearest failure limit when the field declares
/// one and it is wider (the prompt's tip: normalise each feature to a fixed range).
/// - draft: sample k writes one family: (0) per index a linear closeness 1 - min(|z|, 1) (as
///   hand-written rewards penalise |velocity|), or, for a field with a failure limit, a Gaussian
///   margin that is flat at the centre and falls off towards the limit (as rewards penalise
///   angle^2); (1) a Gaussian closeness per index plus a clipped linear feature for indices the
///   demonstration keeps away from zero (a velocity the demo holds); (2) a Cauchy closeness per
///   index for narrow fields and one aggregate closeness per wide field (joint vectors, sensors).
///   Wide layouts are aggregated so no family exceeds 64 features.
/// - reflect: it parses Box 2 (demo means, policy means, IRL weights) and applies the paper's
///   tips mechanically: tip 3 drops a feature whose part in the learned reward's variation over
///   the demonstrations (|weight| x the feature's spread there) is far below an even share,
///   keeping at least the two largest; tip 2a rescales features whose demo and policy means
///   differ a lot (sample 0 widens, sample 1 narrows); sample 2 rewrites the form of mismatched
///   features (linear -> Gaussian -> Cauchy -> linear; margins stay Gaussian/Cauchy) and adds
///   linear variants for directional quantities (tip 2b).
/// - a person's note (loop/human_note.hpp), when the reflection carries one: the engineer reads
///   only its directive lines, one per line, case-insensitive, a Markdown bullet and backquotes
///   allowed: `drop NAME` (leave the feature out), `keep NAME` (keep it as it is: no tip drops,
///   rescales or rewrites it), `rescale NAME FACTOR` (multiply its scale by FACTOR > 0, instead of
///   tip 2a). They apply to every sample of the reflection and win over the tips; the reply's
///   prose says which lines it applied and which it did not read (a VLM reads the note as prose).
/// Every source carries its own machine-readable spec in `// offline-spec:` lines, from which the
/// reflection step rebuilds what it wrote before.
#include <elemental/sim/task_spec.hpp>
#include <elemental/vlm/offline/rewards.hpp>
#include <elemental/vlm/backend.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <cctype>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace elemental::vlm {

/// One feature the offline engineer writes.
struct offline_feature {
    enum class form { cauchy, gaussian, laplace, linear, aggregate, triangle };
    std::string name;
    form kind = form::cauchy;
    std::vector<int> index;
    std::vector<float> center;
    std::vector<float> scale;
};

namespace offline_detail {

inline const char* form_name(offline_feature::form f) {
    switch (f) {
    case offline_feature::form::cauchy: return "cauchy";
    case offline_feature::form::gaussian: return "gaussian";
    case offline_feature::form::laplace: return "laplace";
    case offline_feature::form::linear: return "linear";
    case offline_feature::form::aggregate: return "aggregate";
    case offline_feature::form::triangle: return "triangle";
    }
    return "cauchy";
}
inline bool parse_form(const std::string& s, offline_feature::form& f) {
    for (auto k : {offline_feature::form::cauchy, offline_feature::form::gaussian, offline_feature::form::laplace,
                   offline_feature::form::linear, offline_feature::form::aggregate, offline_feature::form::triangle})
        if (s == form_name(k)) {
            f = k;
            return true;
        }
    return false;
}
inline std::string flt(float v) {
    char b[48];
    std::snprintf(b, sizeof b, "%.6gf", static_cast<double>(v));
    std::string s = b;
    if (s.find_first_of(".e") == std::string::npos) s.insert(s.size() - 1, ".0");
    return s;
}

} // namespace offline_detail

/// C++ source of a feature set in the model's contract, with its `// offline-spec:` lines.
inline std::string offline_source(const std::vector<offline_feature>& fs) {
    using offline_detail::flt;
    std::ostringstream s;
    s << "// Written by elemental's offline feature engineer (deterministic, not a language model).\n";
    for (const auto& f : fs) {
        s << "// offline-spec: " << f.name << " " << offline_detail::form_name(f.kind);
        for (std::size_t j = 0; j < f.index.size(); ++j) s << " " << f.index[j] << ":" << f.center[j] << ":" << f.scale[j];
        s << "\n";
    }
    s << "#include <elemental/feature_api.hpp>\n#include <cmath>\n#include <algorithm>\n\n"
         "void compute_feature(const float* obs_buf, elemental::Features& f) {\n";
    for (const auto& f : fs) {
        s << "    {\n";
        if (f.kind == offline_feature::form::aggregate) {
            s << "        float s = 0.0f, z = 0.0f;\n";
            for (std::size_t j = 0; j < f.index.size(); ++j)
                s << "        z = (obs_buf[" << f.index[j] << "] - " << flt(f.center[j]) << ") / " << flt(f.scale[j])
                  << "; s += z * z;\n";
            s << "        f(\"" << f.name << "\") = 1.0f / (1.0f + s / " << f.index.size() << ".0f);\n";
        } else {
            s << "        const float z = (obs_buf[" << f.index[0] << "] - " << flt(f.center[0]) << ") / "
              << flt(f.scale[0]) << ";\n";
            switch (f.kind) {
            case offline_feature::form::cauchy: s << "        f(\"" << f.name << "\") = 1.0f / (1.0f + z * z);\n"; break;
            case offline_feature::form::gaussian: s << "        f(\"" << f.name << "\") = std::exp(-0.5f * z * z);\n"; break;
            case offline_feature::form::laplace: s << "        f(\"" << f.name << "\") = 1.0f / (1.0f + std::abs(z));\n"; break;
            case offline_feature::form::triangle:
                // 1 at the centre, falling linearly to 0 at the edge of the demonstration's range.
                s << "        f(\"" << f.name << "\") = 1.0f - std::min(std::abs(z), 1.0f);\n";
                break;
            case offline_feature::form::linear:
                // Centre 0 and a signed scale: "how far along the demonstration's direction".
                s << "        f(\"" << f.name << "\") = std::clamp(z, -5.0f, 5.0f);\n";
                break;
            default: break;
            }
        }
        s << "    }\n";
    }
    s << "}\n";
    return s.str();
}

/// The value `offline_source` computes for feature `f` on one observation (float, as the module).
inline float offline_value(const offline_feature& f, const float* obs) {
    if (f.kind == offline_feature::form::aggregate) {
        float s = 0.0f;
        for (std::size_t j = 0; j < f.index.size(); ++j) {
            const float z = (obs[f.index[j]] - f.center[j]) / f.scale[j];
            s += z * z;
        }
        return 1.0f / (1.0f + s / static_cast<float>(f.index.size()));
    }
    const float z = (obs[f.index[0]] - f.center[0]) / f.scale[0];
    switch (f.kind) {
    case offline_feature::form::cauchy: return 1.0f / (1.0f + z * z);
    case offline_feature::form::gaussian: return std::exp(-0.5f * z * z);
    case offline_feature::form::laplace: return 1.0f / (1.0f + std::abs(z));
    case offline_feature::form::linear: return std::clamp(z, -5.0f, 5.0f);
    case offline_feature::form::triangle: return 1.0f - std::min(std::abs(z), 1.0f);
    default: return 0.0f;
    }
}

/// Rebuilds the feature set from the `// offline-spec:` lines of a source (or a whole reply).
inline std::vector<offline_feature> parse_offline_spec(const std::string& text) {
    std::vector<offline_feature> out;
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line)) {
        const auto at = line.find("// offline-spec: ");
        if (at == std::string::npos) continue;
        std::istringstream ls(line.substr(at + 17));
        offline_feature f;
        std::string form;
        if (!(ls >> f.name >> form) || !offline_detail::parse_form(form, f.kind)) continue;
        std::string item;
        while (ls >> item) {
            int i = 0;
            float c = 0, w = 1;
            if (std::sscanf(item.c_str(), "%d:%f:%f", &i, &c, &w) == 3 && w != 0) {
                f.index.push_back(i);
                f.center.push_back(c);
                f.scale.push_back(w);
            }
        }
        if (!f.index.empty()) out.push_back(std::move(f));
    }
    return out;
}

/// Numbers parsed back from a Box 2 feedback message.
struct parsed_feedback {
    std::map<std::string, double> demo, policy, weight;
    bool ok = false;
};

inline parsed_feedback parse_feedback_text(const std::string& text) {
    parsed_feedback p;
    const auto demo_at = text.find("Mean feature values over the demonstrations:");
    const auto pol_at = text.find("steps of the learned policy are:");
    const auto w_at = text.find("IRL feature weights: {");
    if (demo_at == std::string::npos || pol_at == std::string::npos || w_at == std::string::npos) return p;
    auto read_block = [&](std::size_t from, std::size_t to, std::map<std::string, double>& into) {
        std::istringstream in(text.substr(from, to - from));
        std::string line;
        std::getline(in, line);  // the heading line
        while (std::getline(in, line)) {
            const auto c = line.find(": ");
            if (c == std::string::npos) continue;
            try {
                into[line.substr(0, c)] = std::stod(line.substr(c + 2));
            } catch (...) {
            }
        }
    };
    read_block(demo_at, text.find("We trained", demo_at), p.demo);
    read_block(pol_at, w_at, p.policy);
    const auto end = text.find('}', w_at);
    std::string body = text.substr(w_at + 22, end - w_at - 22);
    std::size_t i = 0;
    while ((i = body.find('\'', i)) != std::string::npos) {
        const auto j = body.find('\'', i + 1);
        if (j == std::string::npos) break;
        const std::string name = body.substr(i + 1, j - i - 1);
        const auto colon = body.find(':', j);
        try {
            p.weight[name] = std::stod(body.substr(colon + 1));
        } catch (...) {
        }
        i = body.find(',', j);
        if (i == std::string::npos) break;
    }
    p.ok = !p.weight.empty();
    return p;
}

/// The directives of a person's note the offline engineer reads (see the file comment).
struct note_directives {
    std::set<std::string> drop, keep;
    std::map<std::string, float> rescale;
    std::vector<std::string> applied_lines, unread_lines; ///< the note's non-blank lines, read or not
    [[nodiscard]] bool any() const { return !drop.empty() || !keep.empty() || !rescale.empty(); }
};

/// The note inside a reflection message: the lines between the heading of prompts/human_note.txt
/// ("Feedback from a person ...") and its closing `"""`; "" when the message has none.
inline std::string find_human_note(const std::string& message) {
    const auto head = message.find("\nFeedback from a person");
    if (head == std::string::npos) return "";
    const auto open = message.find("\n\"\"\"\n", head + 1);
    if (open == std::string::npos) return "";
    const auto close = message.find("\n\"\"\"", open + 4);
    if (close == std::string::npos) return "";
    return message.substr(open + 5, close - open - 5 + 1);
}

/// Reads the directive lines of a note; other lines are prose the engineer does not read.
inline note_directives parse_note_directives(const std::string& note) {
    note_directives d;
    std::istringstream in(note);
    std::string line;
    while (std::getline(in, line)) {
        std::string clean;
        for (char c : line)
            if (c != '`' && c != '\r') clean.push_back(c);
        std::istringstream ls(clean);
        std::string word, name, factor, extra;
        if (!(ls >> word)) continue;  // blank
        if (word == "-" || word == "*" || word == "+") {
            if (!(ls >> word)) continue;
        }
        for (auto& c : word) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        if (!word.empty() && word.back() == ':') word.pop_back();
        bool ok = false;
        if ((word == "drop" || word == "keep") && (ls >> name) && !(ls >> extra)) {
            (word == "drop" ? d.drop : d.keep).insert(name);
            ok = true;
        } else if (word == "rescale" && (ls >> name >> factor) && !(ls >> extra)) {
            if (!factor.empty() && (factor[0] == 'x' || factor[0] == 'X')) factor.erase(0, 1);
            char* end = nullptr;
            const float v = std::strtof(factor.c_str(), &end);
            if (end != nullptr && *end == 0 && !factor.empty() && std::isfinite(v) && v > 0) {
                d.rescale[name] = v;
                ok = true;
            }
        }
        (ok ? d.applied_lines : d.unread_lines).push_back(line);
    }
    return d;
}

/// The offline engineer as a VLM backend (`--vlm offline`, the default).
class offline_backend : public backend {
public:
    /// `trajectories`: one obs_dim x T matrix per demonstration (the states its steps reached).
    offline_backend(task_spec spec, const std::vector<Eigen::MatrixXf>& trajectories) : spec_(std::move(spec)) {
        measure(trajectories);
    }
    /// `demo_obs`: obs_dim x T, every demonstration state side by side (read as one trajectory).
    offline_backend(task_spec spec, const Eigen::MatrixXf& demo_obs) : spec_(std::move(spec)) {
        measure(std::vector<Eigen::MatrixXf>{demo_obs});
    }

    reply_set complete(const conversation& c, int n) override {
        // The EUREKA baseline's conversations ask for a reward, not features (baselines/offline_reward.hpp).
        if (is_reward_conversation(c)) return offline_reward_engineer(spec_).complete(c, n);  // never the demonstrations
        std::string last_user, last_assistant;
        for (const auto& m : c) {
            if (m.role == "user") last_user = joined_text(m);
            if (m.role == "assistant") last_assistant = joined_text(m);
        }
        reply_set r;
        const parsed_feedback fb = parse_feedback_text(last_user);
        const auto previous = parse_offline_spec(last_assistant);
        const note_directives note = parse_note_directives(find_human_note(last_user));
        for (int k = 0; k < n; ++k) {
            std::string prose;
            std::vector<offline_feature> fs;
            if (fb.ok && !previous.empty()) fs = reflect(previous, fb, k, prose, note);
            else fs = draft(k, prose);
            completion cpl;
            cpl.text = prose + "\n```cpp\n" + offline_source(fs) + "```\n";
            cpl.finish_reason = "stop";
            r.choices.push_back(std::move(cpl));
        }
        return r;
    }
    std::string name() const override { return "offline"; }
    bool is_language_model() const override { return false; }

    /// Sample k of the first draft.
    std::vector<offline_feature> draft(int k, std::string& prose) const {
        const int family = k % 3;
        std::vector<offline_feature> fs;
        prose = "Offline feature engineer (deterministic, not a language model), draft family " +
                std::to_string(family) + ": features centred on the demonstration statistics of each observation field.\n";
        for (const auto& field : spec_.layout) {
            const int width = field.end - field.begin;
            const bool aggregate = family == 2 ? width > 3 : width > 4;
            if (aggregate) {
                offline_feature f{field.name + "_closeness", offline_feature::form::aggregate, {}, {}, {}};
                for (int i = field.begin; i < field.end; ++i) add_index(f, i);
                fs.push_back(std::move(f));
                continue;
            }
            for (int i = field.begin; i < field.end; ++i) {
                const std::string base = width > 1 ? field.name + "_" + std::to_string(i - field.begin) : field.name;
                const std::string what = base + (held_away(i) ? "_closeness" : "_smallness");
                if (family == 1) {
                    offline_feature g{what, offline_feature::form::gaussian, {}, {}, {}};
                    add_index(g, i);
                    fs.push_back(std::move(g));
                    if (directional(i)) {
                        offline_feature l{base + "_along_demo", offline_feature::form::linear, {}, {}, {}};
                        add_index(l, i);
                        fs.push_back(std::move(l));
                    }
                } else if (family == 0) {
                    // Linear in |deviation| (as hand-written rewards penalise |velocity|), except
                    // for a field with a failure limit: there a margin that stays flat near the
                    // centre and falls off towards the limit (as rewards penalise angle^2).
                    offline_feature f{what, limited(i) ? offline_feature::form::gaussian : offline_feature::form::triangle,
                                      {}, {}, {}};
                    add_index(f, i);
                    fs.push_back(std::move(f));
                } else {
                    offline_feature f{what, offline_feature::form::cauchy, {}, {}, {}};
                    add_index(f, i);
                    fs.push_back(std::move(f));
                }
            }
        }
        if (fs.size() > 64) fs.resize(64);
        return fs;
    }

    /// Sample k of a reflection on `previous` given the parsed feedback.
    /// A person's note (`note`) wins over the tips for the features its directives name.
    std::vector<offline_feature> reflect(const std::vector<offline_feature>& previous, const parsed_feedback& fb, int k,
                                         std::string& prose, const note_directives& note = {}) const {
        const int variant = k % 3;
        // Tip 3 reads a weight by what it does: |w_k| times the spread of feature k over the
        // demonstration states is feature k's part in how the learned reward varies there (the
        // IRL weights are not scale-free: a flat feature can carry a large weight and still not
        // matter). A feature whose share is far below an even 1/n is "near zero"; the two
        // largest shares are always kept.
        const std::size_t n = previous.size();
        std::vector<double> moved(n, 0.0), share(n, 1.0 / static_cast<double>(n));
        double moved_sum = 0;
        for (std::size_t j = 0; j < n; ++j) {
            const double w = fb.weight.count(previous[j].name) ? fb.weight.at(previous[j].name) : 0.0;
            moved[j] = std::abs(w) * demo_spread(previous[j]);
            moved_sum += moved[j];
        }
        if (moved_sum > 0)
            for (std::size_t j = 0; j < n; ++j) share[j] = moved[j] / moved_sum;
        std::vector<double> ranked = moved;
        std::sort(ranked.rbegin(), ranked.rend());
        const double keep_floor = n >= 2 ? ranked[1] : 0.0;
        std::vector<offline_feature> out;
        std::ostringstream why;
        why << "Offline feature engineer (deterministic, not a language model), reflection variant " << variant << ":\n";
        for (std::size_t j = 0; j < n; ++j) {
            const offline_feature& f = previous[j];
            const double w = fb.weight.count(f.name) ? fb.weight.at(f.name) : 0.0;
            const double d = fb.demo.count(f.name) ? fb.demo.at(f.name) : 0.0;
            const double p = fb.policy.count(f.name) ? fb.policy.at(f.name) : 0.0;
            const bool tiny = share[j] < 0.2 / static_cast<double>(n) && moved[j] < keep_floor;
            const bool mismatch = std::abs(d - p) > 0.25 * (std::abs(d) + std::abs(p)) + 1e-6;
            if (note.drop.count(f.name)) {
                why << "- " << f.name << ": weight " << w << ": dropped, as the person's note asks (drop " << f.name << ").\n";
                continue;
            }
            if (note.keep.count(f.name)) {
                why << "- " << f.name << ": demo " << d << ", policy " << p << ", weight " << w
                    << ": kept as it is, as the person's note asks (keep " << f.name << ").\n";
                out.push_back(f);
                continue;
            }
            if (const auto r = note.rescale.find(f.name); r != note.rescale.end()) {
                offline_feature g = f;
                for (auto& sc : g.scale) sc *= r->second;
                why << "- " << f.name << ": demo " << d << ", policy " << p << ": scale x" << r->second
                    << ", as the person's note asks (rescale " << f.name << " " << r->second << ").\n";
                out.push_back(std::move(g));
                continue;
            }
            if (tiny && n > 2) {
                why << "- " << f.name << ": weight " << w << " moves " << feedback_share(share[j])
                    << " of the learned reward's variation over the demonstrations: near zero (tip 3), dropped.\n";
                continue;
            }
            offline_feature g = f;
            if (mismatch && g.kind != offline_feature::form::linear) {
                if (variant == 0) {
                    for (auto& s : g.scale) s *= 2.0f;
                    why << "- " << f.name << ": demo " << d << " vs policy " << p << " (tip 2a): scale widened x2.\n";
                } else if (variant == 1) {
                    for (auto& s : g.scale) s *= 0.5f;
                    why << "- " << f.name << ": demo " << d << " vs policy " << p << " (tip 2a): scale narrowed x0.5.\n";
                } else {
                    // Margins of fields with a failure limit stay smooth at the centre (gaussian <-> cauchy).
                    const bool margin = g.index.size() == 1 && limited(g.index[0]);
                    if (g.kind == offline_feature::form::triangle || g.kind == offline_feature::form::laplace)
                        g.kind = offline_feature::form::gaussian;
                    else if (g.kind == offline_feature::form::gaussian) g.kind = offline_feature::form::cauchy;
                    else if (g.kind == offline_feature::form::cauchy)
                        g.kind = margin ? offline_feature::form::gaussian : offline_feature::form::triangle;
                    why << "- " << f.name << ": demo " << d << " vs policy " << p << " (tip 2b): rewritten as "
                        << offline_detail::form_name(g.kind) << ".\n";
                    if (g.index.size() == 1 && directional(g.index[0])) {
                        offline_feature l{f.name + "_linear", offline_feature::form::linear, {}, {}, {}};
                        add_index(l, g.index[0]);
                        out.push_back(std::move(l));
                    }
                }
            } else {
                why << "- " << f.name << ": demo " << d << ", policy " << p << ", weight " << w << ": kept.\n";
            }
            out.push_back(std::move(g));
        }
        if (out.empty()) {
            if (note.any()) why << "- the note leaves no feature; a function needs one: the previous features are kept.\n";
            out = previous;
        }
        if (note.any() || !note.unread_lines.empty()) {
            std::set<std::string> named(note.drop.begin(), note.drop.end());
            named.insert(note.keep.begin(), note.keep.end());
            for (const auto& r : note.rescale) named.insert(r.first);
            for (const auto& name : named)
                if (std::none_of(previous.begin(), previous.end(), [&](const offline_feature& f) { return f.name == name; }))
                    why << "- the note names " << name << ", which the previous function does not have: not applied.\n";
            for (const auto& l : note.unread_lines)
                why << "- not read (the offline engineer reads only drop / keep / rescale lines): " << l << "\n";
        }
        // Names must stay unique after the additions.
        std::map<std::string, int> seen;
        for (auto& f : out)
            if (seen[f.name]++) f.name += "_" + std::to_string(seen[f.name]);
        if (out.size() > 64) out.resize(64);
        prose = why.str();
        return out;
    }

private:
    /// Statistics of the demonstrations: over every state (mean_, sd_), over the second half of
    /// each trajectory (settled_mean_, settled_sd_: where the demonstrator brings a quantity and
    /// holds it, once the start's transient is over), the centre each closeness feature uses and
    /// the demonstration's range around that centre.
    void measure(const std::vector<Eigen::MatrixXf>& trajectories) {
        const auto d = static_cast<Eigen::Index>(spec_.obs_dim);
        mean_.setZero(d);
        sd_.setZero(d);
        settled_mean_.setZero(d);
        settled_sd_.setZero(d);
        centre_.setZero(d);
        range_.setOnes(d);
        Eigen::Index all = 0, late = 0;
        for (const auto& t : trajectories)
            if (t.rows() == d) {
                all += t.cols();
                late += t.cols() - t.cols() / 2;
            }
        if (all == 0) return;
        Eigen::MatrixXd every(d, all), settled(d, late);
        Eigen::Index a = 0, b = 0;
        for (const auto& t : trajectories) {
            if (t.rows() != d) continue;
            const Eigen::Index half = t.cols() / 2;
            every.middleCols(a, t.cols()) = t.cast<double>();
            settled.middleCols(b, t.cols() - half) = t.rightCols(t.cols() - half).cast<double>();
            a += t.cols();
            b += t.cols() - half;
        }
        auto moments = [](const Eigen::MatrixXd& m, Eigen::VectorXd& mean, Eigen::VectorXd& sd) {
            mean = m.rowwise().mean();
            sd = ((m.colwise() - mean).array().square().rowwise().mean()).sqrt().matrix();
        };
        moments(every, mean_, sd_);
        states_ = every.cast<float>();
        moments(settled, settled_mean_, settled_sd_);
        for (Eigen::Index i = 0; i < d; ++i) {
            centre_(i) = held_away(static_cast<int>(i)) ? settled_mean_(i) : 0.0;
            const double reach = (every.row(i).array() - centre_(i)).abs().maxCoeff();
            range_(i) = std::max({reach, 0.05 * (1.0 + std::abs(centre_(i))), 1e-3});
            // Where the task declares a failure limit, the distance from the centre to the
            // nearest limit is the field's natural unit (the demonstrator's range may be far smaller).
            if (const obs_field* f = spec_.field_of(static_cast<int>(i))) {
                double to_limit = std::numeric_limits<double>::infinity();
                if (std::isfinite(f->fail_below)) to_limit = std::min(to_limit, centre_(i) - f->fail_below);
                if (std::isfinite(f->fail_above)) to_limit = std::min(to_limit, f->fail_above - centre_(i));
                if (std::isfinite(to_limit) && to_limit > range_(i)) range_(i) = to_limit;
            }
        }
    }

    /// Standard deviation of feature f over the demonstration states.
    double demo_spread(const offline_feature& f) const {
        const Eigen::Index t = states_.cols();
        if (t == 0) return 0.0;
        for (int i : f.index)
            if (i < 0 || i >= states_.rows()) return 0.0;
        double s = 0, sq = 0;
        for (Eigen::Index c = 0; c < t; ++c) {
            const double v = offline_value(f, states_.col(c).data());
            s += v;
            sq += v * v;
        }
        const double m = s / static_cast<double>(t);
        return std::sqrt(std::max(0.0, sq / static_cast<double>(t) - m * m));
    }
    static std::string feedback_share(double v) {
        char b[32];
        std::snprintf(b, sizeof b, "%.1f%%", 100.0 * v);
        return b;
    }

    /// The task declares a failure limit for the field of index i.
    bool limited(int i) const {
        const obs_field* f = spec_.field_of(i);
        return f && (std::isfinite(f->fail_below) || std::isfinite(f->fail_above));
    }

    /// The demonstration holds this index away from zero (|mean| > sd): e.g. a forward velocity.
    bool directional(int i) const { return std::abs(mean_(i)) > std::max(sd_(i), 1e-3); }
    /// Once settled, the demonstration holds this index at a value away from zero (a parked
    /// position, a held speed); otherwise it keeps it around zero.
    /// (A settled offset below a tenth of the quantity's whole spread counts as zero.)
    bool held_away(int i) const {
        return std::abs(settled_mean_(i)) > std::max({settled_sd_(i), 0.1 * sd_(i), 1e-3});
    }

    /// Centre and scale of index i for f's form. Closeness forms centre on where the
    /// demonstration settles (zero for quantities it keeps around zero) and scale by the
    /// demonstration's whole range around that centre, start transient included, so that the
    /// states the demonstrator passes through map onto the feature's slope instead of its flat
    /// tail (the prompt's tip: normalise each feature to a fixed range). Linear features centre
    /// on 0 with a scale signed like the demo mean.
    void add_index(offline_feature& f, int i) const {
        f.index.push_back(i);
        if (f.kind == offline_feature::form::linear) {
            f.center.push_back(0.0f);
            f.scale.push_back(static_cast<float>((mean_(i) < 0 ? -1.0 : 1.0) * std::max(std::abs(mean_(i)), 1e-3)));
            return;
        }
        f.center.push_back(static_cast<float>(centre_(i)));
        f.scale.push_back(static_cast<float>(range_(i)));
    }

    task_spec spec_;
    Eigen::VectorXd mean_, sd_, settled_mean_, settled_sd_, centre_, range_;
    Eigen::MatrixXf states_; ///< every demonstration state, obs_dim x T
};

} // namespace elemental::vlm
