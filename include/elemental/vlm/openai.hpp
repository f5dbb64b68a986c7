#pragma once
/// \file
/// The `openai` backend: any OpenAI-compatible `POST {base_url}/chat/completions` endpoint over
/// libcurl — OpenAI itself (default model gpt-4o, the paper's), vLLM, Ollama, llama.cpp's
/// server, LM Studio. This is the only header of elemental that includes curl; link
/// `elemental::vlm`.
///
/// Behaviour, in the order a call meets it:
/// - Images go as `image_url` parts holding `data:image/png;base64,...` URIs with their `detail`;
///   text-only messages go as plain strings (the form every server accepts).
/// - `n > 1` is sent as `n`. A server that refuses it (llama.cpp answers 500, others 400/422) is
///   asked again with single-sample requests; a server that ignores it (Ollama returns one
///   choice) is asked again until n choices are in. Either way the backend remembers and sends
///   single requests from then on. Sequential requests use seed, seed+1, ... when a seed is set,
///   so a seeded server does not return the same sample n times.
/// - Faults: see retry.hpp for what is retried and how long it waits; every failure is a
///   `vlm_error` tagged `[elemental.vlm.<what>]` with the HTTP status and the server's own
///   message: `http_<status>`, `quota`, `timeout`, `transport`, `tls`, `malformed_reply`,
///   `server_error`, `reply_too_large`, `no_key`, `bad_request`, `bad_image`. A 2xx reply that
///   is not JSON (HTML excepted: a wrong base_url) or carries an error object is retried like a
///   5xx, since asking again may mend it.
/// - A *choice* that holds no usable reply fails only its sample: no choices at all
///   (`"choices": []`, one failed sample per sample asked for), empty content, the content
///   filter, a cut-off at max_tokens (`finish_reason: length`), a refusal, a choice without a
///   message. It is returned with `completion::fault` set (message.hpp, `choice_faults`), beside
///   the usable choices of the same call; the loop re-prompts it within its repairs.
/// - The key: sent only in the Authorization header; never put in a name, log line, error, run
///   directory or recorded exchange. Every message that leaves this file passes `redact()`,
///   which also removes the key when a server echoes it back.
/// - TLS peers are verified (curl's defaults; `ca_bundle` to add a private CA); redirects are not
///   followed (a redirected POST would carry the key to another host); proxies come from the
///   environment as curl reads them (`https_proxy`, `no_proxy` ...), except that loopback
///   addresses are always reached directly.
#include <elemental/util/config.hpp>
#include <elemental/util/error.hpp>
#include <elemental/vlm/accounting.hpp>
#include <elemental/vlm/backend.hpp>
#include <elemental/vlm/encoding.hpp>
#include <elemental/vlm/message.hpp>
#include <elemental/vlm/retry.hpp>

#include <curl/curl.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cstdlib>
#include <ctime>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>

namespace elemental::vlm {

/// Looks up an environment variable (injectable for tests).
using env_lookup = std::function<std::optional<std::string>(const std::string&)>;

/// The process environment.
inline std::optional<std::string> process_env(const std::string& name) {
    if (const char* v = std::getenv(name.c_str()); v && *v) return std::string(v);
    return std::nullopt;
}

/// Receives one log line (already redacted).
using log_fn = std::function<void(const std::string&)>;

/// Settings of the openai backend. `from_config` reads them from the `vlm.openai` section of a
/// run config and the environment; every field has the reference default.
struct openai_options {
    /// Endpoint base: `{base_url}/chat/completions` is posted to. Config `base_url`, else
    /// `OPENAI_BASE_URL`, else OpenAI's.
    std::string base_url = "https://api.openai.com/v1";
    /// The key, sent as `Authorization: Bearer`. Read from the environment variable named by
    /// `api_key_env` (default `OPENAI_API_KEY`), never from a config file: configs are copied into
    /// run directories. Empty: no Authorization header (local servers need none).
    std::string api_key;
    std::string api_key_env = "OPENAI_API_KEY";
    std::string model = "gpt-4o";
    double temperature = 1.0;               ///< Eureka's and our default for sampling n candidates
    int max_tokens = 4096;                  ///< 0: do not send a limit
    bool use_max_completion_tokens = false; ///< send `max_completion_tokens` (o-series models need it)
    std::optional<std::int64_t> seed;       ///< sent as `seed` when set (best effort on most servers)
    double connect_timeout_s = 10;
    double total_timeout_s = 300;           ///< one request, upload to last byte of the reply
    retry_options retry;
    price_table prices = price_table::openai_defaults();
    std::string ca_bundle;                  ///< extra CA file (self-signed local servers); empty: system store
    std::size_t max_reply_bytes = 64u << 20;
    sleep_fn sleep = real_sleep;            ///< every retry wait goes through this
    log_fn log;                             ///< empty: lines go to stderr as "elemental: [vlm] ..."

