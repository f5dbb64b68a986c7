// The openai backend against a real HTTP server on 127.0.0.1 (tests/vlm_test_server.hpp): the
// wire format (images as data URIs), n and its two kinds of refusal, every fault case of the
// issue, and that the key never shows up in an error or a log line. Waits go through an
// injected sleep that records and returns, so the backoff rules are checked by value and the
// file runs in about a second (the one real wait is the 0.3 s timeout case).
#include "vlm_test_server.hpp"

#include <elemental/vlm/openai.hpp>

#include <doctest/doctest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <ctime>
#include <optional>
#include <thread>
#include <string>
#include <vector>

using namespace elemental;
using namespace elemental::vlm;
using elemental::test::chat_reply;
using elemental::test::error_body;
using elemental::test::fake_openai_server;

namespace {

const std::string k_key = "sk-test-SECRET-do-not-leak-0123456789";

/// A fake PNG: the signature and some bytes (the server only checks they arrive intact).
std::string tiny_png() {
    std::string s("\x89PNG\r\n\x1a\n", 8);
    for (int i = 0; i < 300; ++i) s.push_back(static_cast<char>(i * 37 % 256));
    return s;
}

conversation demo_conversation() {
    conversation c;
    c.push_back(text_message("system", "You write feature functions in C++."));
    message u{"user", {text_part("The demonstration:"), image_part(tiny_png(), "low"), text_part("Write features.")}};
    c.push_back(u);
    return c;
}

/// Options for a test: the server's URL, a key, recorded sleeps and log lines.
struct harness {
    std::vector<std::chrono::milliseconds> sleeps;
    std::vector<std::string> logs;

