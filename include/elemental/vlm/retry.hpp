#pragma once
/// \file
/// When and how long to wait before asking a server again. Pure logic without I/O, so the
/// rules can be read (and tested) apart from the HTTP client:
///
/// - retried: HTTP 408, 409, 429 (except `insufficient_quota`), every 5xx, transport errors
///   (refused or reset connections, timeouts);
/// - not retried: every other 4xx (400, 401, 403, 404, 422 ... will not change by waiting);
/// - the wait is the server's `Retry-After` (or `retry-after-ms`) when given, else exponential
///   backoff with "equal jitter": min(max_backoff, initial * 2^(k-1)) * U[0.5, 1);
/// - capped twice: at `max_attempts` requests and at `max_total_wait_s` seconds of waiting;
///   a wait that would exceed the budget ends the retries at once (no pointless last sleep).
///
/// Every sleep goes through an injectable `sleep_fn`, so tests exercise the policy against a real
/// server without spending minutes.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <ctime>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <thread>

namespace elemental::vlm {

/// Sleeps for a duration; tests inject one that records and returns at once (or scales).
using sleep_fn = std::function<void(std::chrono::milliseconds)>;

/// The default sleep: really sleeps.
inline void real_sleep(std::chrono::milliseconds d) { std::this_thread::sleep_for(d); }

/// Limits of the retry loop.
struct retry_options {
    int max_attempts = 6;             ///< requests per call, the first included
    double initial_backoff_s = 1.0;   ///< first wait when the server gives no Retry-After
    double max_backoff_s = 60.0;      ///< cap of one computed (not server-given) wait
    double max_total_wait_s = 600.0;  ///< cap of all waits of one call together
    std::uint64_t jitter_seed = 0;    ///< 0: seeded from std::random_device
};

/// True for HTTP statuses worth asking again (quota errors are sorted out by the caller,
/// which sees the body).
constexpr bool retryable_status(long status) noexcept {
    return status == 408 || status == 409 || status == 429 || (status >= 500 && status <= 599);
}

namespace detail {
inline std::string_view trim(std::string_view s) {
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r' || s.front() == '\n')) s.remove_prefix(1);
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r' || s.back() == '\n')) s.remove_suffix(1);
    return s;
}
} // namespace detail

/// Seconds to wait from a `Retry-After` value: delay-seconds ("1", "2.5") or an HTTP-date
/// ("Wed, 21 Oct 2015 07:28:00 GMT", RFC 850 and asctime forms too) relative to `now`.
/// Returns nullopt when the value is neither; a date in the past gives 0.
inline std::optional<double> parse_retry_after(std::string_view value, std::time_t now) {
    value = detail::trim(value);
    if (value.empty()) return std::nullopt;
    if ((value.front() >= '0' && value.front() <= '9') || value.front() == '.') {
        const std::string s(value);
        char* end = nullptr;
        const double v = std::strtod(s.c_str(), &end);
        if (end && *end == '\0' && std::isfinite(v) && v >= 0) return v;
        return std::nullopt;
    }
    static constexpr const char* formats[] = {
        "%a, %d %b %Y %H:%M:%S GMT",  // IMF-fixdate (RFC 7231, the one servers send)
        "%A, %d-%b-%y %H:%M:%S GMT",  // RFC 850
        "%a %b %d %H:%M:%S %Y",       // asctime
    };
    const std::string s(value);
    for (const char* f : formats) {
        std::tm tm{};
        const char* end = ::strptime(s.c_str(), f, &tm);
        if (end && detail::trim(end).empty()) {
            const std::time_t t = ::timegm(&tm);
            if (t == static_cast<std::time_t>(-1)) return std::nullopt;
            return t > now ? static_cast<double>(t - now) : 0.0;
        }
    }
    return std::nullopt;
}

/// The waiting side of the retry loop of one call: counts attempts and waited seconds.
class backoff {
public:
    explicit backoff(const retry_options& o)
        : o_(o), gen_(o.jitter_seed ? o.jitter_seed : std::random_device{}()) {}

    /// Attempts made so far (call `note_attempt()` before each request).
    [[nodiscard]] int attempts() const noexcept { return attempts_; }
    void note_attempt() noexcept { ++attempts_; }
    /// Seconds waited so far.
    [[nodiscard]] double waited_s() const noexcept { return waited_s_; }

    /// The wait before the next attempt, or nullopt when the attempts or the wait budget are
    /// spent. `server_wait_s` is the server's Retry-After when it sent one.
    [[nodiscard]] std::optional<double> next_wait(std::optional<double> server_wait_s) {
        if (attempts_ >= o_.max_attempts) return std::nullopt;
        double w;
        if (server_wait_s) {
            w = *server_wait_s;
        } else {
            const double base = std::min(o_.max_backoff_s, o_.initial_backoff_s * std::ldexp(1.0, attempts_ - 1));
            w = base * (0.5 + 0.5 * std::uniform_real_distribution<double>(0.0, 1.0)(gen_));
        }
        if (waited_s_ + w > o_.max_total_wait_s) return std::nullopt;
        return w;
    }

    /// Sleeps `w` seconds through `sleep` and books them.
    void wait(double w, const sleep_fn& sleep) {
        waited_s_ += w;
        sleep(std::chrono::milliseconds(static_cast<long long>(std::llround(w * 1000.0))));
    }

private:
    retry_options o_;
    std::mt19937_64 gen_;
    int attempts_ = 0;
    double waited_s_ = 0;
};

} // namespace elemental::vlm
