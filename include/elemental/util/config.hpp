#pragma once
/// \file
/// Reading configuration from JSON with the reference value as default and a range check that
/// names the offending key and value. Unknown keys are errors (a typo must not silently fall
/// back to a default).
#include <elemental/util/error.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

namespace elemental {

using json = nlohmann::json;

/// Reads a JSON file; a missing or malformed file is an error naming the file and the parser's
/// position.
inline json read_json_file(const std::filesystem::path& path) {
    std::ifstream in(path);
    if (!in) throw io_error("elemental.io.missing", "cannot open " + path.string());
    try {
        return json::parse(in);
    } catch (const json::parse_error& e) {
        throw config_error("elemental.config.json",
                           path.string() + " is not valid JSON: " + std::string(e.what()));
    }
}

/// A view of one JSON object at a dotted path ("ppo", "task.reward") that hands out typed,
/// range-checked values and remembers which keys were read, so `finish()` can reject the rest.
class config_reader {
public:
    config_reader(const json& j, std::string path) : j_(j), path_(std::move(path)) {
        if (!j_.is_null() && !j_.is_object())
            throw config_error("elemental.config.type", where("") + " must be a JSON object");
    }

    /// A number in [lo, hi]; `def` when the key is absent.
    template <class T>
    T number(const std::string& key, T def, T lo, T hi) {
        seen_.insert(key);
        if (j_.is_null() || !j_.contains(key)) return def;
        const json& v = j_.at(key);
        if (!v.is_number() || (std::is_integral_v<T> && !v.is_number_integer()))
            throw config_error("elemental.config.type",
                               where(key) + " = " + v.dump() + " must be " +
                                   (std::is_integral_v<T> ? "an integer" : "a number"));
        const double x = v.get<double>();
        if (!(x >= static_cast<double>(lo) && x <= static_cast<double>(hi))) {
            std::ostringstream s;
            s << where(key) << " = " << v.dump() << " is outside [" << lo << ", " << hi << "]";
            throw config_error("elemental.config.range", s.str());
        }
        return v.get<T>();
    }

    bool boolean(const std::string& key, bool def) {
        seen_.insert(key);
        if (j_.is_null() || !j_.contains(key)) return def;
        const json& v = j_.at(key);
        if (!v.is_boolean())
            throw config_error("elemental.config.type", where(key) + " = " + v.dump() + " must be true or false");
        return v.get<bool>();
    }

    std::string string(const std::string& key, const std::string& def,
                       const std::set<std::string>& allowed = {}) {
        seen_.insert(key);
        if (j_.is_null() || !j_.contains(key)) return def;
        const json& v = j_.at(key);
        if (!v.is_string())
            throw config_error("elemental.config.type", where(key) + " = " + v.dump() + " must be a string");
        auto s = v.get<std::string>();
        if (!allowed.empty() && !allowed.count(s)) {
            std::string list;
            for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
            throw config_error("elemental.config.choice",
                               where(key) + " = \"" + s + "\" is not one of: " + list);
        }
        return s;
    }

    /// A list of positive integers (layer sizes) with each element in [lo, hi].
    std::vector<int> int_list(const std::string& key, std::vector<int> def, int lo, int hi) {
        seen_.insert(key);
        if (j_.is_null() || !j_.contains(key)) return def;
        const json& v = j_.at(key);
        if (!v.is_array())
            throw config_error("elemental.config.type", where(key) + " = " + v.dump() + " must be a list");
        std::vector<int> out;
        for (const auto& e : v) {
            if (!e.is_number_integer() || e.get<long long>() < lo || e.get<long long>() > hi)
                throw config_error("elemental.config.range",
                                   where(key) + " element " + e.dump() + " must be an integer in [" +
                                       std::to_string(lo) + ", " + std::to_string(hi) + "]");
            out.push_back(e.get<int>());
        }
        return out;
    }

    /// A nested object (may be absent: an empty reader then yields every default).
    [[nodiscard]] config_reader child(const std::string& key) {
        seen_.insert(key);
        static const json null_json;
        if (j_.is_null() || !j_.contains(key)) return {null_json, join(key)};
        return {j_.at(key), join(key)};
    }

    /// Throws on any key that no accessor asked for.
    void finish() const {
        if (!j_.is_object()) return;
        for (auto it = j_.begin(); it != j_.end(); ++it)
            if (!seen_.count(it.key()))
                throw config_error("elemental.config.unknown_key",
                                   where(it.key()) + " is not a known setting");
    }

    [[nodiscard]] const std::string& path() const { return path_; }

private:
    std::string join(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
    std::string where(const std::string& key) const { return key.empty() ? path_ : join(key); }

    const json& j_;
    std::string path_;
    std::set<std::string> seen_;
};

} // namespace elemental
