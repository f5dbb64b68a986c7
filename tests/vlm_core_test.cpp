// The VLM layer's pieces without a network: encodings, the Retry-After parser and backoff rules,
// the price table and the run's ledger with its --max-cost flag, and the --vlm factory with a
// registered backend.
#include <elemental/vlm/accounting.hpp>
#include <elemental/vlm/encoding.hpp>
#include <elemental/vlm/factory.hpp>
#include <elemental/vlm/retry.hpp>

#include <doctest/doctest.h>

#include <ctime>

using namespace elemental;
using namespace elemental::vlm;

TEST_CASE("base64 (RFC 4648 vectors) and SHA-256 (FIPS 180 vector)") {
    CHECK(base64_encode("") == "");
    CHECK(base64_encode("f") == "Zg==");
    CHECK(base64_encode("fo") == "Zm8=");
    CHECK(base64_encode("foo") == "Zm9v");
    CHECK(base64_encode("foob") == "Zm9vYg==");
    CHECK(base64_encode("fooba") == "Zm9vYmE=");
    CHECK(base64_encode("foobar") == "Zm9vYmFy");
    CHECK(base64_encode(std::string("\xff\x00\xfe", 3)) == "/wD+");
    CHECK(sha256_hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST_CASE("Retry-After: seconds and the three HTTP date forms") {
    std::tm tm{};
    tm.tm_year = 2015 - 1900;
    tm.tm_mon = 9;
    tm.tm_mday = 21;
    tm.tm_hour = 7;
    tm.tm_min = 27;
    tm.tm_sec = 30;
    const std::time_t now = ::timegm(&tm);
    CHECK(parse_retry_after("120", now) == 120.0);
    CHECK(parse_retry_after(" 1.5 ", now) == 1.5);
    CHECK(parse_retry_after("Wed, 21 Oct 2015 07:28:00 GMT", now) == 30.0);
    CHECK(parse_retry_after("Wednesday, 21-Oct-15 07:28:00 GMT", now) == 30.0);
    CHECK(parse_retry_after("Wed Oct 21 07:28:00 2015", now) == 30.0);
    CHECK(parse_retry_after("Wed, 21 Oct 2015 07:00:00 GMT", now) == 0.0);  // in the past
    CHECK_FALSE(parse_retry_after("soon", now).has_value());
    CHECK_FALSE(parse_retry_after("-3", now).has_value());
    CHECK_FALSE(parse_retry_after("12abc", now).has_value());
    CHECK_FALSE(parse_retry_after("", now).has_value());
}

TEST_CASE("what is retried, and the backoff's caps") {
    for (long s : {408L, 409L, 429L, 500L, 502L, 503L, 504L, 599L}) CHECK(retryable_status(s));
    for (long s : {200L, 301L, 400L, 401L, 403L, 404L, 413L, 422L}) CHECK_FALSE(retryable_status(s));

    retry_options o;
    o.max_attempts = 4;
    o.initial_backoff_s = 1;
    o.max_backoff_s = 3;
    o.max_total_wait_s = 100;
    o.jitter_seed = 9;
    backoff b(o);
    double waited = 0;
    auto no_sleep = [](std::chrono::milliseconds) {};
    for (int k = 1; k <= 3; ++k) {
        b.note_attempt();
        const auto w = b.next_wait(std::nullopt);
        REQUIRE(w.has_value());
        const double cap = std::min(3.0, std::ldexp(1.0, k - 1));
        CHECK(*w >= 0.5 * cap);
        CHECK(*w <= cap);
        b.wait(*w, no_sleep);
        waited += *w;
    }
    b.note_attempt();
    CHECK_FALSE(b.next_wait(std::nullopt).has_value());  // 4 attempts made
    CHECK(b.waited_s() == doctest::Approx(waited));

    o.max_total_wait_s = 5;
    backoff budget(o);
    budget.note_attempt();
    CHECK(budget.next_wait(4.0) == 4.0);
    budget.wait(4.0, no_sleep);
    budget.note_attempt();
    CHECK_FALSE(budget.next_wait(2.0).has_value());  // 4 + 2 > 5
}

TEST_CASE("price table: exact, dated versions by prefix, overrides, unknown models") {
    price_table t = price_table::openai_defaults();
    CHECK(t.find("gpt-4o")->input_per_mtok == 2.5);
    CHECK(t.find("gpt-4o-2024-08-06")->input_per_mtok == 2.5);
    CHECK(t.find("gpt-4o-mini-2024-07-18")->input_per_mtok == 0.15);
    CHECK_FALSE(t.find("gpt-4oo").has_value());
    CHECK_FALSE(t.find("llava:13b").has_value());
    const usage u = t.priced_usage("gpt-4o", 2'000'000, 1'000'000);
    CHECK(u.cost_usd == doctest::Approx(5.0 + 10.0));
    CHECK_FALSE(t.priced_usage("llava:13b", 100, 100).priced);
    t.merge(nlohmann::json::parse(R"({"gpt-4o": {"input_per_mtok": 5, "output_per_mtok": 15}})"));
    CHECK(t.find("gpt-4o")->output_per_mtok == 15);
    CHECK_THROWS_WITH_AS(t.merge(nlohmann::json::parse(R"({"m": {"input_per_mtok": 1}})")),
                         doctest::Contains("output_per_mtok"), config_error);
    CHECK_THROWS_WITH_AS(t.merge(nlohmann::json::parse(R"({"m": {"input_per_mtok": 1, "output_per_mtok": 1, "cached": 0}})")),
                         doctest::Contains("[elemental.config.unknown_key]"), config_error);
}

TEST_CASE("accounting: totals, the max-cost flag, ensure_budget and a restored ledger") {
    accounting a(1.0);
    reply_set r;
    r.choices.resize(3);
    r.request_hash = "abc";
    r.used = {1000, 500, 0.4, true};
    a.add(r, "draft", "openai:gpt-4o@x");
    CHECK_FALSE(a.budget_reached());
    CHECK_NOTHROW(a.ensure_budget());
    r.used = {100, 50, 0.0, false};
    a.add(r, "reflect 1", "openai:local@x");
    r.used = {1000, 500, 0.6, true};
    a.add(r, "reflect 2", "openai:gpt-4o@x");
    CHECK(a.budget_reached());
    CHECK(a.total().prompt_tokens == 2100);
    CHECK(a.total().cost_usd == doctest::Approx(1.0));
    CHECK_THROWS_WITH_AS(a.ensure_budget(), doctest::Contains("[elemental.vlm.max_cost]"), vlm_error);
    const auto j = a.to_json();
    CHECK(j.at("total").at("calls") == 3);
    CHECK(j.at("total").at("unpriced_calls") == 1);
    CHECK(j.at("calls")[1].at("label") == "reflect 1");

    accounting resumed(2.0);
    resumed.restore(j);
    CHECK(resumed.calls().size() == 3);
    CHECK(resumed.total().cost_usd == doctest::Approx(1.0));
    CHECK_FALSE(resumed.budget_reached());  // the new, higher limit
    accounting unlimited;
    unlimited.restore(j);
    CHECK_FALSE(unlimited.budget_reached());
    CHECK_THROWS_AS(unlimited.restore(nlohmann::json::array()), io_error);
}

namespace {
class fixed_backend : public backend {
public:
    explicit fixed_backend(std::string tag) : tag_(std::move(tag)) {}
    reply_set complete(const conversation&, int n) override {
        reply_set r;
        r.choices.assign(static_cast<std::size_t>(n), completion{tag_, "stop", {}, {}});
        return r;
    }
    std::string name() const override { return "fixed:" + tag_; }
    bool is_language_model() const override { return false; }

private:
    std::string tag_;
};
} // namespace

TEST_CASE("make_backend: built-ins, a registered backend, and unknown specs") {
    backend_registry reg = backend_registry::with_builtins();
    CHECK(reg.has("openai"));
    CHECK(reg.has("replay"));
    CHECK_FALSE(reg.has("offline"));
    reg.add("offline", [](const std::string& arg, const nlohmann::json& cfg) {
        return std::make_unique<fixed_backend>(arg.empty() ? cfg.value("note", "none") : arg);
    }, "test stand-in");
    CHECK(reg.has("offline"));

    auto off = make_backend("offline", nlohmann::json{{"note", "from config"}}, reg);
    CHECK(off->name() == "fixed:from config");
    CHECK_FALSE(off->is_language_model());
    CHECK(make_backend("offline:arg", nullptr, reg)->complete({}, 2).choices.size() == 2);

    const auto cfg = nlohmann::json::parse(R"({"openai": {"base_url": "http://127.0.0.1:9/v1", "model": "gpt-4o"}})");
    CHECK(make_backend("openai", cfg, reg)->name() == "openai:gpt-4o@http://127.0.0.1:9/v1");
    CHECK(make_backend("openai:llava:13b", cfg, reg)->name() == "openai:llava:13b@http://127.0.0.1:9/v1");

    CHECK_THROWS_WITH_AS(make_backend("gpt5", nullptr, reg), doctest::Contains("known: offline, openai, replay"), config_error);
    CHECK_THROWS_WITH_AS(make_backend("replay", nullptr, reg), doctest::Contains("replay:RUN_DIR"), config_error);
    CHECK_THROWS_WITH_AS(make_backend("replay:/nonexistent/run", nullptr, reg), doctest::Contains("[elemental.vlm.replay_dir]"),
                         vlm_error);
    CHECK_THROWS_AS(reg.add("bad:name", {}), config_error);
    // The global registry starts with the built-ins.
    CHECK(backend_registry::global().has("openai"));
}
