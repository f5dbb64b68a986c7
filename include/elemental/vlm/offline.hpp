#pragma once
/// \file
/// The offline backend: a deterministic feature engineer that is NOT a language model, so that
/// the whole loop runs on a fresh machine with no key and no network (DESIGN.md, "The VLM").
///
/// It answers the same conversations a VLM gets and replies in the same shape (prose, then one
/// ```cpp block in the feature contract), but it does not read the prose or the picture. It reads
/// the task's declared observation layout and the demonstration statistics it is built with:
/// - draft: sample k writes one family of bounded, demo-centred features: (0) an absolute-value
///   closeness 1/(1+|z|) per observation index, z = (obs - centre) / scale, centred on zero for
///   quantities the demonstration keeps near zero (|mean| <= sd) and on the demo mean otherwise
///   (the "abs variant": it rewards small magnitudes linearly, as hand-written rewards penalise
///   |velocity|); (1) a wider Gaussian
///   closeness per index plus a clipped linear feature for indices the demonstration keeps away
///   from zero (a velocity the demo holds); (2) closeness per index for narrow fields and one
///   aggregate closeness per wide field (joint vectors, sensors). Wide layouts are aggregated
///   so no family exceeds 64 features.
/// - reflect: it parses Box 2 (demo means, policy means, IRL weights) and applies the paper's
///   tips mechanically: drop near-zero-weight features (tip 3); rescale features whose demo and
///   policy means differ a lot (tip 2a: sample 0 widens, sample 1 narrows); sample 2 rewrites the
///   form of mismatched features (Cauchy -> abs -> Gaussian -> Cauchy) and adds linear variants
///   for directional quantities (tip 2b).
/// Every source carries its own machine-readable spec in `// offline-spec:` lines, from which the
/// reflection step rebuilds what it wrote before.
#include <elemental/sim/task_spec.hpp>
#include <elemental/baselines/offline_reward.hpp>
#include <elemental/vlm/backend.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace elemental::vlm {

/// One feature the offline engineer writes.
struct offline_feature {
    enum class form { cauchy, gaussian, laplace, linear, aggregate };
    std::string name;
    form kind = form::cauchy;
    std::vector<int> index;
    std::vector<float> center;
    std::vector<float> scale;
};