    /// Reads `j` (the `vlm.openai` object; null for all defaults) and the environment. Unknown
    /// keys and a key written into the config are errors.
    static openai_options from_config(const nlohmann::json& j, const env_lookup& env = process_env) {
        openai_options o;
        nlohmann::json copy = j.is_null() ? nlohmann::json::object() : j;
        if (copy.is_object() && copy.contains("api_key"))
            throw config_error("elemental.config.secret",
                               "vlm.openai.api_key: keys do not belong in config files (they are copied into run "
                               "directories); export OPENAI_API_KEY, or name another variable with vlm.openai.api_key_env");
        std::optional<std::int64_t> seed;
        bool seed_null = copy.is_object() && copy.contains("seed") && copy.at("seed").is_null();
        if (seed_null) copy.erase("seed");
        config_reader r(copy, "vlm.openai");
        o.api_key_env = r.string("api_key_env", o.api_key_env);
        const std::string env_base = env("OPENAI_BASE_URL").value_or(o.base_url);
        o.base_url = r.string("base_url", env_base);
        o.model = r.string("model", o.model);
        o.temperature = r.number<double>("temperature", o.temperature, 0.0, 2.0);
        o.max_tokens = r.number<int>("max_tokens", o.max_tokens, 0, 1 << 24);
        o.use_max_completion_tokens = r.boolean("use_max_completion_tokens", o.use_max_completion_tokens);
        if (copy.is_object() && copy.contains("seed"))
            o.seed = r.number<std::int64_t>("seed", 0, 0, std::int64_t(1) << 53);
        o.connect_timeout_s = r.number<double>("connect_timeout_s", o.connect_timeout_s, 0.05, 600.0);
        o.total_timeout_s = r.number<double>("total_timeout_s", o.total_timeout_s, 0.05, 86400.0);
        o.retry.max_attempts = r.number<int>("max_attempts", o.retry.max_attempts, 1, 100);
        o.retry.initial_backoff_s = r.number<double>("initial_backoff_s", o.retry.initial_backoff_s, 0.0, 600.0);
        o.retry.max_backoff_s = r.number<double>("max_backoff_s", o.retry.max_backoff_s, 0.0, 3600.0);
        o.retry.max_total_wait_s = r.number<double>("max_total_wait_s", o.retry.max_total_wait_s, 0.0, 86400.0);
        o.ca_bundle = r.string("ca_bundle", o.ca_bundle);
        o.max_reply_bytes = static_cast<std::size_t>(r.number<double>("max_reply_mb", 64.0, 0.001, 4096.0) * (1 << 20));
        if (copy.is_object() && copy.contains("prices")) o.prices.merge(copy.at("prices"));
        (void)r.child("prices");
        r.finish();
        o.api_key = env(o.api_key_env).value_or("");
        return o;
    }
};

namespace detail {

inline void curl_global_once() {
    static std::once_flag once;
    std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}

/// The base URL without user:password@ and without trailing slashes (for names and messages).
inline std::string display_url(std::string url) {
    while (!url.empty() && url.back() == '/') url.pop_back();
    if (auto scheme = url.find("://"); scheme != std::string::npos) {
        const auto host_start = scheme + 3;
        const auto path = url.find('/', host_start);
        const auto at = url.rfind('@', path == std::string::npos ? url.size() : path);
        if (at != std::string::npos && at >= host_start) url.erase(host_start, at + 1 - host_start);
    }
    return url;
}

/// The host of a URL, lowercased, without port and brackets.
inline std::string url_host(const std::string& url) {
    auto s = url.find("://");
    std::string rest = s == std::string::npos ? url : url.substr(s + 3);
    rest = rest.substr(0, rest.find('/'));
    if (auto at = rest.rfind('@'); at != std::string::npos) rest = rest.substr(at + 1);
    if (!rest.empty() && rest.front() == '[') {
        rest = rest.substr(1, rest.find(']') - 1);
    } else if (auto colon = rest.find(':'); colon != std::string::npos) {
        rest = rest.substr(0, colon);
    }
    for (auto& ch : rest) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    return rest;
}

inline bool is_loopback_host(const std::string& h) {
    return h == "localhost" || h == "::1" || h.rfind("127.", 0) == 0;
}

/// At most `max` bytes of a server's text, control characters shown as spaces.
inline std::string snippet(std::string_view s, std::size_t max = 400) {
    std::string out;
    for (char ch : s.substr(0, max)) out += (static_cast<unsigned char>(ch) < 0x20) ? ' ' : ch;
    if (s.size() > max) out += "...";
    return out;
}

/// What a server said in an error body, in whichever of the common shapes it used
/// (OpenAI/llama.cpp `{"error":{"message","type","code"}}`, Ollama `{"error":"..."}`,
/// vLLM `{"message","type","code"}`, FastAPI `{"detail":...}`), else the body's beginning.
struct server_message {
    std::string message, type, code;
};

inline std::string json_scalar(const nlohmann::json& v) {
    if (v.is_string()) return v.get<std::string>();
    if (v.is_null()) return {};
    return v.dump();
}

inline server_message parse_server_message(const std::string& body) {
    server_message m;
    nlohmann::json j = nlohmann::json::parse(body, nullptr, false);
    if (!j.is_discarded() && j.is_object()) {
        const nlohmann::json* e = &j;
        if (j.contains("error") && j.at("error").is_object()) e = &j.at("error");
        if (j.contains("error") && j.at("error").is_string()) {
            m.message = j.at("error").get<std::string>();
        } else {
            if (e->contains("message")) m.message = json_scalar(e->at("message"));
            if (e->contains("type")) m.type = json_scalar(e->at("type"));
            if (e->contains("code")) m.code = json_scalar(e->at("code"));
            if (m.message.empty() && j.contains("detail")) m.message = json_scalar(j.at("detail"));
        }
    }
    if (m.message.empty()) m.message = body.empty() ? "(empty body)" : body;
    m.message = snippet(m.message);
    return m;
}

struct http_result {
    CURLcode code = CURLE_OK;
    std::string curl_message;
    long status = 0;
    std::string body;
    std::map<std::string, std::string> headers;  ///< of the final response, names lowercased
    bool too_large = false;
};

/// An event-stream body (`data: {chunk}` lines, `data: [DONE]`) as one chat.completion object;
/// nullopt when a chunk is not JSON.
inline std::optional<nlohmann::json> assemble_stream(const std::string& body) {
    std::map<long, std::pair<std::string, std::string>> text_and_finish;
    nlohmann::json usage;
    std::istringstream in(body);
    for (std::string line; std::getline(in, line);) {
        std::string_view l = trim(line);
        if (l.rfind("data:", 0) != 0) continue;
        l = trim(l.substr(5));
        if (l == "[DONE]" || l.empty()) continue;
        nlohmann::json c = nlohmann::json::parse(l, nullptr, false);
        if (c.is_discarded() || !c.is_object()) return std::nullopt;
        if (c.contains("error")) return c;
        if (c.contains("usage") && c.at("usage").is_object()) usage = c.at("usage");
        if (!c.contains("choices") || !c.at("choices").is_array()) continue;
        for (const auto& ch : c.at("choices")) {
            auto& [text, finish] = text_and_finish[ch.value("index", 0L)];
            if (ch.contains("delta") && ch.at("delta").is_object() && ch.at("delta").contains("content") &&
                ch.at("delta").at("content").is_string())
                text += ch.at("delta").at("content").get<std::string>();
            if (ch.contains("finish_reason") && ch.at("finish_reason").is_string()) finish = ch.at("finish_reason");
        }
    }
    nlohmann::json out = {{"choices", nlohmann::json::array()}};
    for (const auto& [i, tf] : text_and_finish)
        out["choices"].push_back({{"index", i}, {"message", {{"role", "assistant"}, {"content", tf.first}}}, {"finish_reason", tf.second}});
    if (!usage.is_null()) out["usage"] = usage;
    return out;
}

/// Thrown inside the backend when a request with n > 1 was refused; never escapes.
struct n_refused {
    long status;
    std::string message;
};

/// Thrown inside the backend for a 2xx reply that cannot be read as a whole (not JSON, not an
/// object, an error object instead of choices); `retryable` when asking again may mend it (a
/// truncated body, a model still loading), not for an HTML page (a wrong base_url). Never escapes:
/// `request` retries it or turns it into a vlm_error.
struct bad_reply {
    std::string tag, message;
    bool retryable = true;
};

} // namespace detail

/// The OpenAI-compatible backend. `complete` is safe to call from several threads.
class openai_backend : public backend {
public:
    explicit openai_backend(openai_options o) : o_(std::move(o)) {
        detail::curl_global_once();
        // `export OPENAI_API_KEY=$(cat file)` leaves a newline; a header must not carry one.
        o_.api_key = std::string(detail::trim(o_.api_key));
        while (!o_.base_url.empty() && o_.base_url.back() == '/') o_.base_url.pop_back();
        // A pasted endpoint instead of its base.
        static constexpr std::string_view endpoint = "/chat/completions";
        if (o_.base_url.size() > endpoint.size() && std::string_view(o_.base_url).substr(o_.base_url.size() - endpoint.size()) == endpoint)
            o_.base_url.resize(o_.base_url.size() - endpoint.size());
        if (o_.base_url.rfind("http://", 0) != 0 && o_.base_url.rfind("https://", 0) != 0)
            throw config_error("elemental.config.url", "vlm.openai.base_url = \"" + redact(detail::display_url(o_.base_url)) +
                                                           "\" must start with http:// or https://");
        if (o_.api_key.empty() && detail::url_host(o_.base_url) == "api.openai.com")
            throw vlm_error("elemental.vlm.no_key", "no API key for " + detail::display_url(o_.base_url) + ": export " +
                                                        o_.api_key_env + " (or point OPENAI_BASE_URL at a local server)");
        if (!o_.log) o_.log = [](const std::string& line) { std::cerr << "elemental: [vlm] " << line << "\n"; };
    }