    openai_options options(const std::string& base) {
        openai_options o;
        o.base_url = base;
        o.api_key = k_key;
        o.model = "gpt-4o";
        o.connect_timeout_s = 2;
        o.total_timeout_s = 10;
        o.retry.jitter_seed = 1;
        o.sleep = [this](std::chrono::milliseconds d) { sleeps.push_back(d); };
        o.log = [this](const std::string& l) { logs.push_back(l); };
        return o;
    }
    void check_logs_clean() const {
        for (const auto& l : logs) CHECK(l.find(k_key) == std::string::npos);
    }
};

/// Runs f, expects a vlm_error with `tag`; returns its message after checking it hides the key.
template <class F>
std::string expect_vlm_error(F&& f, const std::string& tag) {
    try {
        f();
    } catch (const vlm_error& e) {
        CHECK(e.tag() == tag);
        const std::string what = e.what();
        CHECK(what.find(k_key) == std::string::npos);
        CHECK(what.rfind("[" + tag + "]", 0) == 0);
        return what;
    }
    FAIL("expected vlm_error " << tag);
    return {};
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

} // namespace

TEST_CASE("success with an image: data URI with detail, settings, key header, usage and cost") {
    fake_openai_server server([](const auto& req, httplib::Response& res, int) {
        const auto& b = req.body;
        const std::string want_uri = "data:image/png;base64," + base64_encode(tiny_png());
        const bool ok = b.is_object() && b.value("model", "") == "gpt-4o" && b.at("messages").size() == 2 &&
                        b.at("messages")[0].at("content") == "You write feature functions in C++." &&
                        b.at("messages")[1].at("content").size() == 3 &&
                        b.at("messages")[1].at("content")[1].at("type") == "image_url" &&
                        b.at("messages")[1].at("content")[1].at("image_url").at("url") == want_uri &&
                        b.at("messages")[1].at("content")[1].at("image_url").at("detail") == "low" &&
                        b.at("max_tokens") == 1234 && !b.contains("n") && b.at("temperature") == 0.5 &&
                        req.authorization == "Bearer " + k_key && req.content_type == "application/json";
        if (!ok) {
            res.status = 400;
            res.set_content(error_body("test server: unexpected request " + req.raw_body.substr(0, 300), "invalid_request_error"),
                            "application/json");
            return;
        }
        res.set_content(chat_reply({"void compute_feature() {}"}, "stop", 1000, 500), "application/json");
    });
    harness h;
    auto o = h.options(server.base_url());
    o.max_tokens = 1234;
    o.temperature = 0.5;
    openai_backend b(o);
    const reply_set r = b.complete(demo_conversation(), 1);
    REQUIRE(r.choices.size() == 1);
    CHECK(r.choices[0].text == "void compute_feature() {}");
    CHECK(r.choices[0].finish_reason == "stop");
    CHECK(r.used.prompt_tokens == 1000);
    CHECK(r.used.completion_tokens == 500);
    // gpt-4o list price: $2.50 / $10 per million tokens.
    CHECK(r.used.cost_usd == doctest::Approx(1000 * 2.5e-6 + 500 * 10e-6));
    CHECK(r.used.priced);
    CHECK(server.request_count() == 1);
    CHECK(b.name() == "openai:gpt-4o@" + server.base_url());
    CHECK(!contains(b.name(), k_key));
    CHECK(b.request_params().at("model") == "gpt-4o");
    h.check_logs_clean();
}

TEST_CASE("max_completion_tokens and seed are sent when asked, an unknown model is marked unpriced") {
    fake_openai_server server([](const auto& req, httplib::Response& res, int) {
        const bool ok = req.body.contains("max_completion_tokens") && !req.body.contains("max_tokens") && req.body.at("seed") == 42;
        res.status = ok ? 200 : 400;
        res.set_content(ok ? chat_reply({"x"}) : error_body("bad fields", "invalid_request_error"), "application/json");
    });
    harness h;
    auto o = h.options(server.base_url());
    o.use_max_completion_tokens = true;
    o.seed = 42;
    o.model = "my-local-model";
    openai_backend b(o);
    const reply_set r = b.complete(demo_conversation(), 1);
    CHECK(r.choices.at(0).text == "x");
    CHECK_FALSE(r.used.priced);
    CHECK(r.used.cost_usd == 0);
}

TEST_CASE("n > 1 on a server that supports it: one request, n choices") {
    fake_openai_server server([](const auto& req, httplib::Response& res, int) {
        const int n = req.body.value("n", 1);
        std::vector<std::string> t;
        for (int i = 0; i < n; ++i) t.push_back("sample " + std::to_string(i));
        res.set_content(chat_reply(t), "application/json");
    });
    harness h;
    openai_backend b(h.options(server.base_url()));
    const reply_set r = b.complete(demo_conversation(), 3);
    REQUIRE(r.choices.size() == 3);
    CHECK(r.choices[2].text == "sample 2");
    CHECK(server.request_count() == 1);
    CHECK(server.requests()[0].body.at("n") == 3);
    CHECK(b.n_support() == "multi");
    CHECK(h.sleeps.empty());
}

TEST_CASE("n > 1 refused with HTTP 500 (llama.cpp): sequential single requests with distinct seeds") {
    fake_openai_server server([](const auto& req, httplib::Response& res, int) {
        if (req.body.value("n", 1) > 1) {
            res.status = 500;
            res.set_content(R"({"error":{"code":500,"message":"Only one completion choice is allowed","type":"server_error"}})",
                            "application/json");
            return;
        }
        res.set_content(chat_reply({"seed " + std::to_string(req.body.value("seed", -1))}), "application/json");
    });
    harness h;
    auto o = h.options(server.base_url());
    o.seed = 7;
    openai_backend b(o);
    const reply_set r = b.complete(demo_conversation(), 3);
    REQUIRE(r.choices.size() == 3);
    CHECK(r.choices[0].text == "seed 7");
    CHECK(r.choices[1].text == "seed 8");
    CHECK(r.choices[2].text == "seed 9");
    CHECK(server.request_count() == 4);  // the refused one and three singles
    CHECK(b.n_support() == "single");
    CHECK(r.used.prompt_tokens == 3000);  // summed over the three answered requests
    CHECK(h.sleeps.empty());              // a refusal of n is not waited on
    bool logged = false;
    for (const auto& l : h.logs) logged = logged || contains(l, "refused n = 3");
    CHECK(logged);

    // The backend remembers: the next call goes straight to single requests.
    const reply_set r2 = b.complete(demo_conversation(), 2);
    CHECK(r2.choices.size() == 2);
    CHECK(server.request_count() == 6);
    for (const auto& q : server.requests()) CHECK(q.authorization == "Bearer " + k_key);
    h.check_logs_clean();
}

TEST_CASE("n ignored (Ollama returns one choice): asked again until n choices are in") {
    fake_openai_server server([](const auto&, httplib::Response& res, int i) {
        res.set_content(chat_reply({"only one, call " + std::to_string(i)}), "application/json");
    });
    harness h;
    openai_backend b(h.options(server.base_url()));
    const reply_set r = b.complete(demo_conversation(), 3);
    REQUIRE(r.choices.size() == 3);
    CHECK(r.choices[0].text == "only one, call 0");
    CHECK(r.choices[2].text == "only one, call 2");
    CHECK(server.request_count() == 3);
    const auto reqs = server.requests();
    CHECK(reqs[0].body.at("n") == 3);
    CHECK_FALSE(reqs[1].body.contains("n"));
    CHECK(b.n_support() == "single");
}

TEST_CASE("429 with Retry-After: 1 s, then success, the wait is the server's") {
    fake_openai_server server([](const auto&, httplib::Response& res, int i) {
        if (i == 0) {
            res.status = 429;
            res.set_header("Retry-After", "1");
            res.set_content(error_body("Rate limit reached for gpt-4o", "requests", "rate_limit_exceeded"), "application/json");
            return;
        }
        res.set_content(chat_reply({"after the wait"}), "application/json");
    });
    harness h;
    openai_backend b(h.options(server.base_url()));
    const reply_set r = b.complete(demo_conversation(), 1);
    CHECK(r.choices.at(0).text == "after the wait");
    CHECK(server.request_count() == 2);
    REQUIRE(h.sleeps.size() == 1);
    CHECK(h.sleeps[0] == std::chrono::milliseconds(1000));
    REQUIRE(!h.logs.empty());
    CHECK(contains(h.logs[0], "HTTP 429"));
    CHECK(contains(h.logs[0], "Rate limit reached"));
    CHECK(contains(h.logs[0], "Retry-After"));
    h.check_logs_clean();
}

TEST_CASE("429 with Retry-After as an HTTP date, and retry-after-ms preferred when given") {
    fake_openai_server server([](const auto&, httplib::Response& res, int i) {
        if (i == 0) {
            const std::time_t t = std::time(nullptr) + 3;
            std::tm tm{};
            gmtime_r(&t, &tm);
            char buf[64];
            std::strftime(buf, sizeof buf, "%a, %d %b %Y %H:%M:%S GMT", &tm);
            res.status = 503;
            res.set_header("Retry-After", buf);
            res.set_content("Service Unavailable", "text/plain");
            return;
        }
        if (i == 1) {
            res.status = 429;
            res.set_header("Retry-After", "7");
            res.set_header("retry-after-ms", "250");
            res.set_content(error_body("slow down", "requests"), "application/json");
            return;
        }
        res.set_content(chat_reply({"ok"}), "application/json");
    });
    harness h;
    openai_backend b(h.options(server.base_url()));
    CHECK(b.complete(demo_conversation(), 1).choices.at(0).text == "ok");
    REQUIRE(h.sleeps.size() == 2);
    // A date 3 s ahead, read back with a one-second clock: between 1 and 3 s.
    CHECK(h.sleeps[0] >= std::chrono::milliseconds(1000));
    CHECK(h.sleeps[0] <= std::chrono::milliseconds(3000));
    CHECK(h.sleeps[1] == std::chrono::milliseconds(250));
}

TEST_CASE("500 twice, then success: exponential backoff with jitter") {
    fake_openai_server server([](const auto&, httplib::Response& res, int i) {
        if (i < 2) {
            res.status = 500;
            res.set_content(R"({"error":{"message":"The server had an error while processing your request.","type":"server_error"}})",
                            "application/json");
            return;
        }
        res.set_content(chat_reply({"third time"}), "application/json");
    });
    harness h;
    openai_backend b(h.options(server.base_url()));
    CHECK(b.complete(demo_conversation(), 1).choices.at(0).text == "third time");
    CHECK(server.request_count() == 3);
    REQUIRE(h.sleeps.size() == 2);
    // initial_backoff 1 s: the k-th wait lies in [0.5, 1) * 2^(k-1) s.
    CHECK(h.sleeps[0] >= std::chrono::milliseconds(500));
    CHECK(h.sleeps[0] <= std::chrono::milliseconds(1000));
    CHECK(h.sleeps[1] >= std::chrono::milliseconds(1000));
    CHECK(h.sleeps[1] <= std::chrono::milliseconds(2000));
}

TEST_CASE("5xx every time: gives up at max_attempts with the status and the server's message") {
    fake_openai_server server([](const auto&, httplib::Response& res, int) {
        res.status = 503;
        res.set_content(error_body("The engine is currently overloaded", "server_error"), "application/json");
    });
    harness h;
    auto o = h.options(server.base_url());
    o.retry.max_attempts = 3;
    openai_backend b(o);
    const std::string what = expect_vlm_error([&] { b.complete(demo_conversation(), 1); }, "elemental.vlm.http_503");
    CHECK(contains(what, "HTTP 503"));
    CHECK(contains(what, "currently overloaded"));
    CHECK(contains(what, "3 attempts"));
    CHECK(server.request_count() == 3);
    CHECK(h.sleeps.size() == 2);
}

TEST_CASE("a Retry-After beyond the wait budget ends the retries at once") {
    fake_openai_server server([](const auto&, httplib::Response& res, int) {
        res.status = 429;
        res.set_header("Retry-After", "3600");
        res.set_content(error_body("Rate limit reached for requests per day", "requests"), "application/json");
    });
    harness h;
    auto o = h.options(server.base_url());
    o.retry.max_total_wait_s = 60;
    openai_backend b(o);
    const std::string what = expect_vlm_error([&] { b.complete(demo_conversation(), 1); }, "elemental.vlm.http_429");
    CHECK(contains(what, "max_total_wait_s"));
    CHECK(contains(what, "Retry-After 3600 s"));
    CHECK(server.request_count() == 1);
    CHECK(h.sleeps.empty());
}

TEST_CASE("a timeout: the whole-request limit, retried, then a clear error") {
    fake_openai_server* srv = nullptr;
    fake_openai_server server([&srv](const auto&, httplib::Response& res, int) {
        srv->stall(3000);  // a model that does not answer in time
        res.set_content(chat_reply({"too late"}), "application/json");
    });
    srv = &server;
    harness h;
    auto o = h.options(server.base_url());
    o.total_timeout_s = 0.3;
    o.retry.max_attempts = 2;
    openai_backend b(o);
    const std::string what = expect_vlm_error([&] { b.complete(demo_conversation(), 1); }, "elemental.vlm.timeout");
    CHECK(contains(what, "total_timeout_s"));
    CHECK(contains(what, "2 attempts"));
    CHECK(server.request_count() == 2);
    CHECK(h.sleeps.size() == 1);
}

TEST_CASE("a transport error (nothing listening): retried, then a clear error") {
    int port;
    {
        fake_openai_server gone([](const auto&, httplib::Response&, int) {});
        port = gone.port();
    }
    harness h;
    auto o = h.options("http://127.0.0.1:" + std::to_string(port) + "/v1");
    o.retry.max_attempts = 3;
    openai_backend b(o);
    const std::string what = expect_vlm_error([&] { b.complete(demo_conversation(), 1); }, "elemental.vlm.transport");
    CHECK(contains(what, "3 attempts"));
    CHECK(h.sleeps.size() == 2);
}

TEST_CASE("malformed and truncated JSON: retried (asking again may mend it), then a clear error with the status") {
    fake_openai_server server([](const auto&, httplib::Response& res, int) {
        res.set_content(R"({"id":"x","choices":[{"index":0,"message":{"role":"assistant","content":"void compute_fe)",
                        "application/json");
    });
    harness h;
    auto o = h.options(server.base_url());
    o.retry.max_attempts = 3;
    openai_backend b(o);
    const std::string what = expect_vlm_error([&] { b.complete(demo_conversation(), 1); }, "elemental.vlm.malformed_reply");
    CHECK(contains(what, "HTTP 200"));
    CHECK(contains(what, "not valid JSON"));
    CHECK(contains(what, "3 attempts"));
    CHECK(server.request_count() == 3);
    CHECK(h.sleeps.size() == 2);
}

