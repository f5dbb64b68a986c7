// fake_vlm_server: a small OpenAI-compatible server on 127.0.0.1 that answers
// POST /v1/chat/completions with feature functions written from the prompt's observation layout
// (the `obs_buf[B..E] name: meaning` lines of elemental's initial prompt), or with canned reply
// files. It is not a model: it exists to run `elemental ... --vlm openai` end to end on a machine
// without one, and to show how the client behaves against servers that refuse or ignore n or
// fail transiently.
//
//   ./fake_vlm_server --port 8099 --exit-after-s 600 &
//   OPENAI_BASE_URL=http://127.0.0.1:8099/v1 ./elemental run cartpole --vlm openai
//
// Options: --reply FILE (repeatable; served round-robin instead of the generated code),
// --refuse-n (HTTP 500 on n > 1, as llama.cpp), --ignore-n (one choice whatever n, as Ollama),
// --fail-first K (HTTP 503 with Retry-After: 1 for the first K requests), --require-key
// (answer 401 unless the Authorization header carries $FAKE_VLM_KEY), --max-requests N and
// --exit-after-s S (stop by themselves, so a script leaves nothing running).
// It prints "listening on http://127.0.0.1:PORT/v1" on stdout once it accepts connections
// (--port 0 picks a free port). Request bodies are summarised on stderr; headers never.
#include <elemental/util/atomic_file.hpp>

#include <CLI/CLI.hpp>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <cctype>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <mutex>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

struct field {
    std::string name;
    int begin = 0, end = 1;  // [begin, end)
};

/// The observation layout lines of the prompt: "obs_buf[3] name: ..." or "obs_buf[3..5] name: ...".
std::vector<field> parse_layout(const std::string& text) {
    static const std::regex line(R"(obs_buf\[(\d+)(?:\.\.(\d+))?\]\s+([A-Za-z0-9_\-\. ]+?)\s*:)");
    std::vector<field> out;
    std::set<std::pair<int, int>> seen;
    for (auto it = std::sregex_iterator(text.begin(), text.end(), line); it != std::sregex_iterator(); ++it) {
        field f;
        f.begin = std::stoi((*it)[1]);
        f.end = (*it)[2].matched ? std::stoi((*it)[2]) + 1 : f.begin + 1;
        if (f.end <= f.begin || !seen.insert({f.begin, f.end}).second) continue;
        for (char c : (*it)[3].str()) f.name += std::isalnum(static_cast<unsigned char>(c)) ? static_cast<char>(std::tolower(c)) : '_';
        out.push_back(f);
    }
    return out;
}

/// A feature function over the layout; `variant` picks the form (plain, squared, magnitude).
std::string feature_reply(const std::vector<field>& layout, int variant, int request, int choice) {
    std::ostringstream s;
    s << "Features written by fake_vlm_server (request " << request << ", choice " << choice
      << "): one bounded feature per observation field.\n\n```cpp\n#include <elemental/feature_api.hpp>\n\n"
      << "void compute_feature(const float* obs_buf, elemental::Features& f) {\n";
    std::set<std::string> names;
    int count = 0;
    auto unique = [&names](std::string n) {
        std::string u = n;
        for (int k = 2; !names.insert(u).second; ++k) u = n + "_" + std::to_string(k);
        return u;
    };
    for (const auto& f : layout) {
        if (count >= 48) break;
        if (f.end - f.begin == 1) {
            const std::string x = "obs_buf[" + std::to_string(f.begin) + "]";
            switch (variant % 3) {
            case 0: s << "    f(\"" << unique(f.name) << "\") = std::tanh(" << x << ");\n"; break;
            case 1: s << "    f(\"" << unique(f.name + "_sq") << "\") = std::tanh(" << x << " * " << x << ");\n"; break;
            default: s << "    f(\"" << unique(f.name + "_abs") << "\") = std::tanh(std::fabs(" << x << "));\n"; break;
            }
        } else {
            s << "    {\n        float sum = 0.0f;\n        for (int i = " << f.begin << "; i < " << f.end
              << "; ++i) sum += obs_buf[i] * obs_buf[i];\n        f(\"" << unique(f.name + "_norm")
              << "\") = std::tanh(std::sqrt(sum / " << (f.end - f.begin) << ".0f));\n    }\n";
        }
        ++count;
    }
    if (count == 0) s << "    f(\"obs0\") = std::tanh(obs_buf[0]);\n";
    s << "}\n```\n";
    return s.str();
}

