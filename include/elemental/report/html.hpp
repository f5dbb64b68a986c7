#pragma once
/// \file
/// `elemental report DIR`: one self-contained HTML page for a run directory: summary, code
/// execution rate per iteration, learning curves, weights per IRL step, demo-vs-policy feature
/// values, the demonstration image beside the best policy's, the code of every candidate, and
/// the VLM's tokens and cost. Charts are inline SVG and images are data URIs: the page opens
/// with no network and no script.
#include <elemental/loop/protocol.hpp>
#include <elemental/report/html_parts.hpp>
#include <elemental/run/summary.hpp>
#include <elemental/util/run_dir.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

namespace elemental {


namespace report_detail {

/// One candidate's section: result, failed attempts, learning curve, weights, feature values, code.
inline void render_candidate(std::ostringstream& h, const run_dir& d, const candidate_result& c) {
    h << "<h3>" << html_escape(c.dir) << (c.usable ? "" : " (not usable)") << "</h3>";
    if (c.eval)
        h << "<p>success " << num(c.eval->success) << ", episode length " << num(c.eval->episode_length) << ", reward correlation "
          << num(c.eval->reward_correlation) << ", demo_match " << num(c.eval->demo_match.value_or(NAN)) << "</p>";
    if (c.runtime_error) h << "<p>failed at run time: <code>" << html_escape(*c.runtime_error) << "</code></p>";
    for (const auto& a : c.attempts)
        if (!a.usable)
            h << "<p>attempt " << a.attempt << ": <code>[" << html_escape(a.tag) << "] " << html_escape(a.diagnostic) << "</code></p>";
    if (d.exists(c.dir + "/irl.json")) {
        const json irl = d.read_json(c.dir + "/irl.json");
        const auto names = irl.value("names", std::vector<std::string>{});
        std::vector<std::pair<std::string, std::vector<double>>> w(names.size()), curve(1);
        curve[0].first = "success per epoch";
        for (std::size_t k = 0; k < names.size(); ++k) w[k].first = names[k];
        for (const auto& step : irl.value("history", json::array())) {
            const auto th = step.value("theta", std::vector<double>{});
            for (std::size_t k = 0; k < names.size() && k < th.size(); ++k) w[k].second.push_back(th[k]);
            for (const auto& v : step.value("epoch_success", json::array())) curve[0].second.push_back(jnum(v));
        }
        h << svg_lines(curve, "learning curve (task success per PPO epoch, across IRL steps)")
          << svg_lines(w, "reward weights theta after each IRL step");
        if (c.demo_feature_means && c.policy_feature_means && c.weights) {
            h << "<table><tr><th>feature</th><th>demo mean</th><th>policy mean (last steps)</th><th>weight</th></tr>";
            for (std::size_t k = 0; k < names.size() && static_cast<Eigen::Index>(k) < c.demo_feature_means->size() &&
                                    static_cast<Eigen::Index>(k) < c.policy_feature_means->size();
                 ++k) {
                const auto i = static_cast<Eigen::Index>(k);
                h << "<tr><td style='text-align:left'>" << html_escape(names[k]) << "</td><td>" << num((*c.demo_feature_means)(i))
                  << "</td><td>" << num((*c.policy_feature_means)(i)) << "</td><td>" << num((*c.weights)(i)) << "</td></tr>";
            }
            h << "</table>";
        }
    } else if (d.exists(c.dir + "/training.json")) {
        const json tr = d.read_json(c.dir + "/training.json");
        std::vector<std::pair<std::string, std::vector<double>>> curve(1);
        curve[0].first = "success per epoch";
        for (const auto& v : tr.value("epoch_success", json::array())) curve[0].second.push_back(jnum(v));
        h << svg_lines(curve, "learning curve (task success per PPO epoch)");
    }
    // The source of the last attempt.
    for (int a = static_cast<int>(c.attempts.size()); a >= 0; --a) {
        const std::string src = c.dir + "/attempt_" + std::to_string(a) + "/source.cpp";
        if (d.exists(src)) {
            h << "<details><summary>code (attempt_" << a << ")</summary><pre>" << html_escape(d.read(src)) << "</pre></details>";
            break;
        }
    }
}

/// Feature names of `c` as a comma-separated list ("(none)" when it has none).
inline std::string feature_list(const std::vector<std::string>& names) {
    std::string out;
    for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
    return out.empty() ? "(none)" : out;
}

/// A person's note, beside the iteration it shaped: the note, the candidate its reflection read,
/// and how each new candidate's features differ from that one's.
inline void render_note(std::ostringstream& h, const iteration_result& it, const iteration_result* before) {
    h << "<div class='note'><b>A person's note went into the reflection of " << html_escape(unit_name(it.iteration)) << "</b> ("
      << html_escape(unit_name(it.iteration)) << "/note.md)<pre>" << html_escape(it.note) << "</pre>";
    const candidate_result* from = nullptr;
    if (before && before->best_sample >= 0 && static_cast<std::size_t>(before->best_sample) < before->candidates.size())
        from = &before->candidates[static_cast<std::size_t>(before->best_sample)];
    if (from && from->features) {
        h << "<p>It reflected on " << html_escape(from->dir) << ", features: " << html_escape(feature_list(*from->features)) << ".</p><ul>";
        for (const auto& c : it.candidates) {
            if (!c.features) {
                h << "<li>" << html_escape(c.dir) << ": no features (not usable)</li>";
                continue;
            }
            std::vector<std::string> gone, added;
            for (const auto& n : *from->features)
                if (std::find(c.features->begin(), c.features->end(), n) == c.features->end()) gone.push_back(n);
            for (const auto& n : *c.features)
                if (std::find(from->features->begin(), from->features->end(), n) == from->features->end()) added.push_back(n);
            h << "<li>" << html_escape(c.dir) << ": features " << html_escape(feature_list(*c.features)) << "; left out: "
              << html_escape(feature_list(gone)) << "; new: " << html_escape(feature_list(added)) << "</li>";
        }
        h << "</ul>";
    }
    h << "</div>";
}

} // namespace report_detail

/// Renders the report of a run directory as one HTML string (read through its typed summary).
inline std::string render_report(const std::filesystem::path& dir) {
    using namespace report_detail;
    const run_dir d(dir);
    const run_summary sum = run_summary::load(d);
    std::ostringstream h;
    h << "<!doctype html><html><head><meta charset='utf-8'><title>elemental report: " << html_escape(sum.task) << "</title>"
      << "<style>body{font-family:sans-serif;margin:2em;max-width:1200px}figure{display:inline-block;margin:.5em;vertical-align:top}"
         "img{max-width:520px;border:1px solid #ccc}pre{background:#f6f6f6;padding:.8em;overflow:auto;font-size:12px;max-height:420px}"
         "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#eee}"
         ".note{background:#fff3cd;padding:.6em;border:1px solid #e0c060}.missing{width:300px;height:200px;background:#eee}</style></head><body>";
    h << "<h1>elemental run: " << html_escape(sum.task) << (sum.variant != "original" ? " (" + html_escape(sum.variant) + ")" : "")
      << "</h1>";
    h << "<p>Method <b>" << html_escape(sum.method) << "</b>, VLM backend <b>" << html_escape(sum.vlm.backend) << "</b>";
    if (sum.selection) h << ", selection <b>" << html_escape(*sum.selection) << "</b>";
    h << ", seed " << sum.seed << ", demo input " << html_escape(sum.demo_input) << ".</p>";
    h << "<p class='note'>" << origin_subject(sum) << " written by: " << html_escape(features_origin(sum))
      << ".</p>";
    h << "<h2>Result</h2><table><tr><th>best candidate</th><th>" << html_escape(sum.success_name)
      << " (eval)</th><th>episode length</th><th>reward correlation</th><th>demo_match</th><th>demo " << html_escape(sum.success_name)
      << "</th><th>demo episode length</th><th>env steps</th><th>wall time (s)</th></tr>";
    if (sum.best && sum.best->eval) {
        const eval_result& e = *sum.best->eval;
        h << "<tr><td>" << html_escape(sum.best->dir) << "</td><td>" << num(e.success) << "</td><td>" << num(e.episode_length)
          << "</td><td>" << num(e.reward_correlation) << "</td><td>" << num(e.demo_match.value_or(NAN)) << "</td><td>"
          << num(sum.demo_success) << "</td><td>" << num(sum.demo_episode_length) << "</td><td>" << sum.env_steps << "</td><td>"
          << num(sum.wall_seconds, 1) << "</td></tr>";
    } else if (sum.best && sum.best->train_final_episode_length) {
        // A policy without evaluation rollouts (`elemental train`): the final 100 training steps.
        h << "<tr><td>" << html_escape(sum.best->dir) << "</td><td colspan='8' style='text-align:left'>final 100 training steps: "
          << html_escape(sum.success_name) << " " << num(sum.best->train_final_success.value_or(NAN)) << ", episode length "
          << num(*sum.best->train_final_episode_length) << "; " << sum.env_steps << " env steps in " << num(sum.wall_seconds, 1)
          << " s (no evaluation rollouts: elemental eval --policy " << html_escape((dir / "policy.json").string()) << ")</td></tr>";
    } else {
        h << "<tr><td colspan='9' style='text-align:left'>no usable candidate</td></tr>";
    }
    h << "</table>";
    h << "<h2>Demonstration and learned behaviour</h2>" << img_tag(d, "demo.png", "visual demonstration")
      << img_tag(d, "policy.png", "best learned policy");
    if (sum.epoch_success) {
        std::vector<std::pair<std::string, std::vector<double>>> curve{{"success per epoch", *sum.epoch_success}};
        h << svg_lines(curve, "learning curve (task success per PPO epoch)");
    }

    // Code execution rate per iteration.
    if (sum.iterations) {
        std::vector<std::string> labels;
        std::vector<double> rates;
        for (const auto& it : *sum.iterations) {
            labels.push_back(unit_name(it.iteration));
            rates.push_back(it.code_execution_rate);
        }
        h << "<h2>Code execution rate</h2>" << svg_bars(labels, rates, "usable candidates per iteration (after repairs)");
        h << "<h2>Candidates</h2>";
        const std::vector<iteration_result>& its = *sum.iterations;
        for (std::size_t i = 0; i < its.size(); ++i) {
            if (!its[i].note.empty()) render_note(h, its[i], i > 0 ? &its[i - 1] : nullptr);
            for (const auto& c : its[i].candidates) render_candidate(h, d, c);
        }
    }
    h << "<h2>VLM usage</h2><table><tr><th>calls</th><th>prompt tokens</th><th>completion tokens</th><th>estimated cost (USD)</th></tr><tr><td>"
      << sum.vlm.calls() << "</td><td>" << sum.vlm.total_long("prompt_tokens") << "</td><td>" << sum.vlm.total_long("completion_tokens")
      << "</td><td>" << num(sum.vlm.cost_usd(), 4) << "</td></tr></table>";
    h << "</body></html>\n";
    return h.str();
}

} // namespace elemental
