#pragma once
/// \file
/// The pieces the report's pages share: HTML escaping, numbers, inline SVG charts and images as
/// data URIs (no script, no network).
#include <elemental/util/base64.hpp>
#include <elemental/util/run_dir.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace elemental {

namespace report_detail {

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
    return "<figure><img alt='" + html_escape(caption) + "' src='data:image/png;base64," + base64_encode(d.read(rel)) +
           "'/><figcaption>" + html_escape(caption) + "</figcaption></figure>";
}

inline double jnum(const json& j) { return j.is_number() ? j.get<double>() : NAN; }

} // namespace report_detail

} // namespace elemental
