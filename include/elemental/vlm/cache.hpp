#pragma once
/// \file
/// Record and replay: every exchange with a model is stored content-addressed, so a run can be
/// audited, resumed without paying twice, and replayed exactly with no network
/// (`--vlm replay:DIR`).
///
/// The address of a request is the SHA-256 of its *canonical JSON*: the backend's
/// `request_params()` (model, temperature, max_tokens, seed), `n`, and the messages with every
/// image replaced by the SHA-256 of its PNG bytes. Keys, URLs and timeouts are not part of it,
/// so a recording made against one server replays for any other.
///
/// A recording directory (a run records into `RUN/vlm/`, see `recording_subdir`) holds
/// ```
///   backend.json              which backends answered: name, request_params, is_language_model
///   exchanges/<hash>.json     the canonical request and its replies, one per occurrence
///   images/<sha256>.png       each image sent, once
/// ```
/// Identical requests can legitimately get different replies (sampling at temperature 1), so a
/// file keeps a list: the k-th identical request of a session is answered by entry k. Replay
/// therefore reproduces a run call for call. All files are written atomically.
///
/// Replayed and cache-served calls report zero tokens and zero cost: nothing was spent on them
/// (the original usage stays in the exchange file).
///
/// Limits: occurrences are counted per session, so a *resumed* run that repeats a prompt it
/// already sent before the interruption with the very same content (only the no-reflection
/// ablation does, drafting from the same context each iteration) is answered with the first
/// recorded reply again rather than the next. Failed calls are not recorded.
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/error.hpp>
#include <elemental/vlm/backend.hpp>
#include <elemental/vlm/encoding.hpp>
#include <elemental/vlm/message.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace elemental::vlm {

/// Where a run directory keeps its recorded exchanges.
inline constexpr const char* recording_subdir = "vlm";

/// The canonical form of a request (see the file comment).
inline nlohmann::json canonical_request(const nlohmann::json& params, const conversation& c, int n) {
    nlohmann::json msgs = nlohmann::json::array();
    for (const auto& m : c) {
        nlohmann::json parts = nlohmann::json::array();
        for (const auto& p : m.content) {
            if (p.type == content_part::kind::text)
                parts.push_back({{"type", "text"}, {"text", p.text}});
            else
                parts.push_back({{"type", "image"}, {"sha256", sha256_hex(p.png)}, {"bytes", p.png.size()}, {"detail", p.detail}});
        }
        msgs.push_back({{"role", m.role}, {"content", std::move(parts)}});
    }
    return {{"format", "elemental.vlm.request/1"}, {"params", params}, {"n", n}, {"messages", std::move(msgs)}};
}

/// The content address of a canonical request. nlohmann::json keeps object keys sorted, so
/// `dump()` is canonical.
inline std::string request_hash(const nlohmann::json& canonical) { return sha256_hex(canonical.dump()); }

/// A reply set as stored.
inline nlohmann::json reply_to_json(const reply_set& r, const std::string& backend_name) {
    nlohmann::json ch = nlohmann::json::array();
    for (const auto& c : r.choices) {
        nlohmann::json one = {{"text", c.text}, {"finish_reason", c.finish_reason}};
        if (!c.usable()) {  // a faulty choice replays as the same failed sample
            one["fault"] = c.fault;
            one["fault_text"] = c.fault_text;
        }
        ch.push_back(std::move(one));
    }
    return {{"backend", backend_name},
            {"choices", std::move(ch)},
            {"usage", {{"prompt_tokens", r.used.prompt_tokens}, {"completion_tokens", r.used.completion_tokens},
                       {"cost_usd", r.used.cost_usd}, {"priced", r.used.priced}}}};
}

/// A stored reply set, served at no cost.
inline reply_set reply_from_json(const nlohmann::json& j, const std::string& where) {
    if (!j.is_object() || !j.contains("choices") || !j.at("choices").is_array())
        throw io_error("elemental.io.format", where + ": a recorded reply needs a \"choices\" list");
    reply_set r;
    for (const auto& c : j.at("choices")) {
        if (!c.is_object() || !c.contains("text") || !c.at("text").is_string())
            throw io_error("elemental.io.format", where + ": a recorded choice needs a \"text\" string");
        r.choices.push_back({c.at("text").get<std::string>(), c.value("finish_reason", ""), c.value("fault", ""),
                             c.value("fault_text", "")});
    }
    return r;
}

namespace detail {

/// The directory of a recording, and the reading and writing of its files.
class exchange_dir {
public:
    explicit exchange_dir(std::filesystem::path dir) : dir_(std::move(dir)) {}