TEST_CASE("a 200 that is not a reply (an error object, not an object) is retried, and a good reply then ends the call") {
    for (const std::string& bad : {std::string(R"({"error":{"message":"model is loading","type":"server_error"}})"), std::string("[1,2,3]")}) {
        CAPTURE(bad);
        fake_openai_server server([&](const auto&, httplib::Response& res, int i) {
            res.set_content(i == 0 ? bad : chat_reply({"void compute_feature"}), "application/json");
        });
        harness h;
        openai_backend b(h.options(server.base_url()));
        const reply_set r = b.complete(demo_conversation(), 1);
        REQUIRE(r.choices.size() == 1);
        CHECK(r.choices[0].usable());
        CHECK(r.choices[0].text == "void compute_feature");
        CHECK(server.request_count() == 2);
        CHECK(h.sleeps.size() == 1);
    }
}

TEST_CASE("a choice without a usable reply fails only its sample, and the other choices of the call are used") {
    // One call for n = 6: a good choice beside one filtered, one cut off at max_tokens, one
    // empty, one refused and one without a message. Before, the first bad choice threw and the
    // whole call (all six samples) was lost.
    const std::string body = R"({"choices":[
        {"index":0,"message":{"role":"assistant","content":"GOOD"},"finish_reason":"stop"},
        {"index":1,"message":{"role":"assistant","content":"partial"},"finish_reason":"content_filter"},
        {"index":2,"message":{"role":"assistant","content":"```cpp\nvoid compute_feature(const float* obs_buf, elemental::Features& f) {\n  f(\"a\") ="},"finish_reason":"length"},
        {"index":3,"message":{"role":"assistant","content":null},"finish_reason":"stop"},
        {"index":4,"message":{"role":"assistant","content":null,"refusal":"I can't help with that."},"finish_reason":"stop"},
        {"index":5,"text":"legacy"}],
        "usage":{"prompt_tokens":10,"completion_tokens":20}})";
    fake_openai_server server([&](const auto&, httplib::Response& res, int) { res.set_content(body, "application/json"); });
    harness h;
    auto o = h.options(server.base_url());
    o.max_tokens = 300;
    openai_backend b(o);
    const reply_set r = b.complete(demo_conversation(), 6);
    CHECK(server.request_count() == 1);
    REQUIRE(r.choices.size() == 6);
    CHECK(r.choices[0].usable());
    CHECK(r.choices[0].text == "GOOD");
    const std::vector<std::string> tags = {"", choice_faults::content_filter, choice_faults::length, choice_faults::empty_content,
                                           choice_faults::refusal, choice_faults::malformed_choice};
    for (std::size_t i = 1; i < 6; ++i) {
        CAPTURE(i);
        CHECK_FALSE(r.choices[i].usable());
        CHECK(r.choices[i].fault == tags[i]);
    }
    CHECK(contains(r.choices[1].fault_text, "content filter"));
    CHECK(contains(r.choices[2].fault_text, "max_tokens = 300"));
    CHECK(contains(r.choices[2].text, "compute_feature"));  // what the model did send is kept
    CHECK(contains(r.choices[4].fault_text, "I can't help with that."));
    CHECK(r.used.prompt_tokens == 10);
    // As a reply string (what a loop gets), the fault reads back with the model's own text.
    const std::string s = reply_string(r.choices[2]);
    const auto f = parse_faulty_reply(s);
    REQUIRE(f.has_value());
    CHECK(f->tag == choice_faults::length);
    CHECK(f->model_text == r.choices[2].text);
    CHECK_FALSE(parse_faulty_reply(reply_string(r.choices[0])).has_value());
    h.check_logs_clean();
}

