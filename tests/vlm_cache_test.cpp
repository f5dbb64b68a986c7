// Record and replay (cache.hpp): a run recorded against a real local server replays the same
// replies with the server gone; an unseen request fails with its hash; identical requests are
// answered in the order they were recorded; a resumed recording does not pay twice; nothing
// recorded holds the key.
#include "vlm_test_server.hpp"

#include <elemental/vlm/cache.hpp>
#include <elemental/vlm/openai.hpp>

#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

using namespace elemental;
using namespace elemental::vlm;
namespace fs = std::filesystem;

namespace {

const std::string k_key = "sk-cache-test-SECRET-abcdef0123456789";

std::string png(char fill) {
    std::string s("\x89PNG\r\n\x1a\n", 8);
    s.append(200, fill);
    return s;
}

conversation ask(const std::string& text, char image_fill = 'a', const std::string& detail = "high") {
    return {text_message("system", "You write feature functions."),
            message{"user", {text_part(text), image_part(png(image_fill), detail)}}};
}

/// A fresh directory under the build tree.
fs::path scratch(const std::string& name) {
    const fs::path p = fs::path(ELEMENTAL_TEST_BINARY_DIR) / "vlm_cache_scratch" / (name + "." + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

/// A backend that answers "call K choice I" and counts its calls.
class counting_backend : public backend {
public:
    explicit counting_backend(int* calls, double temperature = 1.0) : calls_(calls), temperature_(temperature) {}
    reply_set complete(const conversation&, int n) override {
        reply_set r;
        for (int i = 0; i < n; ++i) r.choices.push_back({"call " + std::to_string(*calls_) + " choice " + std::to_string(i), "stop", {}, {}});
        r.used = {10, 20, 0.5, true};
        ++*calls_;
        return r;
    }
    std::string name() const override { return "counting"; }
    nlohmann::json request_params() const override { return {{"backend", "counting"}, {"temperature", temperature_}}; }

private:
    int* calls_;
    double temperature_;
};

std::vector<std::string> texts(const reply_set& r) {
    std::vector<std::string> v;
    for (const auto& c : r.choices) v.push_back(c.text);
    return v;
}

std::string slurp_tree(const fs::path& dir) {
    std::string all;
    for (const auto& e : fs::recursive_directory_iterator(dir))
        if (e.is_regular_file()) all += read_file(e.path());
    return all;
}

} // namespace

TEST_CASE("a run recorded against a real server replays the same replies with no server") {
    const fs::path run = scratch("record_replay");
    reply_set first, second;
    std::string hash_first;
    {
        elemental::test::fake_openai_server server([](const auto& req, httplib::Response& res, int i) {
            std::vector<std::string> t;
            for (int k = 0; k < req.body.value("n", 1); ++k) t.push_back("server reply " + std::to_string(i) + "." + std::to_string(k));
            res.set_content(elemental::test::chat_reply(t), "application/json");
        });
        openai_options o;
        o.base_url = server.base_url();
        o.api_key = k_key;
        o.log = [](const std::string&) {};
        recording_backend rec(std::make_unique<openai_backend>(o), run / recording_subdir);
        first = rec.complete(ask("draft features"), 2);
        second = rec.complete(ask("reflect on this feedback"), 1);
        CHECK(rec.name() == "openai:gpt-4o@" + server.base_url());
        CHECK(server.request_count() == 2);
        CHECK(first.used.prompt_tokens == 1000);
    }  // the server is gone from here on

    CHECK(first.request_hash.size() == 64);
    CHECK(fs::exists(run / "vlm" / "backend.json"));
    CHECK(fs::exists(run / "vlm" / "exchanges" / (first.request_hash + ".json")));
    CHECK(fs::exists(run / "vlm" / "images" / (sha256_hex(png('a')) + ".png")));
    CHECK(read_file(run / "vlm" / "images" / (sha256_hex(png('a')) + ".png")) == png('a'));
    const std::string everything = slurp_tree(run);
    CHECK(everything.find(k_key) == std::string::npos);
    CHECK(everything.find("SECRET") == std::string::npos);
    CHECK(everything.find(base64_encode(png('a'))) == std::string::npos);  // images by hash, not inline

    replay_backend replay(run);  // a run directory: finds run/vlm
    const reply_set r1 = replay.complete(ask("draft features"), 2);
    const reply_set r2 = replay.complete(ask("reflect on this feedback"), 1);
    CHECK(texts(r1) == texts(first));
    CHECK(texts(r2) == texts(second));
    CHECK(r1.request_hash == first.request_hash);
    CHECK(r1.used.cost_usd == 0);           // replaying costs nothing
    CHECK(r1.used.prompt_tokens == 0);
    CHECK(replay.name().rfind("replay:" + run.string() + " of openai:gpt-4o@http://127.0.0.1:", 0) == 0);  // names the model
    CHECK(replay.is_language_model());
    CHECK(replay.recorded_backends().at(0).rfind("openai:gpt-4o@http://127.0.0.1:", 0) == 0);
}

TEST_CASE("replay fails clearly, naming the hash, on a request it has not seen") {
    const fs::path dir = scratch("miss");
    int calls = 0;
    std::string recorded_hash;
    {
        recording_backend rec(std::make_unique<counting_backend>(&calls), dir);
        recorded_hash = rec.complete(ask("draft"), 3).request_hash;
    }
    replay_backend replay(dir);
    CHECK(replay.complete(ask("draft"), 3).choices.size() == 3);

    const std::string unseen = request_hash(canonical_request(counting_backend(&calls).request_params(), ask("draft", 'b'), 3));
    CHECK(unseen != recorded_hash);
    try {
        replay.complete(ask("draft", 'b'), 3);  // another image
        FAIL("expected a replay miss");
    } catch (const vlm_error& e) {
        CHECK(e.tag() == "elemental.vlm.replay_miss");
        CHECK(std::string(e.what()).find(unseen) != std::string::npos);
        CHECK(std::string(e.what()).find("1 recorded exchanges") != std::string::npos);
    }
    CHECK_THROWS_WITH_AS(replay.complete(ask("draft"), 2), doctest::Contains("[elemental.vlm.replay_miss]"), vlm_error);  // other n
    CHECK_THROWS_WITH_AS(replay.complete(ask("draft", 'a', "low"), 3), doctest::Contains("[elemental.vlm.replay_miss]"), vlm_error);
    CHECK_THROWS_WITH_AS(replay.complete(ask("Draft"), 3), doctest::Contains("[elemental.vlm.replay_miss]"), vlm_error);
    // Asked once more than recorded.
    CHECK_THROWS_WITH_AS(replay.complete(ask("draft"), 3), doctest::Contains("recorded 1 time(s)"), vlm_error);
    CHECK(calls == 1);
}

TEST_CASE("identical requests are answered in recorded order") {
    const fs::path dir = scratch("order");
    int calls = 0;
    std::vector<std::string> live;
    {
        recording_backend rec(std::make_unique<counting_backend>(&calls), dir);
        for (int i = 0; i < 3; ++i) live.push_back(rec.complete(ask("same prompt"), 1).choices.at(0).text);
    }
    CHECK(live == std::vector<std::string>{"call 0 choice 0", "call 1 choice 0", "call 2 choice 0"});
    replay_backend replay(dir);
    for (int i = 0; i < 3; ++i) CHECK(replay.complete(ask("same prompt"), 1).choices.at(0).text == live[i]);
}

TEST_CASE("a resumed recording serves what it already has and records the rest") {
    const fs::path dir = scratch("resume");
    int calls = 0;
    {
        recording_backend rec(std::make_unique<counting_backend>(&calls), dir);
        rec.complete(ask("iteration 1"), 2);
    }
    CHECK(calls == 1);
    {
        recording_backend rec(std::make_unique<counting_backend>(&calls), dir);
        const reply_set again = rec.complete(ask("iteration 1"), 2);  // paid for already
        CHECK(texts(again) == std::vector<std::string>{"call 0 choice 0", "call 0 choice 1"});
        CHECK(again.used.cost_usd == 0);
        CHECK(rec.served_from_cache() == 1);
        CHECK(calls == 1);
        const reply_set fresh = rec.complete(ask("iteration 2"), 1);
        CHECK(fresh.used.cost_usd == 0.5);
        CHECK(calls == 2);
    }
    {
        recording_backend no_reuse(std::make_unique<counting_backend>(&calls), dir, /*reuse=*/false);
        no_reuse.complete(ask("iteration 1"), 2);
        CHECK(calls == 3);
        CHECK(no_reuse.served_from_cache() == 0);
    }
}

TEST_CASE("the request hash covers the settings, a changed config still replays its own exchanges") {
    int calls = 0;
    const auto p1 = counting_backend(&calls, 1.0).request_params();
    const auto p2 = counting_backend(&calls, 0.7).request_params();
    CHECK(request_hash(canonical_request(p1, ask("x"), 1)) == request_hash(canonical_request(p1, ask("x"), 1)));
    CHECK(request_hash(canonical_request(p1, ask("x"), 1)) != request_hash(canonical_request(p2, ask("x"), 1)));

    const fs::path dir = scratch("params");
    {
        recording_backend a(std::make_unique<counting_backend>(&calls, 1.0), dir);
        a.complete(ask("first session"), 1);
    }
    {
        recording_backend b(std::make_unique<counting_backend>(&calls, 0.7), dir);  // resumed with another temperature
        b.complete(ask("second session"), 1);
    }
    const auto backends = nlohmann::json::parse(read_file(dir / "backend.json")).at("backends");
    CHECK(backends.size() == 2);
    replay_backend replay(dir);
    CHECK(replay.complete(ask("first session"), 1).choices.at(0).text == "call 0 choice 0");
    CHECK(replay.complete(ask("second session"), 1).choices.at(0).text == "call 1 choice 0");
}

TEST_CASE("recording a replay reproduces the recording") {
    const fs::path a = scratch("orig"), b = scratch("copy");
    int calls = 0;
    std::string h;
    {
        recording_backend rec(std::make_unique<counting_backend>(&calls), a);
        h = rec.complete(ask("p"), 2).request_hash;
    }
    {
        recording_backend rec(std::make_unique<replay_backend>(a), b);
        CHECK(rec.complete(ask("p"), 2).request_hash == h);
    }
    CHECK(fs::exists(b / "exchanges" / (h + ".json")));
    const auto ja = nlohmann::json::parse(read_file(a / "exchanges" / (h + ".json")));
    const auto jb = nlohmann::json::parse(read_file(b / "exchanges" / (h + ".json")));
    CHECK(ja.at("request") == jb.at("request"));
    CHECK(ja.at("replies")[0].at("choices") == jb.at("replies")[0].at("choices"));
}

TEST_CASE("replay of a directory without a recording, or a corrupt one, is a clear error") {
    const fs::path empty = scratch("empty");
    CHECK_THROWS_WITH_AS(replay_backend{empty}, doctest::Contains("[elemental.vlm.replay_dir]"), vlm_error);
    const fs::path dir = scratch("corrupt");
    int calls = 0;
    std::string h;
    {
        recording_backend rec(std::make_unique<counting_backend>(&calls), dir);
        h = rec.complete(ask("p"), 1).request_hash;
    }
    write_file_atomic(dir / "exchanges" / (h + ".json"), "{\"replies\": [");
    replay_backend replay(dir);
    CHECK_THROWS_WITH_AS(replay.complete(ask("p"), 1), doctest::Contains("[elemental.io.format]"), io_error);
}