    reply_set complete(const conversation& c, int n) override {
        if (n < 1) fail("elemental.vlm.bad_request", "n = " + std::to_string(n) + " samples requested; n must be >= 1");
        const nlohmann::json messages = wire_messages(c);
        reply_set out;
        int requests = 0;
        bool probing_single = false;  // a single request after an n refusal: the fallback's test
        while (static_cast<int>(out.choices.size()) < n) {
            const int remaining = n - static_cast<int>(out.choices.size());
            const int ask = (n_mode_.load() == n_single || probing_single) ? 1 : remaining;
            std::optional<std::int64_t> seed = o_.seed;
            if (seed) *seed += requests;
            reply_set one;
            try {
                one = request(messages, ask, seed);
            } catch (const detail::n_refused& r) {
                log("server refused n = " + std::to_string(ask) + " (HTTP " + std::to_string(r.status) + ": " + r.message +
                    "); asking for one sample at a time");
                probing_single = true;
                continue;
            }
            ++requests;
            const bool none_sent = !one.choices.empty() && std::all_of(one.choices.begin(), one.choices.end(), [](const completion& ch) {
                return ch.fault == choice_faults::missing_choices;
            });
            if (none_sent) {
                // Says nothing about n: keep what was learned.
            } else if (probing_single) {
                n_mode_.store(n_single);
                probing_single = false;
            } else if (ask > 1 && static_cast<int>(one.choices.size()) < ask && n_mode_.load() != n_single) {
                log("server returned " + std::to_string(one.choices.size()) + " of n = " + std::to_string(ask) +
                    " samples (it ignores n); asking again for the rest");
                n_mode_.store(n_single);
            } else if (ask > 1) {
                n_mode_.store(n_multi);
            }
            out.used += one.used;
            for (auto& ch : one.choices)
                if (static_cast<int>(out.choices.size()) < n) out.choices.push_back(std::move(ch));
        }
        return out;
    }

