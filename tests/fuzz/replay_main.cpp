// Replays a libFuzzer target's inputs without libFuzzer: links the target's
// LLVMFuzzerTestOneInput and calls it on every file of the corpus folders given on the command
// line (the committed seeds and every crash turned into a regression input). Built by the dev
// preset with GCC and ASan + UBSan, so CI runs every fuzz input on every change even where the
// clang fuzz build (scripts/fuzz) does not run. A crash, a sanitizer report or an empty corpus
// fails the test.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  std::vector<fs::path> inputs;
  for (int i = 1; i < argc; ++i) {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(argv[i], ec))
      if (e.is_regular_file()) inputs.push_back(e.path());
    if (ec) {
      std::fprintf(stderr, "replay: cannot read corpus folder %s: %s\n", argv[i],
                   ec.message().c_str());
      return 2;
    }
  }
  if (inputs.empty()) {
    std::fprintf(stderr, "replay: no inputs in the corpus folders given\n");
    return 2;
  }
  std::sort(inputs.begin(), inputs.end());
  for (const auto& p : inputs) {
    std::ifstream f(p, std::ios::binary);
    const std::vector<char> bytes((std::istreambuf_iterator<char>(f)),
                                  std::istreambuf_iterator<char>());
    std::fprintf(stderr, "replay: %s (%zu bytes)\n", p.c_str(), bytes.size());
    LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  }
  std::printf("replay: %zu inputs, no crash\n", inputs.size());
  return 0;
}
