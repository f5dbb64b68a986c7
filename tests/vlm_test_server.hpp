#pragma once
// A real OpenAI-compatible HTTP server for the VLM tests: cpp-httplib on 127.0.0.1, an
// ephemeral port, in the test process on its own thread. Each test scripts the answers with a
// handler that sees the request index; the server keeps every request it received.
#include <httplib.h>
#include <nlohmann/json.hpp>

#include <condition_variable>
#include <csignal>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace elemental::test {

struct received_request {
    nlohmann::json body;         // parsed (null when it was not JSON)
    std::string raw_body;
    std::string authorization;   // the Authorization header as received
    std::string content_type;
    std::string path;
};

class fake_openai_server {
public:
    using handler = std::function<void(const received_request&, httplib::Response&, int index)>;

    explicit fake_openai_server(handler h) : handler_(std::move(h)) {
        std::signal(SIGPIPE, SIG_IGN);  // a client that timed out closes its socket under us
        svr_.Post(R"(.*)", [this](const httplib::Request& req, httplib::Response& res) {
            received_request r;
            r.raw_body = req.body;
            r.body = nlohmann::json::parse(req.body, nullptr, false);
            if (r.body.is_discarded()) r.body = nullptr;
            r.authorization = req.get_header_value("Authorization");
            r.content_type = req.get_header_value("Content-Type");
            r.path = req.path;
            int index;
            {
                std::lock_guard lock(mu_);
                index = static_cast<int>(requests_.size());
                requests_.push_back(r);
            }
            if (r.path != "/v1/chat/completions") {
                res.status = 404;
                res.set_content(R"({"error":{"message":"Unknown request URL: POST )" + r.path + R"(","type":"invalid_request_error"}})",
                                "application/json");
                return;
            }
            handler_(r, res, index);
        });
        port_ = svr_.bind_to_any_port("127.0.0.1");
        if (port_ <= 0) throw std::runtime_error("fake_openai_server: cannot bind 127.0.0.1");
        thread_ = std::thread([this] { svr_.listen_after_bind(); });
        while (!svr_.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    ~fake_openai_server() {
        {
            std::lock_guard lock(mu_);
            stopping_ = true;
        }
        cv_.notify_all();
        svr_.stop();
        thread_.join();
    }
    fake_openai_server(const fake_openai_server&) = delete;
    fake_openai_server& operator=(const fake_openai_server&) = delete;

    [[nodiscard]] int port() const { return port_; }
    [[nodiscard]] std::string base_url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/v1"; }
    [[nodiscard]] std::vector<received_request> requests() const {
        std::lock_guard lock(mu_);
        return requests_;
    }
    [[nodiscard]] int request_count() const {
        std::lock_guard lock(mu_);
        return static_cast<int>(requests_.size());
    }

    /// Blocks a handler for up to `ms` (returns early when the server shuts down): a slow model.
    void stall(int ms) {
        std::unique_lock lock(mu_);
        cv_.wait_for(lock, std::chrono::milliseconds(ms), [this] { return stopping_; });
    }

private:
    handler handler_;
    httplib::Server svr_;
    std::thread thread_;
    int port_ = 0;
    mutable std::mutex mu_;
    std::condition_variable cv_;
    bool stopping_ = false;
    std::vector<received_request> requests_;
};

/// A chat.completion body with one choice per text.
inline std::string chat_reply(const std::vector<std::string>& texts, const std::string& finish = "stop",
                              long prompt_tokens = 1000, long completion_tokens = 500) {
    nlohmann::json choices = nlohmann::json::array();
    for (std::size_t i = 0; i < texts.size(); ++i)
        choices.push_back({{"index", i}, {"message", {{"role", "assistant"}, {"content", texts[i]}}}, {"finish_reason", finish}});
    return nlohmann::json{{"id", "chatcmpl-test"},
                          {"object", "chat.completion"},
                          {"model", "gpt-4o"},
                          {"choices", choices},
                          {"usage", {{"prompt_tokens", prompt_tokens}, {"completion_tokens", completion_tokens},
                                     {"total_tokens", prompt_tokens + completion_tokens}}}}
        .dump();
}

/// An OpenAI-shaped error body.
inline std::string error_body(const std::string& message, const std::string& type, const std::string& code = "") {
    nlohmann::json e = {{"message", message}, {"type", type}};
    e["code"] = code.empty() ? nlohmann::json(nullptr) : nlohmann::json(code);
    return nlohmann::json{{"error", e}}.dump();
}

} // namespace elemental::test