    [[nodiscard]] std::string name() const override { return "openai:" + o_.model + "@" + redact(detail::display_url(o_.base_url)); }

    [[nodiscard]] nlohmann::json request_params() const override {
        return {{"backend", "openai"},
                {"model", o_.model},
                {"temperature", o_.temperature},
                {"max_tokens", o_.max_tokens},
                {"seed", o_.seed ? nlohmann::json(*o_.seed) : nlohmann::json(nullptr)}};
    }

    /// What the backend has learned about the server's `n`: "unknown", "multi" or "single".
    [[nodiscard]] std::string n_support() const {
        switch (n_mode_.load()) {
        case n_multi: return "multi";
        case n_single: return "single";
        default: return "unknown";
        }
    }

    [[nodiscard]] const openai_options& options() const noexcept { return o_; }

    /// `s` with the key (and anything that looks like a bearer token or an OpenAI key) removed.
    [[nodiscard]] std::string redact(std::string s) const {
        if (o_.api_key.size() >= 4)
            for (auto p = s.find(o_.api_key); p != std::string::npos; p = s.find(o_.api_key, p))
                s.replace(p, o_.api_key.size(), "[redacted]");
        auto mask_after = [&s](const std::string& marker, std::size_t min_len) {
            for (auto p = s.find(marker); p != std::string::npos; p = s.find(marker, p + marker.size())) {
                auto q = p + marker.size();
                auto e = q;
                while (e < s.size() && (std::isalnum(static_cast<unsigned char>(s[e])) || s[e] == '-' || s[e] == '_' || s[e] == '.'))
                    ++e;
                if (e - q >= min_len) s.replace(q, e - q, "[redacted]");
            }
        };
        mask_after("Bearer ", 1);
        mask_after("sk-", 8);
        return s;
    }

private:
    enum : int { n_unknown = 0, n_multi = 1, n_single = 2 };

    [[noreturn]] void fail(std::string_view tag, const std::string& what) const { throw vlm_error(tag, redact(what)); }
    void log(const std::string& line) const { o_.log(redact(line)); }

    [[nodiscard]] std::string where() const { return " (" + name() + ")"; }

