#pragma once
/// \file
/// What the model costs: a price table (USD per million tokens, per model, overridable from the
/// config) that backends use to price each call, and an `accounting` ledger that sums calls for
/// the run summary and answers whether `--max-cost` has been reached.
///
/// The budget is a *flag*, not an exception thrown from inside a call: a reply that has been paid
/// for is never thrown away. The loop asks `budget_reached()` after each completed unit of work
/// (a draft, a reflection), saves its state and stops with status "max_cost"; a resumed run
/// restores the ledger (`restore`) so the budget holds across sessions. Callers that prefer an
/// exception call `ensure_budget()` *before* spending, which throws `[elemental.vlm.max_cost]`.
#include <elemental/util/error.hpp>
#include <elemental/vlm/message.hpp>

#include <nlohmann/json.hpp>

#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace elemental::vlm {

/// USD per million tokens.
struct price {
    double input_per_mtok = 0;
    double output_per_mtok = 0;
};

/// Model name -> price. Lookup is exact, else the longest entry that is a prefix followed by '-'
/// (so "gpt-4o-2024-08-06" is priced as "gpt-4o" while "gpt-4o-mini" keeps its own entry).
/// Models without an entry (local servers) cost 0 and are marked `priced = false`.
class price_table {
public:
    /// OpenAI's list prices for the models a user is likely to name (standard tier, no cached
    /// input discount). Prices change: override them under `vlm.openai.prices` in the config.
    static price_table openai_defaults() {
        price_table t;
        t.set("gpt-4o", {2.50, 10.00});
        t.set("gpt-4o-mini", {0.15, 0.60});
        t.set("gpt-4.1", {2.00, 8.00});
        t.set("gpt-4.1-mini", {0.40, 1.60});
        t.set("gpt-4.1-nano", {0.10, 0.40});
        t.set("gpt-4-turbo", {10.00, 30.00});
        t.set("o4-mini", {1.10, 4.40});
        return t;
    }

    void set(const std::string& model, price p) { prices_[model] = p; }

    /// Adds or replaces entries from `{"model": {"input_per_mtok": x, "output_per_mtok": y}}`.
    void merge(const nlohmann::json& j, const std::string& where = "vlm.openai.prices") {
        if (j.is_null()) return;
        if (!j.is_object())
            throw config_error("elemental.config.type", where + " = " + j.dump() + " must be an object of model -> prices");
        for (auto it = j.begin(); it != j.end(); ++it) {
            const auto& v = it.value();
            auto num = [&](const char* k) {
                if (!v.is_object() || !v.contains(k) || !v.at(k).is_number() || v.at(k).get<double>() < 0)
                    throw config_error("elemental.config.type", where + "." + it.key() + " = " + v.dump() +
                                                                    " needs non-negative numbers input_per_mtok and output_per_mtok");
                return v.at(k).get<double>();
            };
            if (v.is_object())
                for (auto f = v.begin(); f != v.end(); ++f)
                    if (f.key() != "input_per_mtok" && f.key() != "output_per_mtok")
                        throw config_error("elemental.config.unknown_key", where + "." + it.key() + "." + f.key() + " is not a known setting");
            set(it.key(), {num("input_per_mtok"), num("output_per_mtok")});
        }
    }

    [[nodiscard]] std::optional<price> find(const std::string& model) const {
        if (auto it = prices_.find(model); it != prices_.end()) return it->second;
        const std::pair<const std::string, price>* best = nullptr;
        for (const auto& e : prices_)
            if (model.size() > e.first.size() && model.compare(0, e.first.size(), e.first) == 0 &&
                model[e.first.size()] == '-' && (!best || e.first.size() > best->first.size()))
                best = &e;
        if (best) return best->second;
        return std::nullopt;
    }

    /// The usage of a call with its estimated cost.
    [[nodiscard]] usage priced_usage(const std::string& model, long prompt_tokens, long completion_tokens) const {
        usage u;
        u.prompt_tokens = prompt_tokens;
        u.completion_tokens = completion_tokens;
        if (auto p = find(model)) {
            u.cost_usd = (prompt_tokens * p->input_per_mtok + completion_tokens * p->output_per_mtok) * 1e-6;
            u.priced = true;
        } else {
            u.priced = false;
        }
        return u;
    }

