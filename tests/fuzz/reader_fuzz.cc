// libFuzzer target: the chamber-log reader on any bytes, canonical header names (no column map).
// Oracles (fuzz_support.h): only InputError leaves; an accepted log holds finite values and
// strictly increasing time; the serial fast path with a 4 KiB window and the general path with a
// 61-byte window, parsed in 37-byte ranges on 2 threads, give identical results.
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace thermocal;
  const std::string_view text = fuzz::AsText(data, size);
  const std::string& path = fuzz::InputPath("reader.csv");
  fuzz::WriteInput(path, text);
  fuzz::CheckReads(path, fuzz::OptionsFor(fuzz::Hash(text)));
  return 0;
}