    /// The conversation as the `messages` array of the wire format.
    [[nodiscard]] nlohmann::json wire_messages(const conversation& c) const {
        nlohmann::json msgs = nlohmann::json::array();
        for (std::size_t i = 0; i < c.size(); ++i) {
            const auto& m = c[i];
            if (m.role != "system" && m.role != "user" && m.role != "assistant")
                fail("elemental.vlm.bad_request", "message " + std::to_string(i) + " has role \"" + m.role +
                                                      "\"; roles are system, user and assistant");
            bool has_image = false;
            for (const auto& p : m.content) has_image = has_image || p.type == content_part::kind::image;
            if (!has_image) {
                msgs.push_back({{"role", m.role}, {"content", joined_text(m)}});
                continue;
            }
            nlohmann::json parts = nlohmann::json::array();
            for (const auto& p : m.content) {
                if (p.type == content_part::kind::text) {
                    parts.push_back({{"type", "text"}, {"text", p.text}});
                    continue;
                }
                static constexpr std::string_view png_magic("\x89PNG\r\n\x1a\n", 8);
                if (p.png.size() < png_magic.size() || std::string_view(p.png).substr(0, 8) != png_magic)
                    fail("elemental.vlm.bad_image", "message " + std::to_string(i) + " has an image part of " +
                                                        std::to_string(p.png.size()) + " bytes that is not a PNG");
                if (p.detail != "low" && p.detail != "high" && p.detail != "auto")
                    fail("elemental.vlm.bad_image", "image detail \"" + p.detail + "\" is not one of low, high, auto");
                parts.push_back({{"type", "image_url"},
                                 {"image_url", {{"url", "data:image/png;base64," + base64_encode(p.png)}, {"detail", p.detail}}}});
            }
            msgs.push_back({{"role", m.role}, {"content", std::move(parts)}});
        }
        return msgs;
    }

    [[nodiscard]] std::string wire_body(const nlohmann::json& messages, int n, std::optional<std::int64_t> seed) const {
        nlohmann::json b = {{"model", o_.model}, {"messages", messages}, {"temperature", o_.temperature}, {"stream", false}};
        if (o_.max_tokens > 0) b[o_.use_max_completion_tokens ? "max_completion_tokens" : "max_tokens"] = o_.max_tokens;
        if (n > 1) b["n"] = n;
        if (seed) b["seed"] = *seed;
        return b.dump();
    }

