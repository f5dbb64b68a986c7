#pragma once
/// \file
/// `elemental report DIR`: one self-contained HTML page for a run directory: summary, code
/// execution rate per iteration, learning curves, weights per IRL step, demo-vs-policy feature
/// values, the demonstration image beside the best policy's, the code of every candidate, and
/// the VLM's tokens and cost. Charts are inline SVG and images are data URIs: the page opens
/// with no network and no script.
#include <elemental/loop/run_dir.hpp>
#include <elemental/vlm/encoding.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

namespace elemental {

namespace detail {

inline std::string html_escape(std::string_view s) {
    std::string o;
    o.reserve(s.size());
    for (char c : s) {
        switch (c) {
        case '&': o += "&amp;"; break;
        case '<': o += "&lt;"; break;
        case '>': o += "&gt;"; break;
        case '"': o += "&quot;"; break;
        default: o += c;
        }
    }
    return o;
}

inline std::string num(double v, int prec = 3) {
    if (!std::isfinite(v)) return "n/a";
    char b[48];
    std::snprintf(b, sizeof b, "%.*g", prec, v);
    return b;
}

inline const char* palette(std::size_t i) {
    static const char* c[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};
    return c[i % 10];
}

/// A line chart of several named series (x = index) as inline SVG.
inline std::string svg_lines(const std::vector<std::pair<std::string, std::vector<double>>>& series, const std::string& title,
                             int w = 560, int h = 260) {
    double lo = INFINITY, hi = -INFINITY;
    std::size_t len = 0;
    for (const auto& [n, v] : series) {
        len = std::max(len, v.size());
        for (double x : v)
            if (std::isfinite(x)) {
                lo = std::min(lo, x);
                hi = std::max(hi, x);
            }
    }
    std::ostringstream s;
    s << "<figure><svg xmlns='http://www.w3.org/2000/svg' width='" << w << "' height='" << h << "' viewBox='0 0 " << w << " " << h
      << "' role='img'><rect width='100%' height='100%' fill='#fff' stroke='#ccc'/>";
    const int l = 50, r = 150, t = 20, b = 30;
    if (!std::isfinite(lo) || len == 0) {
        s << "<text x='" << w / 2 << "' y='" << h / 2 << "' text-anchor='middle'>no data</text></svg><figcaption>"
          << html_escape(title) << "</figcaption></figure>";
        return s.str();
    }
    if (hi - lo < 1e-12) {
        hi += 0.5;
        lo -= 0.5;
    }
    auto X = [&](std::size_t i) { return l + (len > 1 ? (w - l - r) * static_cast<double>(i) / static_cast<double>(len - 1) : 0.0); };
    auto Y = [&](double v) { return t + (h - t - b) * (1.0 - (v - lo) / (hi - lo)); };
    s << "<line x1='" << l << "' y1='" << h - b << "' x2='" << w - r << "' y2='" << h - b << "' stroke='#888'/>";
    s << "<line x1='" << l << "' y1='" << t << "' x2='" << l << "' y2='" << h - b << "' stroke='#888'/>";
    s << "<text x='" << l - 4 << "' y='" << t + 4 << "' font-size='10' text-anchor='end'>" << num(hi) << "</text>";
    s << "<text x='" << l - 4 << "' y='" << h - b << "' font-size='10' text-anchor='end'>" << num(lo) << "</text>";
    s << "<text x='" << w - r << "' y='" << h - 8 << "' font-size='10' text-anchor='end'>" << len << "</text>";
    for (std::size_t k = 0; k < series.size(); ++k) {
        const auto& [name, v] = series[k];
        std::string pts;
        for (std::size_t i = 0; i < v.size(); ++i)
            if (std::isfinite(v[i])) pts += num(X(i), 6) + "," + num(Y(v[i]), 6) + " ";
        s << "<polyline fill='none' stroke-width='2' stroke='" << palette(k) << "' points='" << pts << "'/>";
        s << "<text x='" << w - r + 8 << "' y='" << t + 12 + 14 * static_cast<int>(k) << "' font-size='11' fill='" << palette(k)
          << "'>" << html_escape(name.substr(0, 22)) << "</text>";
    }
    s << "</svg><figcaption>" << html_escape(title) << "</figcaption></figure>";
    return s.str();
}

/// Vertical bars (one per label) as inline SVG.
inline std::string svg_bars(const std::vector<std::string>& labels, const std::vector<double>& values, const std::string& title,
                            double max_value = 1.0) {
    const int w = 80 + 60 * static_cast<int>(labels.size()), h = 200, b = 30, t = 20;
    std::ostringstream s;
    s << "<figure><svg xmlns='http://www.w3.org/2000/svg' width='" << w << "' height='" << h << "'><rect width='100%' height='100%' fill='#fff' stroke='#ccc'/>";
    for (std::size_t i = 0; i < labels.size(); ++i) {
        const double v = std::isfinite(values[i]) ? std::clamp(values[i] / max_value, 0.0, 1.0) : 0.0;
        const double bh = (h - b - t) * v;
        const int x = 40 + 60 * static_cast<int>(i);
        s << "<rect x='" << x << "' y='" << num(h - b - bh, 6) << "' width='40' height='" << num(bh, 6) << "' fill='" << palette(i) << "'/>";
        s << "<text x='" << x + 20 << "' y='" << num(h - b - bh - 4, 6) << "' font-size='11' text-anchor='middle'>" << num(values[i]) << "</text>";
        s << "<text x='" << x + 20 << "' y='" << h - 10 << "' font-size='11' text-anchor='middle'>" << html_escape(labels[i]) << "</text>";
    }
    s << "</svg><figcaption>" << html_escape(title) << "</figcaption></figure>";
    return s.str();
}

inline std::string img_tag(const run_dir& d, const std::string& rel, const std::string& caption) {
    if (!d.exists(rel)) return "<figure><div class='missing'>no " + html_escape(rel) + "</div><figcaption>" + html_escape(caption) + "</figcaption></figure>";
    return "<figure><img alt='" + html_escape(caption) + "' src='data:image/png;base64," + vlm::base64_encode(d.read(rel)) +
           "'/><figcaption>" + html_escape(caption) + "</figcaption></figure>";
}

inline double jnum(const json& j) { return j.is_number() ? j.get<double>() : NAN; }

} // namespace detail

/// Renders the report of a run directory as one HTML string.
inline std::string render_report(const std::filesystem::path& dir) {
    using namespace detail;
    const run_dir d(dir);
    if (!d.exists("summary.json"))
        throw io_error("elemental.report.no_summary", dir.string() + " has no summary.json (is it a run directory, and has the run finished?)");
    const json sum = d.read_json("summary.json");
    std::ostringstream h;
    h << "<!doctype html><html><head><meta charset='utf-8'><title>elemental report: " << html_escape(sum.value("task", "")) << "</title>"
      << "<style>body{font-family:sans-serif;margin:2em;max-width:1200px}figure{display:inline-block;margin:.5em;vertical-align:top}"
         "img{max-width:520px;border:1px solid #ccc}pre{background:#f6f6f6;padding:.8em;overflow:auto;font-size:12px;max-height:420px}"
         "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#eee}"
         ".note{background:#fff3cd;padding:.6em;border:1px solid #e0c060}.missing{width:300px;height:200px;background:#eee}</style></head><body>";
    h << "<h1>elemental run: " << html_escape(sum.value("task", "?")) << "</h1>";
    const json vlm = sum.value("vlm", json::object());
    h << "<p>Method <b>" << html_escape(sum.value("method", "elemental")) << "</b>, VLM backend <b>" << html_escape(vlm.value("backend", "?"))
      << "</b>, selection <b>" << html_escape(sum.value("selection", "")) << "</b>, seed " << sum["config"].value("seed", 0) << ".</p>";
    if (vlm.contains("is_language_model") && !vlm["is_language_model"].get<bool>())
        h << "<p class='note'>The features of this run were written by the offline feature engineer: deterministic, "
             "<b>not a language model</b>. Numbers here say nothing about a VLM.</p>";
    const json best = sum.value("best", json());
    h << "<h2>Result</h2><table><tr><th>best candidate</th><th>success (eval)</th><th>episode length</th><th>reward correlation</th>"
         "<th>demo_match</th><th>demo episode length</th></tr>";
    if (best.is_object() && best.contains("eval"))
        h << "<tr><td>" << html_escape(best.value("dir", "")) << "</td><td>" << num(jnum(best["eval"]["success"])) << "</td><td>"
          << num(jnum(best["eval"]["episode_length"])) << "</td><td>" << num(jnum(best["eval"]["reward_correlation"])) << "</td><td>"
          << num(jnum(best["eval"]["demo_match"])) << "</td><td>" << num(jnum(sum.value("demo_episode_length", json()))) << "</td></tr>";
    h << "</table>";
    h << "<h2>Demonstration and learned behaviour</h2>" << img_tag(d, "demo.png", "visual demonstration")
      << img_tag(d, "policy.png", "best learned policy");

    // Code execution rate per iteration.
    std::vector<std::string> labels;
    std::vector<double> rates;
    for (const auto& it : sum.value("iterations", json::array())) {
        labels.push_back("iter " + std::to_string(it.value("iteration", 0) + 1));
        rates.push_back(jnum(it.value("code_execution_rate", json())));
    }
    h << "<h2>Code execution rate</h2>" << svg_bars(labels, rates, "usable candidates per iteration (after repairs)");

    h << "<h2>Candidates</h2>";
    for (const auto& it : sum.value("iterations", json::array()))
        for (const auto& c : it.value("candidates", json::array())) {
            const std::string cdir = c.value("dir", "");
            h << "<h3>" << html_escape(cdir) << (c.value("usable", false) ? "" : " (not usable)") << "</h3>";
            if (c.contains("eval"))
                h << "<p>success " << num(jnum(c["eval"]["success"])) << ", episode length " << num(jnum(c["eval"]["episode_length"]))
                  << ", reward correlation " << num(jnum(c["eval"]["reward_correlation"])) << ", demo_match "
                  << num(jnum(c["eval"]["demo_match"])) << "</p>";
            for (const auto& a : c.value("attempts", json::array()))
                if (!a.value("usable", false))
                    h << "<p>attempt " << a.value("attempt", 0) + 1 << ": <code>[" << html_escape(a.value("tag", "")) << "] "
                      << html_escape(a.value("diagnostic", "")) << "</code></p>";
            if (d.exists(cdir + "/irl.json")) {
                const json irl = d.read_json(cdir + "/irl.json");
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
                if (c.contains("demo_feature_means")) {
                    const auto dm = c["demo_feature_means"].get<std::vector<double>>();
                    const auto pm = c["policy_feature_means"].get<std::vector<double>>();
                    const auto th = c["weights"].get<std::vector<double>>();
                    h << "<table><tr><th>feature</th><th>demo mean</th><th>policy mean (last steps)</th><th>weight</th></tr>";
                    for (std::size_t k = 0; k < names.size() && k < dm.size() && k < pm.size(); ++k)
                        h << "<tr><td style='text-align:left'>" << html_escape(names[k]) << "</td><td>" << num(dm[k]) << "</td><td>"
                          << num(pm[k]) << "</td><td>" << num(th[k]) << "</td></tr>";
                    h << "</table>";
                }
            }
            // The source of the last attempt.
            for (int a = 10; a >= 0; --a) {
                const std::string src = cdir + "/attempt_" + std::to_string(a) + "/source.cpp";
                if (d.exists(src)) {
                    h << "<details><summary>feature code (attempt " << a + 1 << ")</summary><pre>" << html_escape(d.read(src)) << "</pre></details>";
                    break;
                }
            }
        }
    h << "<h2>VLM usage</h2><table><tr><th>calls</th><th>prompt tokens</th><th>completion tokens</th><th>estimated cost (USD)</th></tr><tr><td>"
      << vlm.value("calls", 0) << "</td><td>" << vlm.value("prompt_tokens", 0) << "</td><td>" << vlm.value("completion_tokens", 0)
      << "</td><td>" << num(jnum(vlm.value("cost_usd", json(0.0))), 4) << "</td></tr></table>";
    h << "</body></html>\n";
    return h.str();
}

} // namespace elemental