TEST_CASE("no choices at all (\"choices\": [] or none): one failed sample per sample asked for, one request") {
    for (const std::string& body : {std::string(R"({"choices":[]})"), std::string(R"({"id":"x","object":"chat.completion"})")}) {
        CAPTURE(body);
        fake_openai_server server([&](const auto&, httplib::Response& res, int) { res.set_content(body, "application/json"); });
        harness h;
        openai_backend b(h.options(server.base_url()));
        const reply_set r = b.complete(demo_conversation(), 3);
        CHECK(server.request_count() == 1);
        REQUIRE(r.choices.size() == 3);
        for (const auto& c : r.choices) {
            CHECK(c.fault == choice_faults::missing_choices);
            CHECK(contains(c.fault_text, "no choices"));
        }
        CHECK(b.n_support() == "unknown");  // an empty reply says nothing about n
    }
}

TEST_CASE("an HTML page at 200 is not retried: a wrong base_url does not mend by waiting") {
    fake_openai_server server([](const auto&, httplib::Response& res, int) {
        res.set_content("<!DOCTYPE html><html><body>LM Studio</body></html>", "text/html");
    });
    harness h;
    openai_backend b(h.options(server.base_url()));
    const std::string what = expect_vlm_error([&] { b.complete(demo_conversation(), 1); }, "elemental.vlm.malformed_reply");
    CHECK(contains(what, "HTML"));
    CHECK(server.request_count() == 1);
}