    /// One logical request (n samples asked once) with its retries.
    reply_set request(const nlohmann::json& messages, int n, std::optional<std::int64_t> seed) {
        const std::string body = wire_body(messages, n, seed);
        backoff b(o_.retry);
        for (;;) {
            b.note_attempt();
            detail::http_result r = post(body);
            const std::string attempts = " after " + std::to_string(b.attempts()) + " attempt" + (b.attempts() == 1 ? "" : "s");

            if (r.code != CURLE_OK) {
                if (r.too_large)
                    fail("elemental.vlm.reply_too_large", "the reply exceeded " + std::to_string(o_.max_reply_bytes) +
                                                              " bytes (vlm.openai.max_reply_mb)" + where());
                const bool tls = r.code == CURLE_PEER_FAILED_VERIFICATION || r.code == CURLE_SSL_CACERT_BADFILE ||
                                 r.code == CURLE_SSL_CERTPROBLEM || r.code == CURLE_SSL_CONNECT_ERROR;
                if (tls)
                    fail("elemental.vlm.tls", "TLS failure: " + r.curl_message +
                                                  " (certificates are verified; give a private CA with vlm.openai.ca_bundle)" + where());
                if (r.code == CURLE_URL_MALFORMAT || r.code == CURLE_UNSUPPORTED_PROTOCOL)
                    fail("elemental.vlm.bad_request", "bad URL: " + r.curl_message + where());
                const bool timeout = r.code == CURLE_OPERATION_TIMEDOUT;
                if (auto w = b.next_wait(std::nullopt)) {
                    log((timeout ? "timeout: " : "transport error: ") + r.curl_message + "; attempt " +
                        std::to_string(b.attempts()) + "/" + std::to_string(o_.retry.max_attempts) + ", retrying in " +
                        seconds(*w) + where());
                    b.wait(*w, o_.sleep);
                    continue;
                }
                if (timeout)
                    fail("elemental.vlm.timeout", "no complete reply within " + seconds(o_.total_timeout_s) + " (connect " +
                                                      seconds(o_.connect_timeout_s) + ")" + attempts + ": " + r.curl_message +
                                                      "; raise vlm.openai.total_timeout_s for slow local models" + where());
                fail("elemental.vlm.transport", r.curl_message + attempts + "; is the server running and is base_url right?" + where());
            }

            if (r.status >= 200 && r.status < 300) {
                try {
                    return parse_reply(r, n);
                } catch (const detail::bad_reply& e) {
                    if (e.retryable) {
                        if (auto w = b.next_wait(std::nullopt)) {
                            log(e.message + "; attempt " + std::to_string(b.attempts()) + "/" +
                                std::to_string(o_.retry.max_attempts) + ", retrying in " + seconds(*w) + where());
                            b.wait(*w, o_.sleep);
                            continue;
                        }
                        fail(e.tag, e.message + attempts + where());
                    }
                    fail(e.tag, e.message + where());
                }
            }

            const detail::server_message sm = detail::parse_server_message(r.body);
            const std::string status = "HTTP " + std::to_string(r.status);
            const std::string said = ": " + sm.message + (sm.code.empty() ? "" : " [code " + sm.code + "]");
            if (sm.code == "insufficient_quota" || sm.type == "insufficient_quota" || sm.code == "billing_hard_limit_reached")
                fail("elemental.vlm.quota", status + said + "; the account is out of credit, which waiting will not fix" + where());
            if (n > 1 && (r.status == 400 || r.status == 422 || r.status == 500 || r.status == 501))
                throw detail::n_refused{r.status, redact(sm.message)};
            if (retryable_status(r.status)) {
                std::optional<double> server_wait;
                const std::time_t now = std::time(nullptr);
                if (auto h = r.headers.find("retry-after-ms"); h != r.headers.end())
                    if (auto v = parse_retry_after(h->second, now)) server_wait = *v / 1000.0;
                if (!server_wait)
                    if (auto h = r.headers.find("retry-after"); h != r.headers.end()) server_wait = parse_retry_after(h->second, now);
                if (auto w = b.next_wait(server_wait)) {
                    log(status + said + "; attempt " + std::to_string(b.attempts()) + "/" + std::to_string(o_.retry.max_attempts) +
                        ", retrying in " + seconds(*w) + (server_wait ? " (Retry-After)" : "") + where());
                    b.wait(*w, o_.sleep);
                    continue;
                }
                std::string why = attempts + " (vlm.openai.max_attempts = " + std::to_string(o_.retry.max_attempts) + ")";
                if (b.attempts() < o_.retry.max_attempts)
                    why = attempts + ": the next wait" + (server_wait ? " (Retry-After " + seconds(*server_wait) + ")" : "") +
                          " would exceed vlm.openai.max_total_wait_s = " + seconds(o_.retry.max_total_wait_s);
                fail("elemental.vlm.http_" + std::to_string(r.status), status + said + why + where());
            }
            fail("elemental.vlm.http_" + std::to_string(r.status), status + said + "; " + hint(r.status) + where());
        }
    }

    [[nodiscard]] std::string hint(long status) const {
        switch (status) {
        case 400: return "the server rejected the request (check vlm.openai.model and max_tokens; o-series models need use_max_completion_tokens)";
        case 401: return "the server rejected the API key: check " + o_.api_key_env;
        case 403: return "access denied: the key may not have access to model \"" + o_.model + "\"";
        case 404: return "not found: check vlm.openai.base_url (most servers end in /v1) and the model name \"" + o_.model + "\"";
        case 413: return "request too large: send fewer or smaller images";
        default:
            if (status >= 300 && status < 400) return "redirects are not followed: set vlm.openai.base_url to the final address";
            return "not retried: waiting will not change this answer";
        }
    }

    static std::string seconds(double s) {
        std::ostringstream o;
        o.setf(std::ios::fixed);
        o.precision(s < 10 ? 2 : 0);
        o << s << " s";
        return o.str();
    }

