// Replay test: feeds every file under this target's corpus and regression directories to its
// LLVMFuzzerTestOneInput (the same function libFuzzer calls), so CI replays all known inputs with
// the normal compiler, with or without sanitizers. A crash or a violated property aborts the test.
//
// HDT_FUZZ_TARGET names the target; its inputs live in tests/fuzz/corpus/<target>/ and
// tests/fuzz/regressions/<target>/. A target without any input file fails: a replay of nothing
// proves nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

namespace fs = std::filesystem;

std::vector<fs::path> inputs_under(const fs::path& dir) {
  std::vector<fs::path> files;
  if (!fs::is_directory(dir)) return files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file() && e.path().filename().string().front() != '.') files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::vector<std::uint8_t> read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::size_t replay(const fs::path& dir) {
  std::size_t n = 0;
  for (const auto& p : inputs_under(dir)) {
    SCOPED_TRACE(p.string());
    const auto bytes = read_all(p);
    // A copy in a buffer of exactly the input's size, as libFuzzer passes it (ASan sees overreads).
    std::vector<std::uint8_t> exact(bytes.begin(), bytes.end());
    EXPECT_EQ(LLVMFuzzerTestOneInput(exact.data(), exact.size()), 0);
    ++n;
  }
  return n;
}

const fs::path kRoot = fs::path(HDT_SOURCE_DIR) / "tests" / "fuzz";

}  // namespace

TEST(HDT_FUZZ_SUITE, every_corpus_and_regression_input_runs_without_crash_or_violated_property) {
  const std::size_t corpus = replay(kRoot / "corpus" / HDT_FUZZ_TARGET);
  const std::size_t regressions = replay(kRoot / "regressions" / HDT_FUZZ_TARGET);
  std::printf("%s: replayed %zu corpus and %zu regression inputs\n", HDT_FUZZ_TARGET, corpus, regressions);
  EXPECT_GT(corpus + regressions, 0u) << "no inputs for target " << HDT_FUZZ_TARGET;
}