    [[nodiscard]] const std::map<std::string, price>& entries() const { return prices_; }

private:
    std::map<std::string, price> prices_;
};

/// One call as booked.
struct call_record {
    std::string label;         ///< what the call was for ("draft", "reflect 2", ...)
    std::string backend;       ///< backend::name()
    std::string request_hash;  ///< ties the call to its recorded exchange
    int choices = 0;
    usage used;
};

/// The run's ledger of VLM calls. Thread-safe.
class accounting {
public:
    /// `max_cost_usd` <= 0 means no limit.
    explicit accounting(double max_cost_usd = 0) : max_cost_usd_(max_cost_usd) {}
    accounting(const accounting&) = delete;
    accounting& operator=(const accounting&) = delete;

    /// Books one call.
    void add(const reply_set& r, std::string label = {}, std::string backend = {}) {
        std::lock_guard lock(mu_);
        calls_.push_back({std::move(label), std::move(backend), r.request_hash,
                          static_cast<int>(r.choices.size()), r.used});
        total_ += r.used;
    }

    [[nodiscard]] usage total() const {
        std::lock_guard lock(mu_);
        return total_;
    }
    [[nodiscard]] std::vector<call_record> calls() const {
        std::lock_guard lock(mu_);
        return calls_;
    }
    [[nodiscard]] double max_cost_usd() const noexcept { return max_cost_usd_; }

    /// True once the estimated total reached `max_cost_usd` (never with no limit).
    [[nodiscard]] bool budget_reached() const {
        std::lock_guard lock(mu_);
        return max_cost_usd_ > 0 && total_.cost_usd >= max_cost_usd_;
    }

    /// Throws `[elemental.vlm.max_cost]` when the budget is reached; call before spending.
    void ensure_budget() const {
        if (!budget_reached()) return;
        std::ostringstream s;
        s << "estimated VLM cost $" << total().cost_usd << " reached --max-cost $" << max_cost_usd_
          << "; the run stops here with its state saved (resume with a higher --max-cost)";
        throw vlm_error("elemental.vlm.max_cost", s.str());
    }

    /// The ledger for the run summary: totals, the limit and every call.
    [[nodiscard]] nlohmann::json to_json() const {
        std::lock_guard lock(mu_);
        nlohmann::json calls = nlohmann::json::array();
        int unpriced = 0;
        for (const auto& c : calls_) {
            calls.push_back({{"label", c.label}, {"backend", c.backend}, {"request_hash", c.request_hash},
                             {"choices", c.choices}, {"prompt_tokens", c.used.prompt_tokens},
                             {"completion_tokens", c.used.completion_tokens}, {"cost_usd", c.used.cost_usd},
                             {"priced", c.used.priced}});
            unpriced += c.used.priced ? 0 : 1;
        }
        return {{"calls", std::move(calls)},
                {"total", {{"calls", calls_.size()}, {"prompt_tokens", total_.prompt_tokens},
                           {"completion_tokens", total_.completion_tokens}, {"cost_usd", total_.cost_usd},
                           {"unpriced_calls", unpriced}}},
                {"max_cost_usd", max_cost_usd_}};
    }

    /// Restores the calls of a ledger written by `to_json` (a resumed run), keeping this limit.
    void restore(const nlohmann::json& j) {
        std::lock_guard lock(mu_);
        calls_.clear();
        total_ = {};
        if (!j.is_object() || !j.contains("calls") || !j.at("calls").is_array())
            throw io_error("elemental.io.format", "VLM ledger must be an object with a \"calls\" list, got " + j.dump().substr(0, 200));
        for (const auto& c : j.at("calls")) {
            call_record r;
            r.label = c.value("label", "");
            r.backend = c.value("backend", "");
            r.request_hash = c.value("request_hash", "");
            r.choices = c.value("choices", 0);
            r.used.prompt_tokens = c.value("prompt_tokens", 0L);
            r.used.completion_tokens = c.value("completion_tokens", 0L);
            r.used.cost_usd = c.value("cost_usd", 0.0);
            r.used.priced = c.value("priced", true);
            total_ += r.used;
            calls_.push_back(std::move(r));
        }
    }

private:
    mutable std::mutex mu_;
    double max_cost_usd_;
    usage total_;
    std::vector<call_record> calls_;
};

} // namespace elemental::vlm
