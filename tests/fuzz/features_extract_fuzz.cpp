// libFuzzer target for the model-reply extractor and the pre-compile source checks: arbitrary
// bytes must never crash, hang or trip a sanitizer, and a successful extraction must contain
// the function it was asked for. Not part of the CMake build (the project builds with g++);
// with clang:
//
//   clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -I include \
//       tests/fuzz/features_extract_fuzz.cpp -o /tmp/extract_fuzz
//   /tmp/extract_fuzz -max_total_time=60 -max_len=16384
//
// tests/features_extract_test.cpp runs a fixed-seed randomised version of the same property
// on every test run.
#include <elemental/features/extract.hpp>
#include <elemental/features/source_scan.hpp>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view reply(reinterpret_cast<const char*>(data), size);
    for (const auto* c : {&elemental::feature_contract(), &elemental::reward_contract()}) {
        const auto r = elemental::extract_code(reply, *c);
        if (r.ok()) {
            if (r.source.find(c->function_name) == std::string::npos) std::abort();
            const auto d = elemental::check_source(r.source, *c);
            if (!d.ok() && d.tag.rfind("elemental.compile.", 0) != 0) std::abort();
        } else if (r.diag.tag.rfind("elemental.extract.", 0) != 0 || r.diag.text.empty()) {
            std::abort();
        }
        (void)elemental::check_source(reply, *c);
    }
    return 0;
}
