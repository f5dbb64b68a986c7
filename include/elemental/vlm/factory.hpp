#pragma once
/// \file
/// `--vlm SPEC` -> a backend. SPEC is `NAME` or `NAME:ARG`:
///
/// | spec            | backend |
/// |-----------------|---------|
/// | `openai`        | openai_backend from the `openai` object of the `vlm` config and the environment |
/// | `openai:MODEL`  | the same with the model overridden (`openai:gpt-4o-mini`, `openai:qwen2.5vl:7b`) |
/// | `replay:DIR`    | replay_backend over a recording or a run directory |
/// | anything else   | whatever was registered under NAME (the offline engineer registers "offline") |
///
/// Other backends plug in without touching this file: register a maker under a name, once,
/// before the command line is parsed, e.g. from the backend's own header:
/// ```cpp
/// inline const bool offline_registered = elemental::vlm::backend_registry::global().add(
///     "offline", [](const std::string& arg, const nlohmann::json& cfg) { return std::make_unique<offline_backend>(cfg); },
///     "deterministic feature engineer, not a language model");
/// ```
/// The factory does not record: the loop wraps what it gets in a `recording_backend` over
/// `RUN/vlm/` (cache.hpp).
#include <elemental/util/error.hpp>
#include <elemental/vlm/backend.hpp>
#include <elemental/vlm/cache.hpp>
#include <elemental/vlm/openai.hpp>

#include <nlohmann/json.hpp>

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace elemental::vlm {

/// Builds a backend from the ARG of `NAME:ARG` (empty when absent) and the `vlm` config object.
using backend_maker = std::function<std::unique_ptr<backend>(const std::string& arg, const nlohmann::json& cfg)>;

/// Name -> maker. `global()` starts with "openai" and "replay". Thread-safe.
class backend_registry {
public:
    /// The process-wide registry (a function-local static, so registering from another header's
    /// static initialiser is safe).
    static backend_registry& global() {
        static backend_registry r = with_builtins();
        return r;
    }

    /// A registry with only "openai" and "replay" (tests build their own from this).
    static backend_registry with_builtins() {
        backend_registry r;
        r.add("openai", [](const std::string& arg, const nlohmann::json& cfg) -> std::unique_ptr<backend> {
            const nlohmann::json section = cfg.is_object() && cfg.contains("openai") ? cfg.at("openai") : nlohmann::json();
            openai_options o = openai_options::from_config(section);
            if (!arg.empty()) o.model = arg;
            return std::make_unique<openai_backend>(std::move(o));
        }, "an OpenAI-compatible server (OPENAI_BASE_URL, OPENAI_API_KEY); openai:MODEL overrides the model");
        r.add("replay", [](const std::string& arg, const nlohmann::json&) -> std::unique_ptr<backend> {
            if (arg.empty())
                throw config_error("elemental.config.vlm", "--vlm replay needs a directory: --vlm replay:RUN_DIR");
            return std::make_unique<replay_backend>(arg);
        }, "the recorded exchanges of a run, no network: replay:RUN_DIR");
        return r;
    }

    backend_registry() = default;
    backend_registry(const backend_registry& o) : makers_(o.snapshot()) {}
    backend_registry& operator=(const backend_registry& o) {
        if (this != &o) {
            auto m = o.snapshot();
            std::lock_guard lock(mu_);
            makers_ = std::move(m);
        }
        return *this;
    }

    /// Registers (or replaces) `name`. Returns true, so it can initialise a static.
    bool add(const std::string& name, backend_maker make, std::string help = {}) {
        if (name.empty() || name.find(':') != std::string::npos)
            throw config_error("elemental.config.vlm", "backend name \"" + name + "\" must be non-empty and without ':'");
        std::lock_guard lock(mu_);
        makers_[name] = entry{std::move(make), std::move(help)};
        return true;
    }

    [[nodiscard]] bool has(const std::string& name) const {
        std::lock_guard lock(mu_);
        return makers_.count(name) > 0;
    }

    /// Registered names with their one-line help, for `--help`.
    [[nodiscard]] std::vector<std::pair<std::string, std::string>> list() const {
        std::lock_guard lock(mu_);
        std::vector<std::pair<std::string, std::string>> v;
        for (const auto& [k, e] : makers_) v.emplace_back(k, e.help);
        return v;
    }

    /// The backend for `spec`; an unknown name is a config error listing the known ones.
    [[nodiscard]] std::unique_ptr<backend> make(const std::string& spec, const nlohmann::json& cfg) const {
        const auto colon = spec.find(':');
        const std::string name = spec.substr(0, colon);
        const std::string arg = colon == std::string::npos ? std::string() : spec.substr(colon + 1);
        backend_maker make;
        {
            std::lock_guard lock(mu_);
            if (auto it = makers_.find(name); it != makers_.end()) make = it->second.make;
        }
        if (!make) {
            std::string known;
            for (const auto& [k, h] : list()) known += (known.empty() ? "" : ", ") + k;
            throw config_error("elemental.config.vlm", "--vlm " + spec + ": no backend called \"" + name +
                                                           "\" in this program (known: " + known + ")");
        }
        auto b = make(arg, cfg);
        if (!b) throw config_error("elemental.config.vlm", "--vlm " + spec + ": the registered maker returned no backend");
        return b;
    }

private:
    struct entry {
        backend_maker make;
        std::string help;
    };
    std::map<std::string, entry> snapshot() const {
        std::lock_guard lock(mu_);
        return makers_;
    }
    mutable std::mutex mu_;
    std::map<std::string, entry> makers_;
};

/// The backend for `--vlm SPEC`; `cfg` is the run config's `vlm` object (may be null).
inline std::unique_ptr<backend> make_backend(const std::string& spec, const nlohmann::json& cfg,
                                             const backend_registry& registry = backend_registry::global()) {
    return registry.make(spec, cfg);
}

} // namespace elemental::vlm
