#pragma once
/// \file
/// The one error hierarchy of elemental. Every message begins with a stable tag in brackets,
/// e.g. `[elemental.config.range] ppo.gamma = 1.5 is outside [0, 1]`, so tests and scripts can
/// match the tag exactly while the rest of the sentence stays free to improve.
#include <stdexcept>
#include <string>
#include <string_view>

namespace elemental {

/// Base of everything elemental throws. `tag()` is the stable id (without brackets).
class error : public std::runtime_error {
public:
    error(std::string_view tag, const std::string& what)
        : std::runtime_error(compose(tag, what)), tag_(tag) {}
    [[nodiscard]] const std::string& tag() const noexcept { return tag_; }

private:
    static std::string compose(std::string_view tag, const std::string& what) {
        std::string s;
        s.reserve(tag.size() + what.size() + 3);
        s.push_back('[');
        s.append(tag);
        s.append("] ");
        s.append(what);
        return s;
    }
    std::string tag_;
};

/// Bad configuration: unknown key, wrong type, value outside its range, unknown task.
class config_error : public error {
public:
    config_error(std::string_view tag, const std::string& what) : error(tag, what) {}
};
/// A feature/reward module did not compile.
class compile_error : public error {
public:
    compile_error(std::string_view tag, const std::string& what) : error(tag, what) {}
};
/// A shared object could not be loaded or does not export the expected descriptor.
class load_error : public error {
public:
    load_error(std::string_view tag, const std::string& what) : error(tag, what) {}
};
/// The sandboxed probe of a module failed (crash, hang, non-finite values, bad names).
class probe_error : public error {
public:
    probe_error(std::string_view tag, const std::string& what) : error(tag, what) {}
};
/// The VLM backend failed (HTTP status, malformed reply, quota, replay miss).
class vlm_error : public error {
public:
    vlm_error(std::string_view tag, const std::string& what) : error(tag, what) {}
};
/// Files: missing, truncated, wrong version or shape.
class io_error : public error {
public:
    io_error(std::string_view tag, const std::string& what) : error(tag, what) {}
};

} // namespace elemental