    /// A 2xx reply to a request for `asked` samples -> choices and usage. A reply that cannot be
    /// read as a whole throws `detail::bad_reply`; a choice that holds no usable reply (none at
    /// all, empty, filtered, cut off, refused) is returned with its `fault` set, so the other
    /// choices of the call are still used.
    reply_set parse_reply(const detail::http_result& r, int asked) const {
        const std::string status = "HTTP " + std::to_string(r.status);
        nlohmann::json j;
        const std::string_view lead = detail::trim(std::string_view(r.body).substr(0, 64));
        if (lead.rfind("data:", 0) == 0) {
            // A server (or proxy) that streams although we asked it not to: assemble the chunks.
            if (auto assembled = detail::assemble_stream(r.body)) {
                j = std::move(*assembled);
            } else {
                throw detail::bad_reply{"elemental.vlm.malformed_reply", status + " reply is an event stream with a chunk that is not JSON: " +
                                                                             detail::snippet(r.body, 200)};
            }
        } else {
            try {
                j = nlohmann::json::parse(r.body);
            } catch (const nlohmann::json::parse_error& e) {
                const bool html = !lead.empty() && lead.front() == '<';
                throw detail::bad_reply{"elemental.vlm.malformed_reply",
                                        status + " reply is not valid JSON (" + std::to_string(r.body.size()) + " bytes" +
                                            (html ? ", HTML: is vlm.openai.base_url the API address, usually ending in /v1?" : ", truncated?") +
                                            "): " + e.what() + "; body begins: " + detail::snippet(r.body, 200),
                                        !html};
            }
        }
        if (!j.is_object())
            throw detail::bad_reply{"elemental.vlm.malformed_reply", status + " reply is JSON but not an object: " + detail::snippet(r.body, 200)};
        if (!j.contains("choices") && j.contains("error")) {
            const auto sm = detail::parse_server_message(r.body);
            throw detail::bad_reply{"elemental.vlm.server_error", status + " reply carries an error: " + sm.message};
        }
        reply_set out;
        auto faulty = [&](completion c, const char* tag, std::string text) {
            log(text + "; counted as a failed sample" + where());
            c.fault = tag;
            c.fault_text = std::move(text);
            out.choices.push_back(std::move(c));
        };
        if (!j.contains("choices") || !j.at("choices").is_array() || j.at("choices").empty()) {
            // No choice at all: each of the samples asked for is a failed one (the loop re-prompts them).
            for (int i = 0; i < asked; ++i)
                faulty({}, choice_faults::missing_choices,
                       status + " reply has no choices (sample " + std::to_string(i + 1) + " of " + std::to_string(asked) +
                           " asked for): " + detail::snippet(r.body, 120));
        }
        const auto& choices = j.contains("choices") && j.at("choices").is_array() ? j.at("choices") : nlohmann::json::array();
        for (std::size_t i = 0; i < choices.size(); ++i) {
            const auto& ch = choices[i];
            const std::string idx = "choice " + std::to_string(i + 1) + " of " + std::to_string(choices.size());
            if (!ch.is_object() || !ch.contains("message") || !ch.at("message").is_object()) {
                faulty({}, choice_faults::malformed_choice,
                       status + " reply's " + idx + " has no message object: " + detail::snippet(ch.dump(), 120));
                continue;
            }
            completion c;
            if (ch.contains("finish_reason") && ch.at("finish_reason").is_string()) c.finish_reason = ch.at("finish_reason");
            const auto& m = ch.at("message");
            if (m.contains("content")) {
                const auto& ct = m.at("content");
                if (ct.is_string()) {
                    c.text = ct.get<std::string>();
                } else if (ct.is_array()) {  // some servers answer in parts
                    for (const auto& p : ct)
                        if (p.is_object() && p.contains("text") && p.at("text").is_string()) c.text += p.at("text").get<std::string>();
                }
            }
            const bool empty = c.text.find_first_not_of(" \t\r\n") == std::string::npos;
            if (c.finish_reason == "content_filter") {
                faulty(std::move(c), choice_faults::content_filter,
                       status + ": " + idx + " was stopped by the server's content filter before the reply was complete");
            } else if (m.contains("refusal") && m.at("refusal").is_string() && !m.at("refusal").get<std::string>().empty()) {
                faulty(std::move(c), choice_faults::refusal,
                       status + ": the model refused (" + idx + "): " + detail::snippet(m.at("refusal").get<std::string>()));
            } else if (c.finish_reason == "length") {
                const std::string limit = o_.max_tokens > 0 ? "max_tokens = " + std::to_string(o_.max_tokens) : std::string("the server's token limit");
                faulty(std::move(c), choice_faults::length,
                       status + ": " + idx + (empty ? " is empty: it" : "") + " was cut off at " + limit +
                           " (finish_reason \"length\"), so its code is incomplete; raise vlm.openai.max_tokens if this repeats");
            } else if (empty) {
                faulty(std::move(c), choice_faults::empty_content,
                       status + ": " + idx + " has empty content (finish_reason \"" + c.finish_reason + "\")");
            } else {
                out.choices.push_back(std::move(c));
            }
        }
        long pt = 0, ct = 0;
        bool reported = false;
        if (j.contains("usage") && j.at("usage").is_object()) {
            const auto& u = j.at("usage");
            if (u.contains("prompt_tokens") && u.at("prompt_tokens").is_number()) pt = u.at("prompt_tokens").get<long>();
            if (u.contains("completion_tokens") && u.at("completion_tokens").is_number()) ct = u.at("completion_tokens").get<long>();
            reported = u.contains("prompt_tokens") || u.contains("completion_tokens");
        }
        out.used = o_.prices.priced_usage(o_.model, pt, ct);
        if (!reported) out.used.priced = false;  // the server did not say what it cost
        return out;
    }