    [[nodiscard]] const std::filesystem::path& path() const { return dir_; }
    [[nodiscard]] std::filesystem::path exchange_path(const std::string& hash) const { return dir_ / "exchanges" / (hash + ".json"); }

    /// The exchange file of `hash`, or null.
    [[nodiscard]] nlohmann::json load(const std::string& hash) const {
        const auto p = exchange_path(hash);
        if (!std::filesystem::exists(p)) return nullptr;
        nlohmann::json j = nlohmann::json::parse(read_file(p), nullptr, false);
        if (j.is_discarded() || !j.is_object() || !j.contains("replies") || !j.at("replies").is_array())
            throw io_error("elemental.io.format", p.string() + " is not a recorded exchange (corrupt or hand-edited?)");
        return j;
    }

    /// Stores `reply` as occurrence `k` of `hash`.
    void store(const std::string& hash, const nlohmann::json& canonical, std::size_t k, const nlohmann::json& reply,
               const conversation& c) const {
        for (const auto& m : c)
            for (const auto& p : m.content)
                if (p.type == content_part::kind::image) {
                    const auto ip = dir_ / "images" / (sha256_hex(p.png) + ".png");
                    if (!std::filesystem::exists(ip)) write_file_atomic(ip, p.png);
                }
        nlohmann::json j = load(hash);
        if (j.is_null()) j = {{"format", "elemental.vlm.exchange/1"}, {"hash", hash}, {"request", canonical}, {"replies", nlohmann::json::array()}};
        auto& replies = j.at("replies");
        while (replies.size() <= k) replies.push_back(nullptr);
        replies[k] = reply;
        write_file_atomic(exchange_path(hash), j.dump(1));
    }

    /// The list of backends in backend.json (empty when absent).
    [[nodiscard]] nlohmann::json backends() const {
        const auto p = dir_ / "backend.json";
        if (!std::filesystem::exists(p)) return nlohmann::json::array();
        nlohmann::json j = nlohmann::json::parse(read_file(p), nullptr, false);
        if (j.is_discarded() || !j.is_object() || !j.contains("backends") || !j.at("backends").is_array())
            throw io_error("elemental.io.format", p.string() + " is not a recording's backend list");
        return j.at("backends");
    }

    /// Adds a backend to backend.json unless an identical entry is there.
    void note_backend(const std::string& name, const nlohmann::json& params, bool language_model) const {
        nlohmann::json list = backends();
        const nlohmann::json entry = {{"name", name}, {"params", params}, {"language_model", language_model}};
        for (const auto& e : list)
            if (e == entry) return;
        list.push_back(entry);
        write_file_atomic(dir_ / "backend.json",
                          nlohmann::json{{"format", "elemental.vlm.recording/1"}, {"backends", list}}.dump(1));
    }

private:
    std::filesystem::path dir_;
};

} // namespace detail

/// Wraps any backend and records every exchange into a directory. With `reuse` (the default),
/// the k-th identical request of this session is answered from the recording when it holds an
/// entry k, so a resumed run does not pay again for replies it already has; without it, every
/// call goes to the wrapped backend.
class recording_backend : public backend {
public:
    recording_backend(std::unique_ptr<backend> inner, std::filesystem::path dir, bool reuse = true)
        : inner_(std::move(inner)), dir_(std::move(dir)), reuse_(reuse) {
        if (!inner_) throw vlm_error("elemental.vlm.bad_request", "recording_backend needs a backend to wrap");
        dir_.note_backend(inner_->name(), inner_->request_params(), inner_->is_language_model());
    }

    reply_set complete(const conversation& c, int n) override {
        const nlohmann::json canonical = canonical_request(inner_->request_params(), c, n);
        const std::string hash = request_hash(canonical);
        std::size_t k;
        {
            std::lock_guard lock(mu_);
            k = seen_[hash]++;
            if (reuse_) {
                const nlohmann::json j = dir_.load(hash);
                if (!j.is_null() && k < j.at("replies").size() && !j.at("replies")[k].is_null()) {
                    reply_set r = reply_from_json(j.at("replies")[k], dir_.exchange_path(hash).string());
                    r.request_hash = hash;
                    ++served_from_cache_;
                    return r;
                }
            }
        }
        reply_set r = inner_->complete(c, n);
        r.request_hash = hash;
        std::lock_guard lock(mu_);
        dir_.store(hash, canonical, k, reply_to_json(r, inner_->name()), c);
        return r;
    }

    [[nodiscard]] std::string name() const override { return inner_->name(); }
    [[nodiscard]] bool is_language_model() const override { return inner_->is_language_model(); }
    [[nodiscard]] nlohmann::json request_params() const override { return inner_->request_params(); }