std::string all_user_text(const nlohmann::json& body) {
    std::string t;
    if (!body.contains("messages") || !body.at("messages").is_array()) return t;
    for (const auto& m : body.at("messages")) {
        if (m.value("role", "") != "user" || !m.contains("content")) continue;
        const auto& c = m.at("content");
        if (c.is_string()) t += c.get<std::string>() + "\n";
        if (c.is_array())
            for (const auto& p : c)
                if (p.value("type", "") == "text") t += p.value("text", "") + "\n";
    }
    return t;
}

int count_images(const nlohmann::json& body) {
    int n = 0;
    if (!body.contains("messages")) return 0;
    for (const auto& m : body.at("messages"))
        if (m.contains("content") && m.at("content").is_array())
            for (const auto& p : m.at("content")) n += p.value("type", "") == "image_url" ? 1 : 0;
    return n;
}

std::string error_json(const std::string& message, const std::string& type) {
    return nlohmann::json{{"error", {{"message", message}, {"type", type}, {"code", nullptr}}}}.dump();
}

} // namespace

int main(int argc, char** argv) {
    CLI::App app{"fake_vlm_server: an OpenAI-compatible server with canned feature-function replies (not a model)"};
    int port = 8099;
    std::vector<std::string> reply_files;
    bool refuse_n = false, ignore_n = false, require_key = false;
    int fail_first = 0, max_requests = 0;
    double exit_after_s = 0;
    std::string model = "fake-vlm";
    app.add_option("--port", port, "port on 127.0.0.1 (0: any free port)")->check(CLI::Range(0, 65535));
    app.add_option("--reply", reply_files, "a reply text file, served round-robin (repeatable)")->check(CLI::ExistingFile);
    app.add_flag("--refuse-n", refuse_n, "answer HTTP 500 to n > 1 (llama.cpp)");
    app.add_flag("--ignore-n", ignore_n, "return one choice whatever n (Ollama)");
    app.add_option("--fail-first", fail_first, "answer HTTP 503 (Retry-After: 1) to the first K requests")->check(CLI::NonNegativeNumber);
    app.add_flag("--require-key", require_key, "answer 401 unless 'Authorization: Bearer $FAKE_VLM_KEY'");
    app.add_option("--max-requests", max_requests, "stop after N chat requests (0: no limit)")->check(CLI::NonNegativeNumber);
    app.add_option("--exit-after-s", exit_after_s, "stop after S seconds (0: run until killed)")->check(CLI::NonNegativeNumber);
    app.add_option("--model", model, "model name reported in replies");
    CLI11_PARSE(app, argc, argv);

    std::vector<std::string> canned;
    for (const auto& f : reply_files) canned.push_back(elemental::read_file(f));
    const char* key_env = std::getenv("FAKE_VLM_KEY");
    const std::string key = key_env ? key_env : "";
    if (require_key && key.empty()) {
        std::cerr << "fake_vlm_server: --require-key needs FAKE_VLM_KEY in the environment\n";
        return 2;
    }

    std::signal(SIGPIPE, SIG_IGN);
    httplib::Server svr;
    std::atomic<int> requests{0};
    std::mutex out_mu;
    // Stopping: the main thread waits for a request (limit reached, time up, listener ended),
    // then stops the server and joins, so nothing outlives `svr`.
    std::mutex stop_mu;
    std::condition_variable stop_cv;
    bool stop_requested = false;
    auto request_stop = [&] {
        std::lock_guard lock(stop_mu);
        stop_requested = true;
        stop_cv.notify_all();
    };

    svr.Get("/v1/models", [&](const httplib::Request&, httplib::Response& res) {
        res.set_content(nlohmann::json{{"object", "list"}, {"data", {{{"id", model}, {"object", "model"}, {"owned_by", "elemental"}}}}}.dump(),
                        "application/json");
    });
    svr.Post("/v1/chat/completions", [&](const httplib::Request& req, httplib::Response& res) {
        const int index = requests.fetch_add(1);
        const nlohmann::json body = nlohmann::json::parse(req.body, nullptr, false);
        const int n = body.is_object() ? body.value("n", 1) : 1;
        {
            std::lock_guard lock(out_mu);
            std::cerr << "fake_vlm_server: request " << index << ": " << req.body.size() << " bytes, n = " << n
                      << ", images = " << (body.is_discarded() ? 0 : count_images(body)) << "\n";
        }
        auto finish = [&] {
            if (max_requests > 0 && index + 1 >= max_requests) request_stop();
        };
        if (require_key && req.get_header_value("Authorization") != "Bearer " + key) {
            res.status = 401;
            res.set_content(error_json("Incorrect API key provided.", "invalid_request_error"), "application/json");
            return finish();
        }
        if (body.is_discarded() || !body.is_object() || !body.contains("messages")) {
            res.status = 400;
            res.set_content(error_json("request body must be a JSON object with messages", "invalid_request_error"), "application/json");
            return finish();
        }
        if (index < fail_first) {
            res.status = 503;
            res.set_header("Retry-After", "1");
            res.set_content(error_json("fake_vlm_server: temporarily overloaded (--fail-first)", "server_error"), "application/json");
            return finish();
        }
        if (refuse_n && n > 1) {
            res.status = 500;
            res.set_content(R"({"error":{"code":500,"message":"Only one completion choice is allowed","type":"server_error"}})",
                            "application/json");
            return finish();
        }
        const int choices = ignore_n ? 1 : std::max(1, n);
        const auto layout = parse_layout(all_user_text(body));
        nlohmann::json ch = nlohmann::json::array();
        long completion_chars = 0;
        for (int i = 0; i < choices; ++i) {
            std::string text = canned.empty() ? feature_reply(layout, index + i, index, i)
                                              : canned[static_cast<std::size_t>(index + i) % canned.size()];
            completion_chars += static_cast<long>(text.size());
            ch.push_back({{"index", i}, {"message", {{"role", "assistant"}, {"content", std::move(text)}}}, {"finish_reason", "stop"}});
        }
        const long prompt_tokens = static_cast<long>(req.body.size() / 4);
        res.set_content(nlohmann::json{{"id", "chatcmpl-fake-" + std::to_string(index)},
                                       {"object", "chat.completion"},
                                       {"created", static_cast<long>(std::time(nullptr))},
                                       {"model", model},
                                       {"choices", ch},
                                       {"usage", {{"prompt_tokens", prompt_tokens}, {"completion_tokens", completion_chars / 4},
                                                  {"total_tokens", prompt_tokens + completion_chars / 4}}}}
                            .dump(),
                        "application/json");
        finish();
    });

    const int bound = port == 0 ? svr.bind_to_any_port("127.0.0.1") : (svr.bind_to_port("127.0.0.1", port) ? port : -1);
    if (bound <= 0) {
        std::cerr << "fake_vlm_server: cannot listen on 127.0.0.1:" << port << "\n";
        return 1;
    }
    std::thread listener([&] {
        svr.listen_after_bind();
        request_stop();
    });
    while (!svr.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    std::cout << "listening on http://127.0.0.1:" << bound << "/v1" << std::endl;
    {
        std::unique_lock lock(stop_mu);
        if (exit_after_s > 0)
            stop_cv.wait_for(lock, std::chrono::duration<double>(exit_after_s), [&] { return stop_requested; });
        else
            stop_cv.wait(lock, [&] { return stop_requested; });
    }
    svr.stop();
    listener.join();
    std::cerr << "fake_vlm_server: stopped after " << requests.load() << " chat requests\n";
    return 0;
}