    /// One HTTP POST, no retries.
    detail::http_result post(const std::string& body) const {
        detail::http_result r;
        std::unique_ptr<CURL, decltype(&curl_easy_cleanup)> h(curl_easy_init(), &curl_easy_cleanup);
        if (!h) {
            r.code = CURLE_FAILED_INIT;
            r.curl_message = "curl_easy_init failed";
            return r;
        }
        curl_slist* raw = nullptr;
        raw = curl_slist_append(raw, "Content-Type: application/json");
        raw = curl_slist_append(raw, "Accept: application/json");
        raw = curl_slist_append(raw, "Expect:");  // no 100-continue round trip for large image bodies
        if (!o_.api_key.empty()) raw = curl_slist_append(raw, ("Authorization: Bearer " + o_.api_key).c_str());
        std::unique_ptr<curl_slist, decltype(&curl_slist_free_all)> headers(raw, &curl_slist_free_all);

        struct sink {
            detail::http_result* r;
            std::size_t limit;
        } s{&r, o_.max_reply_bytes};
        auto on_body = +[](char* p, std::size_t size, std::size_t n, void* ud) -> std::size_t {
            auto* sk = static_cast<sink*>(ud);
            if (sk->r->body.size() + size * n > sk->limit) {
                sk->r->too_large = true;
                return 0;
            }
            sk->r->body.append(p, size * n);
            return size * n;
        };
        auto on_header = +[](char* p, std::size_t size, std::size_t n, void* ud) -> std::size_t {
            auto* sk = static_cast<sink*>(ud);
            std::string_view line(p, size * n);
            if (line.rfind("HTTP/", 0) == 0) {  // a new response (after 100 Continue): forget the last
                sk->r->headers.clear();
            } else if (auto colon = line.find(':'); colon != std::string_view::npos) {
                std::string key(line.substr(0, colon));
                for (auto& ch : key) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
                sk->r->headers[key] = std::string(detail::trim(line.substr(colon + 1)));
            }
            return size * n;
        };
        char err[CURL_ERROR_SIZE] = {0};
        const std::string url = o_.base_url + "/chat/completions";
        CURL* c = h.get();
        curl_easy_setopt(c, CURLOPT_URL, url.c_str());
#if LIBCURL_VERSION_NUM >= 0x075500
        curl_easy_setopt(c, CURLOPT_PROTOCOLS_STR, "http,https");
#else
        curl_easy_setopt(c, CURLOPT_PROTOCOLS, static_cast<long>(CURLPROTO_HTTP | CURLPROTO_HTTPS));
#endif
        curl_easy_setopt(c, CURLOPT_POST, 1L);
        curl_easy_setopt(c, CURLOPT_POSTFIELDS, body.data());
        curl_easy_setopt(c, CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(body.size()));
        curl_easy_setopt(c, CURLOPT_HTTPHEADER, headers.get());
        curl_easy_setopt(c, CURLOPT_USERAGENT, "elemental/0.1 (libcurl)");
        curl_easy_setopt(c, CURLOPT_ACCEPT_ENCODING, "");
        curl_easy_setopt(c, CURLOPT_NOSIGNAL, 1L);
        curl_easy_setopt(c, CURLOPT_FOLLOWLOCATION, 0L);
        curl_easy_setopt(c, CURLOPT_SSL_VERIFYPEER, 1L);
        curl_easy_setopt(c, CURLOPT_SSL_VERIFYHOST, 2L);
        if (!o_.ca_bundle.empty()) curl_easy_setopt(c, CURLOPT_CAINFO, o_.ca_bundle.c_str());
        const std::string host = detail::url_host(o_.base_url);
        if (detail::is_loopback_host(host)) curl_easy_setopt(c, CURLOPT_NOPROXY, host.c_str());
        curl_easy_setopt(c, CURLOPT_CONNECTTIMEOUT_MS, static_cast<long>(o_.connect_timeout_s * 1000));
        curl_easy_setopt(c, CURLOPT_TIMEOUT_MS, static_cast<long>(o_.total_timeout_s * 1000));
        curl_easy_setopt(c, CURLOPT_WRITEFUNCTION, on_body);
        curl_easy_setopt(c, CURLOPT_WRITEDATA, &s);
        curl_easy_setopt(c, CURLOPT_HEADERFUNCTION, on_header);
        curl_easy_setopt(c, CURLOPT_HEADERDATA, &s);
        curl_easy_setopt(c, CURLOPT_ERRORBUFFER, err);
        r.code = curl_easy_perform(c);
        if (r.code != CURLE_OK) {
            r.curl_message = std::string(curl_easy_strerror(r.code)) + (err[0] ? std::string(": ") + err : std::string());
            r.curl_message = redact(r.curl_message);
        }
        curl_easy_getinfo(c, CURLINFO_RESPONSE_CODE, &r.status);
        return r;
    }

    openai_options o_;
    std::atomic<int> n_mode_{n_unknown};
};

} // namespace elemental::vlm