TEST_CASE("401: not retried, says what to check, and the key never appears even when echoed") {
    fake_openai_server server([](const auto& req, httplib::Response& res, int) {
        res.status = 401;
        // A careless server echoing the credential it was given.
        res.set_content(error_body("Incorrect API key provided: " + req.authorization.substr(7) + " (" + req.authorization + ")",
                                   "invalid_request_error", "invalid_api_key"),
                        "application/json");
    });
    harness h;
    openai_backend b(h.options(server.base_url()));
    const std::string what = expect_vlm_error([&] { b.complete(demo_conversation(), 1); }, "elemental.vlm.http_401");
    CHECK(contains(what, "HTTP 401"));
    CHECK(contains(what, "Incorrect API key provided"));
    CHECK(contains(what, "[redacted]"));
    CHECK(contains(what, "OPENAI_API_KEY"));
    CHECK(!contains(what, "SECRET"));
    CHECK(server.request_count() == 1);
    CHECK(h.sleeps.empty());
    h.check_logs_clean();
}

TEST_CASE("a quota error (429 insufficient_quota) is not retried") {
    fake_openai_server server([](const auto&, httplib::Response& res, int) {
        res.status = 429;
        res.set_header("Retry-After", "1");
        res.set_content(error_body("You exceeded your current quota, please check your plan and billing details.",
                                   "insufficient_quota", "insufficient_quota"),
                        "application/json");
    });
    harness h;
    openai_backend b(h.options(server.base_url()));
    const std::string what = expect_vlm_error([&] { b.complete(demo_conversation(), 3); }, "elemental.vlm.quota");
    CHECK(contains(what, "HTTP 429"));
    CHECK(contains(what, "exceeded your current quota"));
    CHECK(server.request_count() == 1);
    CHECK(h.sleeps.empty());
}