    /// Calls answered from the recording instead of the wrapped backend.
    [[nodiscard]] int served_from_cache() const {
        std::lock_guard lock(mu_);
        return served_from_cache_;
    }
    [[nodiscard]] const std::filesystem::path& directory() const { return dir_.path(); }
    [[nodiscard]] backend& inner() { return *inner_; }

private:
    std::unique_ptr<backend> inner_;
    detail::exchange_dir dir_;
    bool reuse_;
    mutable std::mutex mu_;
    std::map<std::string, std::size_t> seen_;
    int served_from_cache_ = 0;
};

/// Serves a recording with no network. `dir` is a recording directory or a run directory
/// holding one in `vlm/`. A request that was not recorded (or asked more often than it was
/// recorded) throws `[elemental.vlm.replay_miss]` naming its hash.
class replay_backend : public backend {
public:
    explicit replay_backend(const std::filesystem::path& dir) : dir_(resolve(dir)), given_(dir) {
        backends_ = dir_.backends();
        if (backends_.empty())
            throw vlm_error("elemental.vlm.replay_dir", dir_.path().string() + "/backend.json lists no recorded backend");
        for (const auto& b : backends_) language_model_ = language_model_ || b.value("language_model", true);
    }

    reply_set complete(const conversation& c, int n) override {
        std::lock_guard lock(mu_);
        std::string first_hash;
        // A recording may hold several backends' settings (a resumed run with a changed config):
        // the request is looked up under each, in the order they were recorded.
        for (const auto& b : backends_) {
            const nlohmann::json canonical = canonical_request(b.at("params"), c, n);
            const std::string hash = request_hash(canonical);
            if (first_hash.empty()) first_hash = hash;
            const nlohmann::json j = dir_.load(hash);
            if (j.is_null()) continue;
            const std::size_t k = seen_[hash]++;
            const auto& replies = j.at("replies");
            if (k >= replies.size() || replies[k].is_null())
                throw vlm_error("elemental.vlm.replay_miss",
                                "request " + hash + " was recorded " + std::to_string(replies.size()) +
                                    " time(s) in " + dir_.path().string() + " and this is call number " +
                                    std::to_string(k + 1) + " of it; the run being replayed made fewer identical calls");
            reply_set r = reply_from_json(replies[k], dir_.exchange_path(hash).string());
            r.request_hash = hash;
            return r;
        }
        std::size_t recorded = 0;
        if (std::filesystem::exists(dir_.path() / "exchanges"))
            for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir_.path() / "exchanges")) ++recorded;
        throw vlm_error("elemental.vlm.replay_miss",
                        "request " + first_hash + " (n = " + std::to_string(n) + ") is not in the recording " +
                            dir_.path().string() + " (" + std::to_string(recorded) +
                            " recorded exchanges); the prompt, an image, the model or its settings differ from the recorded run");
    }

    /// "replay:DIR of NAME[, NAME ...]": the recording, and the backends that made it (so a
    /// summary of a replayed run still names the model that wrote its replies).
    [[nodiscard]] std::string name() const override {
        std::string of;
        for (const auto& n : recorded_backends()) of += (of.empty() ? " of " : ", ") + n;
        return "replay:" + given_.string() + of;
    }
    [[nodiscard]] bool is_language_model() const override { return language_model_; }
    /// The first recorded backend's settings, so that recording a replay reproduces its hashes.
    [[nodiscard]] nlohmann::json request_params() const override { return backends_.at(0).at("params"); }
    /// The names of the backends that made the recording.
    [[nodiscard]] std::vector<std::string> recorded_backends() const {
        std::vector<std::string> v;
        for (const auto& b : backends_) v.push_back(b.value("name", ""));
        return v;
    }

private:
    static detail::exchange_dir resolve(const std::filesystem::path& dir) {
        if (std::filesystem::exists(dir / "backend.json")) return detail::exchange_dir(dir);
        if (std::filesystem::exists(dir / recording_subdir / "backend.json")) return detail::exchange_dir(dir / recording_subdir);
        throw vlm_error("elemental.vlm.replay_dir", "no recording in " + dir.string() + " (expected " +
                                                        (dir / "backend.json").string() + " or " +
                                                        (dir / recording_subdir / "backend.json").string() + ")");
    }

    detail::exchange_dir dir_;
    std::filesystem::path given_;
    nlohmann::json backends_;
    bool language_model_ = false;
    std::mutex mu_;
    std::map<std::string, std::size_t> seen_;
};

} // namespace elemental::vlm
