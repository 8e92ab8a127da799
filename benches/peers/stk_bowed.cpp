// The peer of `cargo bench --bench peers`: N voices of STK's `Bowed` (Debian's libstk-dev,
// linked, not copied), rendered the way the plugin renders Rosin's voices: 64-sample host
// blocks at 48 kHz, every voice in turn on each block, summed into one mix.
//
//   g++ -O3 -march=native -std=c++17 -I/usr/include/stk stk_bowed.cpp -o stk_bowed -lstk
//   ./stk_bowed [SECONDS [REPS [N...]]]      (SECONDS of audio per voice, default 2)
//
// For each N (default 1, 4, 16, 64): the voices start at once (noteOn on a D-major scale from the cello D,
// 146.8 Hz, amplitude 0.8, STK's other controls at their defaults: no vibrato, bow pressure and
// position as the constructor sets them), are bowed for WARM_UP_S, then REPS times SECONDS of
// audio per voice are timed (std::chrono::steady_clock); one line per N:
//
//   voices=16 ns_per_voice_sample=36.4 min=35.9 max=37.0 reps=3
//
// (median, least and most over the repetitions). The mix is summed into a volatile so the
// optimizer keeps every sample. Bowed reads no rawwave files (its vibrato is SineWave's
// computed table), so no rawwave path is needed. STK computes in double (StkFloat).
#include <Bowed.h>
#include <Stk.h>

#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

namespace {

constexpr double kRate = 48000.0;
constexpr unsigned kBlock = 64;
constexpr double kWarmUpS = 0.5;
// Lowest playing frequency: the cello's C string (sizes the delay lines).
constexpr double kLowestHz = 65.0;
constexpr double kAmplitude = 0.8;
// D major from the cello D string, one octave (Hz).
constexpr double kScaleHz[] = {146.83, 164.81, 185.00, 196.00, 220.00, 246.94, 277.18, 293.66};

volatile double g_sink = 0.0;

// Renders `blocks` host blocks of every voice, summed into `mix`.
void render(std::vector<std::unique_ptr<stk::Bowed>>& voices, stk::StkFrames& frames,
            std::vector<double>& mix, long blocks) {
  for (long b = 0; b < blocks; ++b) {
    std::fill(mix.begin(), mix.end(), 0.0);
    for (auto& voice : voices) {
      // Qualified: the header's inline per-sample tick, compiled here (-O3 -march=native),
      // rather than a virtual call per sample into the library's generic build (which is what
      // Bowed::tick(StkFrames&) does: it calls the virtual tick() for each frame).
      stk::Bowed& bowed = *voice;
      for (unsigned i = 0; i < kBlock; ++i) {
        const double y = bowed.stk::Bowed::tick();
        frames[i] = y;
        mix[i] += y;
      }
    }
    double sum = 0.0;
    for (double x : mix) sum += x;
    g_sink = g_sink + sum;
  }
}

}  // namespace

int main(int argc, char** argv) {
  const double seconds = argc > 1 ? std::atof(argv[1]) : 2.0;
  const int reps = argc > 2 ? std::atoi(argv[2]) : 3;
  if (!(seconds > 0.0) || reps < 1) {
    std::fprintf(stderr, "usage: %s [SECONDS [REPS [N...]]]\n", argv[0]);
    return 2;
  }
  std::vector<int> counts;
  for (int i = 3; i < argc; ++i) counts.push_back(std::atoi(argv[i]));
  if (counts.empty()) counts = {1, 4, 16, 64};
  for (int n : counts) {
    if (n < 1) {
      std::fprintf(stderr, "%s: voice counts must be positive\n", argv[0]);
      return 2;
    }
  }
  stk::Stk::setSampleRate(kRate);
  const long blocks = static_cast<long>(seconds * kRate / kBlock);
  const long warm_up_blocks = static_cast<long>(kWarmUpS * kRate / kBlock);
  for (int n : counts) {
    std::vector<std::unique_ptr<stk::Bowed>> voices;
    for (int v = 0; v < n; ++v) {
      voices.push_back(std::make_unique<stk::Bowed>(kLowestHz));
      voices.back()->noteOn(kScaleHz[v % 8], kAmplitude);
    }
    stk::StkFrames frames(kBlock, 1);
    std::vector<double> mix(kBlock, 0.0);
    render(voices, frames, mix, warm_up_blocks);
    if (!(std::abs(voices[0]->lastOut()) > 0.0)) {
      std::fprintf(stderr, "voices=%d: the note does not sound\n", n);
      return 1;
    }
    std::vector<double> ns;
    for (int r = 0; r < reps; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      render(voices, frames, mix, blocks);
      const auto t1 = std::chrono::steady_clock::now();
      const double elapsed = std::chrono::duration<double, std::nano>(t1 - t0).count();
      ns.push_back(elapsed / (static_cast<double>(blocks) * kBlock * n));
    }
    std::sort(ns.begin(), ns.end());
    std::printf("voices=%d ns_per_voice_sample=%.2f min=%.2f max=%.2f reps=%d\n", n,
                ns[ns.size() / 2], ns.front(), ns.back(), reps);
    std::fflush(stdout);
  }
  return 0;
}