TEST_CASE("400, 403 and 404 are not retried, a wrong base URL says so") {
    for (int status : {400, 403, 404}) {
        CAPTURE(status);
        fake_openai_server server([status](const auto&, httplib::Response& res, int) {
            res.status = status;
            res.set_content(error_body("refused by the test", "invalid_request_error"), "application/json");
        });
        harness h;
        openai_backend b(h.options(server.base_url()));
        const std::string what = expect_vlm_error([&] { b.complete(demo_conversation(), 1); },
                                                  "elemental.vlm.http_" + std::to_string(status));
        CHECK(contains(what, "refused by the test"));
        CHECK(server.request_count() == 1);
        CHECK(h.sleeps.empty());
    }
    fake_openai_server server([](const auto&, httplib::Response& res, int) { res.set_content(chat_reply({"x"}), "application/json"); });
    harness h;
    openai_backend b(h.options("http://127.0.0.1:" + std::to_string(server.port())));  // no /v1
    const std::string what = expect_vlm_error([&] { b.complete(demo_conversation(), 1); }, "elemental.vlm.http_404");
    CHECK(contains(what, "/v1"));
}

TEST_CASE("a local server without a key gets no Authorization header") {
    fake_openai_server server([](const auto& req, httplib::Response& res, int) {
        res.set_content(chat_reply({req.authorization.empty() ? "no header" : "header"}), "application/json");
    });
    harness h;
    auto o = h.options(server.base_url());
    o.api_key.clear();
    openai_backend b(o);
    CHECK(b.complete(demo_conversation(), 1).choices.at(0).text == "no header");
}

TEST_CASE("bad input is refused before anything is sent") {
    fake_openai_server server([](const auto&, httplib::Response& res, int) { res.set_content(chat_reply({"x"}), "application/json"); });
    harness h;
    openai_backend b(h.options(server.base_url()));
    conversation bad_role = {text_message("tool", "hi")};
    expect_vlm_error([&] { b.complete(bad_role, 1); }, "elemental.vlm.bad_request");
    conversation not_png = {message{"user", {image_part("GIF89a....")}}};
    expect_vlm_error([&] { b.complete(not_png, 1); }, "elemental.vlm.bad_image");
    expect_vlm_error([&] { b.complete(demo_conversation(), 0); }, "elemental.vlm.bad_request");
    CHECK(server.request_count() == 0);
}

