// drtr/sim/receiver_artefacts.hpp: the levels of the radiometric effects that do not move with the
// scene, as factors on the measured defaults of RadarModelOptions, and their random draw for
// `drtr simulate --radiometry-variation K` (issue 16, point 2).
//
// Effects and what a factor f scales (f = 0 turns the effect off, 1 is the measured default):
//   noise_floor        the clutter floor N_c(r) common to all rows (M7): noise_floor_db + 10 log10 f
//   range_ripple       the fixed gain ripple over range (M9): range_ripple_db * f
//   leakage            the transmitter leakage at near range (M9): leakage_db + 10 log10 f
//   chirp_gain         the gain difference of down- and up-chirp rows: down_chirp_gain_db * f
//   range_sidelobes    the saturation skirts along each row (M9): range_sidelobe_db + 10 log10 f
//   azimuth_sidelobes  the same-chirp azimuth sidelobes (M9): azimuth_sidelobe_db + 10 log10 f
//   streaks            interference streaks (M7): streak_probability * f (at most 1)
// The draw (R1): each factor independently uniform on [1 - K, 1 + 2K], K in [0, 1], from a
// generator seeded by the drive's seed and run; K = 0 gives the defaults, K = 1 the range 0..3
// times the measured level that a sweep needs.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <string>

#include "drtr/core/error.hpp"
#include "drtr/sim/radar_model.hpp"
#include "drtr/sim/random.hpp"

namespace drtr::sim {

/// Factors on the measured level of each effect (1: RadarModelOptions' defaults).
struct ReceiverArtefactFactors {
  double noise_floor = 1;
  double range_ripple = 1;
  double leakage = 1;
  double chirp_gain = 1;
  double range_sidelobes = 1;
  double azimuth_sidelobes = 1;
  double streaks = 1;

  static constexpr std::array<const char*, 7> kNames = {
      "noise_floor", "range_ripple", "leakage", "chirp_gain", "range_sidelobes",
      "azimuth_sidelobes", "streaks"};
  double& operator[](std::size_t i) {
    double* f[] = {&noise_floor,     &range_ripple,      &leakage, &chirp_gain,
                   &range_sidelobes, &azimuth_sidelobes, &streaks};
    return *f[i];
  }
  double operator[](std::size_t i) const { return (*const_cast<ReceiverArtefactFactors*>(this))[i]; }
};

/// (R1): factors drawn for variation K in [0, 1] (Error(kInvalidArgument) otherwise).
inline ReceiverArtefactFactors draw_receiver_artefact_factors(double variation, std::uint64_t seed,
                                                              std::uint32_t run) {
  ensure(std::isfinite(variation) && variation >= 0 && variation <= 1, ErrorCode::kInvalidArgument,
         "radiometry variation must be in [0, 1] (each effect then ranges over 1 - K .. 1 + 2K "
         "times its measured level), got " + std::to_string(variation));
  ReceiverArtefactFactors f;
  Rng rng = Rng::stream(seed ^ 0x7261646961ULL, run);
  for (std::size_t i = 0; i < ReceiverArtefactFactors::kNames.size(); ++i)
    f[i] = (1 - variation) + 3 * variation * rng.uniform();
  return f;
}

/// The options with each effect at its factor times the level `options` gives it.
inline RadarModelOptions scale_receiver_artefacts(RadarModelOptions o,
                                                  const ReceiverArtefactFactors& f) {
  for (std::size_t i = 0; i < ReceiverArtefactFactors::kNames.size(); ++i)
    ensure(std::isfinite(f[i]) && f[i] >= 0, ErrorCode::kInvalidArgument,
           std::string("receiver artefact factor ") + ReceiverArtefactFactors::kNames[i] +
               " must be finite and >= 0");
  // A power level times f in dB; f = 0 is below every threshold of the model (off).
  auto scale_db = [](double db, double factor) {
    return factor > 0 ? db + 10.0 * std::log10(factor) : -400.0;
  };
  o.noise_floor_db = scale_db(o.noise_floor_db, f.noise_floor);
  o.range_ripple_db *= f.range_ripple;
  o.leakage_db = scale_db(o.leakage_db, f.leakage);
  o.down_chirp_gain_db *= f.chirp_gain;
  o.range_sidelobe_db = scale_db(o.range_sidelobe_db, f.range_sidelobes);
  o.azimuth_sidelobe_db = scale_db(o.azimuth_sidelobe_db, f.azimuth_sidelobes);
  o.streak_probability = std::min(1.0, o.streak_probability * f.streaks);
  return o;
}

}  // namespace drtr::sim