namespace detail {

inline const char* form_name(offline_feature::form f) {
    switch (f) {
    case offline_feature::form::cauchy: return "cauchy";
    case offline_feature::form::gaussian: return "gaussian";
    case offline_feature::form::laplace: return "laplace";
    case offline_feature::form::linear: return "linear";
    case offline_feature::form::aggregate: return "aggregate";
    }
    return "cauchy";
}
inline bool parse_form(const std::string& s, offline_feature::form& f) {
    for (auto k : {offline_feature::form::cauchy, offline_feature::form::gaussian, offline_feature::form::laplace,
                   offline_feature::form::linear, offline_feature::form::aggregate})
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

} // namespace detail

/// C++ source of a feature set in the model's contract, with its `// offline-spec:` lines.
inline std::string offline_source(const std::vector<offline_feature>& fs) {
    using detail::flt;
    std::ostringstream s;
    s << "// Written by elemental's offline feature engineer (deterministic, not a language model).\n";
    for (const auto& f : fs) {
        s << "// offline-spec: " << f.name << " " << detail::form_name(f.kind);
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
        if (!(ls >> f.name >> form) || !detail::parse_form(form, f.kind)) continue;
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

/// The offline engineer as a VLM backend (`--vlm offline`, the default).
class offline_backend : public backend {
public:
    /// `demo_obs`: obs_dim x T, every demonstration state side by side.
    offline_backend(task_spec spec, const Eigen::MatrixXf& demo_obs) : spec_(std::move(spec)) {
        const auto d = static_cast<Eigen::Index>(spec_.obs_dim);
        mean_.setZero(d);
        sd_.setZero(d);
        if (demo_obs.cols() > 0 && demo_obs.rows() == d) {
            mean_ = demo_obs.cast<double>().rowwise().mean();
            sd_ = ((demo_obs.cast<double>().colwise() - mean_).array().square().rowwise().mean()).sqrt().matrix();
        }
    }

    reply_set complete(const conversation& c, int n) override {
        // The EUREKA baseline's conversations ask for a reward, not features (baselines/offline_reward.hpp).
        if (is_reward_conversation(c)) return offline_reward_engineer(spec_, mean_, sd_).complete(c, n);
        std::string last_user, last_assistant;
        for (const auto& m : c) {
            if (m.role == "user") last_user = joined_text(m);
            if (m.role == "assistant") last_assistant = joined_text(m);
        }
        reply_set r;
        const parsed_feedback fb = parse_feedback_text(last_user);
        const auto previous = parse_offline_spec(last_assistant);
        for (int k = 0; k < n; ++k) {
            std::string prose;
            std::vector<offline_feature> fs;
            if (fb.ok && !previous.empty()) fs = reflect(previous, fb, k, prose);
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
                for (int i = field.begin; i < field.end; ++i) add_index(f, i, 1.0f);
                fs.push_back(std::move(f));
                continue;
            }
            for (int i = field.begin; i < field.end; ++i) {
                const std::string base = width > 1 ? field.name + "_" + std::to_string(i - field.begin) : field.name;
                if (family == 1) {
                    offline_feature g{base + "_closeness", offline_feature::form::gaussian, {}, {}, {}};
                    add_index(g, i, 2.0f);
                    fs.push_back(std::move(g));
                    if (directional(i)) {
                        offline_feature l{base + "_along_demo", offline_feature::form::linear, {}, {}, {}};
                        add_index(l, i, 1.0f);
                        fs.push_back(std::move(l));
                    }
                } else if (family == 0) {
                    offline_feature f{base + (near_zero(i) ? "_smallness" : "_closeness"), offline_feature::form::laplace, {}, {}, {}};
                    add_index(f, i, 1.0f);
                    fs.push_back(std::move(f));
                } else {
                    offline_feature f{base + "_closeness", offline_feature::form::cauchy, {}, {}, {}};
                    add_index(f, i, 1.0f);
                    fs.push_back(std::move(f));
                }
            }
        }
        if (fs.size() > 64) fs.resize(64);
        return fs;
    }

    /// Sample k of a reflection on `previous` given the parsed feedback.
    std::vector<offline_feature> reflect(const std::vector<offline_feature>& previous, const parsed_feedback& fb, int k,
                                         std::string& prose) const {
        const int variant = k % 3;
        double wmax = 0;
        for (const auto& [n, w] : fb.weight) wmax = std::max(wmax, std::abs(w));
        std::vector<offline_feature> out;
        std::ostringstream why;
        why << "Offline feature engineer (deterministic, not a language model), reflection variant " << variant << ":\n";
        for (const auto& f : previous) {
            const double w = fb.weight.count(f.name) ? fb.weight.at(f.name) : 0.0;
            const double d = fb.demo.count(f.name) ? fb.demo.at(f.name) : 0.0;
            const double p = fb.policy.count(f.name) ? fb.policy.at(f.name) : 0.0;
            const bool tiny = wmax > 0 && std::abs(w) < 0.1 * wmax;
            const bool mismatch = std::abs(d - p) > 0.25 * (std::abs(d) + std::abs(p)) + 1e-6;
            if (tiny && previous.size() > 2) {
                why << "- " << f.name << ": weight " << w << " is near zero (tip 3): dropped.\n";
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
                    if (g.kind == offline_feature::form::cauchy) g.kind = offline_feature::form::laplace;
                    else if (g.kind == offline_feature::form::laplace) g.kind = offline_feature::form::gaussian;
                    else if (g.kind == offline_feature::form::gaussian) g.kind = offline_feature::form::cauchy;
                    why << "- " << f.name << ": demo " << d << " vs policy " << p << " (tip 2b): rewritten as "
                        << detail::form_name(g.kind) << ".\n";
                    if (g.index.size() == 1 && directional(g.index[0])) {
                        offline_feature l{f.name + "_linear", offline_feature::form::linear, {}, {}, {}};
                        add_index(l, g.index[0], 1.0f);
                        out.push_back(std::move(l));
                    }
                }
            } else {
                why << "- " << f.name << ": demo " << d << ", policy " << p << ", weight " << w << ": kept.\n";
            }
            out.push_back(std::move(g));
        }
        if (out.empty()) out = previous;
        // Names must stay unique after the additions.
        std::map<std::string, int> seen;
        for (auto& f : out)
            if (seen[f.name]++) f.name += "_" + std::to_string(seen[f.name]);
        if (out.size() > 64) out.resize(64);
        prose = why.str();
        return out;
    }

private:
    /// The demonstration holds this index away from zero (|mean| > sd): e.g. a forward velocity.
    bool directional(int i) const { return std::abs(mean_(i)) > std::max(sd_(i), 1e-3); }
    /// The demonstration keeps this index around zero.
    bool near_zero(int i) const { return !directional(i); }

    /// Centre and scale of index i for f's form: closeness forms centre on the demo mean with a
    /// scale of 2 sd (floored so a near-constant demo value still gives a usable slope); linear
    /// features centre on 0 with a scale signed like the demo mean.
    void add_index(offline_feature& f, int i, float widen) const {
        f.index.push_back(i);
        if (f.kind == offline_feature::form::linear) {
            f.center.push_back(0.0f);
            f.scale.push_back(static_cast<float>((mean_(i) < 0 ? -1.0 : 1.0) * std::max(std::abs(mean_(i)), 1e-3)));
            return;
        }
        if (f.kind == offline_feature::form::laplace) {
            // |z| grows linearly: one demo sd is the natural unit.
            const double s = std::max({sd_(i), 0.05 * (1.0 + std::abs(mean_(i))), 1e-3}) * widen;
            f.center.push_back(near_zero(i) ? 0.0f : static_cast<float>(mean_(i)));
            f.scale.push_back(static_cast<float>(s));
            return;
        }
        const double s = std::max({2.0 * sd_(i), 0.05 * (1.0 + std::abs(mean_(i))), 1e-3}) * widen;
        f.center.push_back(static_cast<float>(mean_(i)));
        f.scale.push_back(static_cast<float>(s));
    }

    task_spec spec_;
    Eigen::VectorXd mean_, sd_;
};

} // namespace elemental::vlm