TEST_CASE("options from config and environment, keys stay out of configs and names") {
    auto env = [](const std::string& k) -> std::optional<std::string> {
        if (k == "OPENAI_BASE_URL") return std::string("http://localhost:11434/v1");
        if (k == "OPENAI_API_KEY") return k_key;
        if (k == "MY_KEY") return std::string("sk-other-key-abcdefgh");
        return std::nullopt;
    };
    const openai_options d = openai_options::from_config(nullptr, env);
    CHECK(d.base_url == "http://localhost:11434/v1");
    CHECK(d.api_key == k_key);
    CHECK(d.model == "gpt-4o");
    CHECK_FALSE(d.seed.has_value());

    const auto j = nlohmann::json::parse(R"({"base_url":"http://user:pw@127.0.0.1:8000/v1/","model":"qwen2.5-vl","temperature":0.2,
        "max_tokens":2048,"seed":null,"api_key_env":"MY_KEY","max_attempts":3,"total_timeout_s":60,
        "prices":{"qwen2.5-vl":{"input_per_mtok":0.1,"output_per_mtok":0.2}}})");
    const openai_options o = openai_options::from_config(j, env);
    CHECK(o.base_url == "http://user:pw@127.0.0.1:8000/v1/");
    CHECK(o.api_key == "sk-other-key-abcdefgh");
    CHECK(o.model == "qwen2.5-vl");
    CHECK(o.retry.max_attempts == 3);
    CHECK(o.prices.find("qwen2.5-vl")->output_per_mtok == 0.2);
    openai_backend b(o);
    CHECK(b.name() == "openai:qwen2.5-vl@http://127.0.0.1:8000/v1");  // credentials in the URL are not shown

    CHECK(openai_options::from_config(nlohmann::json::parse(R"({"seed":5})"), env).seed == 5);
    CHECK_THROWS_WITH_AS(openai_options::from_config(nlohmann::json::parse(R"({"api_key":"sk-123"})"), env),
                         doctest::Contains("[elemental.config.secret]"), config_error);
    CHECK_THROWS_WITH_AS(openai_options::from_config(nlohmann::json::parse(R"({"modle":"gpt-4o"})"), env),
                         doctest::Contains("vlm.openai.modle"), config_error);
    CHECK_THROWS_WITH_AS(openai_options::from_config(nlohmann::json::parse(R"({"temperature":3})"), env),
                         doctest::Contains("[elemental.config.range]"), config_error);

    auto no_env = [](const std::string&) -> std::optional<std::string> { return std::nullopt; };
    const openai_options none = openai_options::from_config(nullptr, no_env);
    CHECK(none.base_url == "https://api.openai.com/v1");
    CHECK_THROWS_WITH_AS(openai_backend{none}, doctest::Contains("[elemental.vlm.no_key]"), vlm_error);
    openai_options ftp = none;
    ftp.base_url = "ftp://example.org/v1";
    CHECK_THROWS_WITH_AS(openai_backend{ftp}, doctest::Contains("[elemental.config.url]"), config_error);
}

