#pragma once
/// \file
/// One source for a config's keys: a table of fields, each with its key, range or choices, help
/// text and (optionally) the command-line option that overrides it. The same table reads a JSON
/// section (with the range checks and the unknown-key error of `config_reader`), writes it
/// back, and lists the options a command line offers, so a key is written once.
///
///   static const auto& fields() {
///       static const config_fields<my_config> f{
///           number_field<my_config>("iterations", &my_config::iterations, 1, 100, "Reflection iterations", "iterations"),
///           flag_field<my_config>("reflection", &my_config::reflection, "...", "no-reflection", /*negate=*/true)};
///       return f;
///   }
#include <elemental/util/config.hpp>
#include <elemental/util/error.hpp>

#include <functional>
#include <set>
#include <string>
#include <vector>

namespace elemental {

/// One field of config C.
template <class C>
struct config_field {
    std::string key;
    std::string help;
    /// Command-line option that overrides it, without dashes ("" = none).
    std::string option;
    /// The option is a flag; `negate`: the flag sets the field to false ("--no-reflection").
    bool is_flag = false, negate = false;
    /// A string field's allowed values (empty: any).
    std::set<std::string> choices;
    std::function<void(config_reader&, C&)> read;
    std::function<void(const C&, json&)> write;
    /// The option's text as the JSON value that `read` then checks (numbers stay numbers).
    std::function<json(const std::string&)> from_text;
};

namespace config_fields_detail {
inline json number_text(const std::string& key, const std::string& text) {
    const json v = json::parse(text, nullptr, false);
    if (v.is_discarded() || !v.is_number())
        throw config_error("elemental.config.type", "--" + key + " \"" + text + "\" must be a number");
    return v;
}
} // namespace config_fields_detail

/// A number member (`T C::*`) or any number reached through `get` (nested members).
template <class C, class T, class Get>
config_field<C> number_field_at(std::string key, Get get, T lo, T hi, std::string help, std::string option = "") {
    config_field<C> f;
    f.key = key;
    f.help = std::move(help);
    f.option = std::move(option);
    f.read = [key, get, lo, hi](config_reader& r, C& c) {
        T& v = get(c);
        v = r.number<T>(key, v, lo, hi);
    };
    f.write = [key, get](const C& c, json& j) { j[key] = get(const_cast<C&>(c)); };
    f.from_text = [opt = f.option](const std::string& t) { return config_fields_detail::number_text(opt, t); };
    return f;
}
template <class C, class T>
config_field<C> number_field(std::string key, T C::*member, T lo, T hi, std::string help, std::string option = "") {
    return number_field_at<C, T>(std::move(key), [member](C& c) -> T& { return c.*member; }, lo, hi, std::move(help),
                                 std::move(option));
}

template <class C, class Get>
config_field<C> bool_field_at(std::string key, Get get, std::string help, std::string option = "", bool negate = false) {
    config_field<C> f;
    f.key = key;
    f.help = std::move(help);
    f.option = std::move(option);
    f.is_flag = true;
    f.negate = negate;
    f.read = [key, get](config_reader& r, C& c) {
        bool& v = get(c);
        v = r.boolean(key, v);
    };
    f.write = [key, get](const C& c, json& j) { j[key] = get(const_cast<C&>(c)); };
    f.from_text = [negate](const std::string&) { return json(!negate); };
    return f;
}
template <class C>
config_field<C> bool_field(std::string key, bool C::*member, std::string help, std::string option = "", bool negate = false) {
    return bool_field_at<C>(std::move(key), [member](C& c) -> bool& { return c.*member; }, std::move(help), std::move(option),
                            negate);
}

template <class C>
config_field<C> string_field(std::string key, std::string C::*member, std::set<std::string> choices, std::string help,
                             std::string option = "") {
    config_field<C> f;
    f.key = key;
    f.help = std::move(help);
    f.option = std::move(option);
    f.choices = choices;
    f.read = [key, member, choices](config_reader& r, C& c) { c.*member = r.string(key, c.*member, choices); };
    f.write = [key, member](const C& c, json& j) { j[key] = c.*member; };
    f.from_text = [](const std::string& t) { return json(t); };
    return f;
}

/// The table of a config's fields.
template <class C>
class config_fields {
public:
    config_fields(std::initializer_list<config_field<C>> fields) : fields_(fields) {}

    /// Reads section `path` of a config: defaults from C{}, every key range-checked, any key not
    /// in the table an `[elemental.config.unknown_key]` error.
    [[nodiscard]] C read(const json& j, const std::string& path, C c = C{}) const {
        config_reader r(j, path);
        for (const auto& f : fields_) f.read(r, c);
        r.finish();
        return c;
    }
    [[nodiscard]] json write(const C& c) const {
        json j = json::object();
        for (const auto& f : fields_) f.write(c, j);
        return j;
    }
    [[nodiscard]] const std::vector<config_field<C>>& fields() const { return fields_; }

private:
    std::vector<config_field<C>> fields_;
};

} // namespace elemental