namespace {
/// A TCP listener on 127.0.0.1 that accepts and closes at once: a server that dies mid-request.
class hang_up_server {
public:
    hang_up_server() {
        fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
        sockaddr_in a{};
        a.sin_family = AF_INET;
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        a.sin_port = 0;
        REQUIRE(::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
        REQUIRE(::listen(fd_, 8) == 0);
        socklen_t len = sizeof a;
        ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
        port_ = ntohs(a.sin_port);
        thread_ = std::thread([this] {
            for (;;) {
                const int c = ::accept(fd_, nullptr, nullptr);
                if (c < 0) return;
                if (stop_) {
                    ::close(c);
                    return;
                }
                ++accepted_;
                char buf[256];
                (void)::recv(c, buf, sizeof buf, 0);  // read the start of the request, then hang up
                ::close(c);
            }
        });
    }
    ~hang_up_server() {
        stop_ = true;
        ::shutdown(fd_, SHUT_RDWR);
        ::close(fd_);
        thread_.join();
    }
    [[nodiscard]] int port() const { return port_; }
    [[nodiscard]] int accepted() const { return accepted_; }

private:
    int fd_ = -1;
    int port_ = 0;
    std::atomic<bool> stop_{false};
    std::atomic<int> accepted_{0};
    std::thread thread_;
};
} // namespace

TEST_CASE("a server that hangs up without answering: retried as a transport error") {
    hang_up_server server;
    harness h;
    auto o = h.options("http://127.0.0.1:" + std::to_string(server.port()) + "/v1");
    o.retry.max_attempts = 2;
    openai_backend b(o);
    const std::string what = expect_vlm_error([&] { b.complete(demo_conversation(), 1); }, "elemental.vlm.transport");
    CHECK(contains(what, "2 attempts"));
    CHECK(server.accepted() == 2);
    CHECK(h.sleeps.size() == 1);
}

TEST_CASE("a reply larger than max_reply_bytes is refused") {
    fake_openai_server server([](const auto&, httplib::Response& res, int) {
        res.set_content(chat_reply({std::string(100000, 'x')}), "application/json");
    });
    harness h;
    auto o = h.options(server.base_url());
    o.max_reply_bytes = 4096;
    openai_backend b(o);
    expect_vlm_error([&] { b.complete(demo_conversation(), 1); }, "elemental.vlm.reply_too_large");
    CHECK(server.request_count() == 1);
}

TEST_CASE("an event stream sent although stream=false is assembled, an HTML page gets a base_url hint") {
    fake_openai_server server([](const auto& req, httplib::Response& res, int i) {
        CHECK(req.body.at("stream") == false);
        if (i == 0) {
            res.set_content("data: {\"choices\":[{\"index\":0,\"delta\":{\"role\":\"assistant\",\"content\":\"void \"}}]}\n\n"
                            "data: {\"choices\":[{\"index\":0,\"delta\":{\"content\":\"compute_feature\"},\"finish_reason\":\"stop\"}]}\n\n"
                            "data: {\"choices\":[],\"usage\":{\"prompt_tokens\":7,\"completion_tokens\":3}}\n\n"
                            "data: [DONE]\n\n",
                            "text/event-stream");
            return;
        }
        res.set_content("<!DOCTYPE html><html><body>LM Studio</body></html>", "text/html");
    });
    harness h;
    openai_backend b(h.options(server.base_url()));
    const reply_set r = b.complete(demo_conversation(), 1);
    CHECK(r.choices.at(0).text == "void compute_feature");
    CHECK(r.choices.at(0).finish_reason == "stop");
    CHECK(r.used.prompt_tokens == 7);
    const std::string what = expect_vlm_error([&] { b.complete(demo_conversation(), 1); }, "elemental.vlm.malformed_reply");
    CHECK(contains(what, "HTML"));
    CHECK(contains(what, "/v1"));
}

TEST_CASE("a pasted endpoint URL and a key with a trailing newline still work, missing usage is unpriced") {
    fake_openai_server server([](const auto& req, httplib::Response& res, int) {
        const bool ok = req.authorization == "Bearer " + k_key;
        res.status = ok ? 200 : 401;
        res.set_content(ok ? R"({"choices":[{"index":0,"message":{"role":"assistant","content":"fine"},"finish_reason":"stop"}]})"
                           : error_body("bad key", "invalid_request_error"),
                        "application/json");
    });
    harness h;
    auto o = h.options(server.base_url() + "/chat/completions/");
    o.api_key = k_key + "\n";
    openai_backend b(o);
    const reply_set r = b.complete(demo_conversation(), 1);
    CHECK(r.choices.at(0).text == "fine");
    CHECK(server.requests().at(0).path == "/v1/chat/completions");
    CHECK_FALSE(r.used.priced);  // gpt-4o has a price, but the server did not report usage
}

namespace {
/// Sets an environment variable for one scope.
class scoped_env {
public:
    scoped_env(const char* name, const char* value) : name_(name) {
        if (const char* old = std::getenv(name)) old_ = old;
        ::setenv(name, value, 1);
    }
    ~scoped_env() {
        if (old_) ::setenv(name_, old_->c_str(), 1);
        else ::unsetenv(name_);
    }

private:
    const char* name_;
    std::optional<std::string> old_;
};
} // namespace

TEST_CASE("proxies come from the environment, as curl reads them, but loopback is reached directly") {
    // The test server plays the proxy: a proxied request arrives with the target's absolute URL.
    fake_openai_server proxy([](const auto&, httplib::Response& res, int) { res.set_content(chat_reply({"direct"}), "application/json"); });
    const std::string proxy_url = "http://127.0.0.1:" + std::to_string(proxy.port());
    scoped_env a("http_proxy", proxy_url.c_str());
    scoped_env b("no_proxy", "");
    scoped_env c("NO_PROXY", "");
    harness h;
    auto o = h.options("http://models.example.invalid/v1");
    o.retry.max_attempts = 1;
    openai_backend remote(o);
    expect_vlm_error([&] { remote.complete(demo_conversation(), 1); }, "elemental.vlm.http_404");
    REQUIRE(proxy.request_count() == 1);
    CHECK(contains(proxy.requests()[0].path, "models.example.invalid"));

    // A dead proxy in the environment does not stop a local server.
    scoped_env dead("http_proxy", "http://127.0.0.1:1");
    openai_backend local(h.options(proxy.base_url()));
    CHECK(local.complete(demo_conversation(), 1).choices.at(0).text == "direct");
}
