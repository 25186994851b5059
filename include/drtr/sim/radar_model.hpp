// drtr/sim/radar_model.hpp: a spinning FMCW radar (Navtech RAS6 / RAS3) that turns a World and a
// motion into ScanImages exactly as the decoders produce them from real files.
//
// Per azimuth n, at its own time t_n (so a scan taken while moving is motion-distorted), at the
// pose T_world_radar(t_n) and velocity v(t_n) of that instant, d the radar-frame direction:
//   (M1) beam: a Gaussian in azimuth, two-way power G(delta) = exp(-delta^2 / (2 s^2)),
//        s = FWHM_one_way / (4 sqrt(ln 2)) (0.54 deg for 1.8 deg). K sub-rays ("slabs") split the
//        beam for walls and occlusion, with weights w_k = integral of G over slab k (sum 1);
//        point scatterers get the exact G of their offset, widened by their angular size.
//   (M2) geometry: walls are ray-cast along every slab through a uniform grid; scatterers come
//        from an angular bucket index built once per scan over the bearings the scan can see
//        them under. Occlusion: along each slab the one-way transmission T is the product of
//        everything in front (a wall: wall_transmission; a scatterer: 1 - (1 - transmission) *
//        the fraction of the slab it covers); a return receives T^2.
//   (M3) power: P = P_ref * sigma * G (or w_k) * L(r) * T^2 * g_n, with the range loss
//        L(r) = (r_ref / r)^k * 10^(-a r / 10000) (a in dB/km two-way), sigma the rcs, or for
//        walls reflectivity * cos^q(incidence) (specular walls: a mirror lobe
//        exp(-(theta / theta_s)^2) plus a weak diffuse part) * a texture along the wall.
//   (M4) Doppler (ALGORITHMS.md section 2): a return at true range r is measured at
//        r + s_n * beta * d^T v, s_n = +1 on up-chirp azimuths and -1 on down-chirp ones (or one
//        constant sign on sensors without alternating chirps), so that the undistortion operator
//        h, which subtracts s_n beta d^T v, recovers r.
//   (M5) multipath: a slab that meets a specular wall continues in the mirrored direction; the
//        first wall and the scatterers on that second leg appear along the original azimuth at
//        the total path length, multipath_gain weaker (a mirror image behind the wall).
//   (M6) ground strike: the beam tilts down toward azimuth alpha by tau = -pitch cos(alpha) +
//        roll sin(alpha); ground seen at depression eps (from mount_height and the terrain) is
//        weighted by the elevation pattern G_v(eps - tau) and backscatters gamma sin(psi)^n per
//        metre (psi the grazing angle), so a pitched-down radar sees a ring at about
//        mount_height / tan(tau) (a little nearer: nearer ground is brighter).
//   (M7) range line: the coherent sum of the compact returns (complex amplitude sqrt(P), random
//        phase: speckle) and of complex white noise whose variance is the noise floor
//        N(r) = N_0 X(p) S(r) / (1 + (r / r_knee)^k_n) + N_th (X a log-normal texture fixed to
//        the ground point p, S the partial shadowing behind occluders) plus the distributed
//        returns (oblique walls, foliage volumes, ground), convolved with the Gaussian range
//        point-spread h; P = g_n |h * x|^2 + radial streaks (extra flat noise from the azimuth's
//        strong returns, phase noise of the raw signal, and rare random interference).
//   (M8) output: the Navtech log law value = units_per_db * 10 log10(P), rounded and saturated
//        to 0..255 (8-bit) or 0..65535 (16-bit, 256 counts per 8-bit count).
// Viewpoint-dependent parts (multipath, ground strike, the ground and wall textures, the clutter
// glints) are deterministic functions of the pose and the world; only the speckle phases, noise,
// gain jitter, random streaks and time jitter are random, drawn from Rng::stream(seed,
// scan_index), so the same seed and index give the same bytes. The per-pixel arithmetic uses only
// IEEE basic operations (a portable log2); the geometry uses libm (sin, cos, atan2, exp), whose
// last-bit differences between C libraries could, rarely, move a pixel by one count.
//
// Units: metres, radians inside (degrees only in option names that say so), microseconds for
// times; powers are linear with P = 1 at output 0, so "x dB" is the output level x * units_per_db.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/sim/motion_state.hpp"
#include "drtr/sim/random.hpp"
#include "drtr/sim/world.hpp"

namespace drtr::sim {

/// Every knob of the radar model, with its unit and default. The defaults reproduce the
/// radiometry of the real Boreas-RT RAS6 frame (shared/data/navtech/boreas_rt_ras6_single_frame)
/// within 20 % on the structured world (tests/test_sim_radar.cpp, RadarCalibration); the values
/// marked "calibrated" were fitted there, the others are physical or datasheet values.
struct RadarModelOptions {
  // --- beam (M1) ---
  /// [deg] one-way -3 dB azimuth beam width (FWHM). Default 1.8 (Navtech datasheets).
  double beam_width_deg = 1.8;
  /// [-] sub-rays (slabs) across the beam per azimuth, odd so that one lies on the axis.
  /// Default 9.
  int sub_rays = 9;
  /// [sigmas of the two-way azimuth pattern] half-width of the simulated beam. Default 4
  /// (G = -35 dB at the edge).
  double beam_extent_sigmas = 4.0;
  /// [deg] one-way -3 dB elevation beam width, used by the ground strike. Default 1.8.
  double elevation_beam_width_deg = 1.8;

  // --- range response (M7) ---
  /// [bins] standard deviation of the Gaussian power point-spread along range (the amplitude
  /// kernel has sqrt(2) times this). Default 2.9 (calibrated: a strong return spans about 14
  /// bins above the row mean + 2 std, as in the real frame).
  double range_psf_sigma_bins = 2.9;

  // --- signal level and attenuation (M3) ---
  /// [m] range r_ref at which target_power_db is quoted and the power laws are normalised.
  /// Default 10.
  double reference_range = 10.0;
  /// [dB] power P_ref of a unit target (a scatterer of rcs 1 on the beam axis, or a
  /// reflectivity-1 wall at normal incidence filling the beam) at reference_range, unoccluded.
  /// Default 88 (calibrated).
  double target_power_db = 88.0;
  /// [-] exponent k of the range loss (r_ref / r)^k left after the sensor's range-gain
  /// compensation (the free-space r^-4 is mostly compensated). Default 1.5 (calibrated).
  double range_loss_exponent = 1.5;
  /// [dB/km] two-way atmospheric attenuation a. Default 0.8 (clear air at 76 GHz, both ways).
  double atmospheric_loss_db_per_km = 0.8;
  /// [m] ranges nearer than this are treated as this in every power law. Default 1.
  double near_range_limit = 1.0;

  // --- walls (M3) ---
  /// [-] exponent q of the diffuse wall backscatter cos^q(incidence). Default 2.
  double wall_incidence_exponent = 2.0;
  /// [deg] e-folding half-width theta_s of the mirror lobe of specular walls about normal
  /// incidence. Default 3.
  double specular_lobe_deg = 3.0;
  /// [-] diffuse backscatter of a specular wall relative to a matte one. Default 0.1.
  double specular_diffuse_fraction = 0.1;
  /// [-] one-way power fraction that passes through a wall (occlusion leaks a little: a target
  /// behind one wall is 30 dB down). Default 0.03.
  double wall_transmission = 0.03;
  /// [dB] standard deviation of the log-normal reflectivity texture along walls (windows,
  /// pillars, seams): a fixed function of the position on the wall, so it repeats with the
  /// viewpoint; 0 turns it off. Default 3.
  double wall_texture_db = 3.0;
  /// [m] correlation length (knot spacing) of the wall texture. Default 1.
  double wall_texture_m = 1.0;

  // --- noise floor and clutter (M7) ---
  /// [dB] near-range mean power N_0 of the range-dependent part of the noise floor: the clutter
  /// (road surface, kerbs, vegetation seen through the elevation sidelobes) that makes a Navtech
  /// floor fall with range, N_c(r) = N_0 / (1 + (r / r_knee)^k_n). Default 31.5 (calibrated).
  double noise_floor_db = 31.5;
  /// [m] knee r_knee of that fall-off: nearly flat nearer, as (r_knee / r)^k_n beyond.
  /// Default 20 (calibrated).
  double noise_floor_knee_m = 20.0;
  /// [-] exponent k_n of the fall-off beyond the knee. Default 2.4 (calibrated).
  double noise_floor_exponent = 2.4;
  /// [dB] standard deviation of the log-normal texture X of that clutter over the ground: a
  /// fixed function of the world position (value noise seeded by World::seed), so it repeats
  /// when the viewpoint repeats; 0 turns it off. Default 5 (calibrated).
  double noise_floor_texture_db = 5.0;
  /// [m] correlation length (knot spacing) of the clutter texture. Default 3 (calibrated).
  double noise_floor_texture_m = 3.0;
  /// [-] fraction of that clutter which walls and opaque scatterers shadow (the rest comes from
  /// above them: roofs, canopies, the elevation sidelobes). Default 0.1 (calibrated).
  double noise_floor_shadowing = 0.1;
  /// [dB] range-independent (thermal) noise power N_th. Default 9 (calibrated: the real frame's
  /// 150-300 m band).
  double thermal_noise_db = 9.0;
  /// [1/m^2] density of clutter glints: small point reflectors the World does not list (kerb
  /// stones, bins, signs, grates, clumps of vegetation), a fixed random field over the world's
  /// extent seeded by World::seed, so they repeat with the viewpoint; 0 turns them off.
  /// Default 0.085 (calibrated: the real frame's 3.8 bright runs per row).
  double glint_density = 0.085;
  /// [m] no glints within this distance of the route polyline (the smooth road surface, which
  /// stays dark in real scans). Default 5.
  double glint_route_clearance_m = 5.0;
  /// [dB] median rcs of a glint relative to a unit target. Default -25 (calibrated).
  double glint_rcs_db = -25.0;
  /// [dB] standard deviation of the log-normal glint rcs. Default 14 (calibrated).
  double glint_rcs_spread_db = 14.0;

  // --- speckle, gain and radial streaks (M7) ---
  /// Random speckle and noise. false: the output is the expected power of every pixel (noise
  /// floor included, no fluctuation), which makes geometry tests exact. Default true.
  bool speckle = true;
  /// [dB] standard deviation of the per-azimuth receiver gain g_n (random per scan). Default 0.3.
  double gain_jitter_db = 0.3;
  /// [dB] extra gain of down-chirp azimuths on alternating-chirp sensors (the real frame's even
  /// rows are 0.6 dB brighter). Default 0.6.
  double down_chirp_gain_db = 0.6;
  /// [dB] radial streaks from strong returns: a flat extra noise power over the whole azimuth of
  /// phase_noise_db + 10 log10(sum_i P_i (r_i / r_ref)^phase_noise_range_exponent), P_i the
  /// returns of that azimuth (phase noise and clipping of the raw, uncompensated signal: in the
  /// real frame the brightest azimuths are those with the strongest far returns); below -300
  /// turns it off. Default -81 (calibrated).
  double phase_noise_db = -81.0;
  /// [-] exponent of the raw-power weighting (r_i / r_ref)^x in the streak level. Default 2.
  double phase_noise_range_exponent = 2.0;
  /// [-] per-azimuth probability that a random streak (interference: a run of azimuths with a
  /// raised, flat noise floor) starts. Default 0.008 (calibrated).
  double streak_probability = 0.008;
  /// [azimuths] longest random streak; lengths are uniform in 1..this. Default 3.
  int streak_max_azimuths = 3;
  /// [dB] mean (exponentially distributed) random-streak power above thermal_noise_db.
  /// Default 13 (calibrated).
  double streak_mean_db = 13.0;

  // --- receiver artefacts (M9): what does not move with the scene ---
  // Each is a fixed function of the range bin or of the row's own returns. The defaults are
  // measured on the real RAS6 frame of shared/data/navtech, nearly standing still, against a
  // near-stationary simulated scan of the structured world: the median over azimuths of each bin
  // (what all rows share: ripple, leakage), the means of up- and down-chirp rows per range band
  // (chirp gain), the mean row around the returns above 130 counts in 4-70 m (skirts) and the
  // same-chirp rows 2 away from them (azimuth sidelobes). A level below -300 dB (or 0) turns an
  // effect off; receiver_artefacts.hpp scales them all (--radiometry-variation).
  /// [dB] standard deviation of the receiver's gain ripple over range: a fixed function of the
  /// bin (value noise, knots every range_ripple_bins), the same in every row of every scan of one
  /// radar (the IF chain and FFT window), multiplying everything in the bin. Default 0.2
  /// (measured: the 2 m high-passed median-over-azimuths profile has a std of 1.0 count on the
  /// real frame, 0.73 on the simulator without it; 0.5 dB per count; the sidelobes below add
  /// their own).
  double range_ripple_db = 0.2;
  /// [bins] knot spacing of that ripple. Default 6.
  double range_ripple_bins = 6.0;
  /// [dB] peak power of the transmitter leakage, at leakage_peak_m, above output zero: the
  /// direct path inside the radar, at a fixed near range in every row. Default 43 (measured: the
  /// real frame's median profile is 88-91 counts at 0.4-0.6 m).
  double leakage_db = 43.0;
  /// [m] range of the leakage peak. Default 0.5.
  double leakage_peak_m = 0.5;
  /// [m] e-folding range of the leakage beyond its peak (power exp(-(r - r_peak) / this)).
  /// Default 0.22 (measured: 64 counts at 1.1 m, 50 at 1.6 m).
  double leakage_decay_m = 0.22;
  /// [dB] extra leakage on up-chirp rows (the real frame's up rows are 5-10 dB brighter than its
  /// down rows at 0.9-2.2 m). Default 6.
  double leakage_up_chirp_db = 6.0;
  /// [dB] saturation skirts: the power of a return above the receiver's saturation level,
  /// max(0, P(m) - P_sat), spreads along its row as s(k) = 10^(this / 10) exp(-|k| /
  /// range_sidelobe_bins), k != 0 the distance in bins (the skirt follows the return, Doppler
  /// shift included). Default -55. Measured: around the real frame's returns above 130 counts
  /// the row stays 32 counts above the median profile 30 bins away and 20 counts 80 bins away;
  /// the simulator without skirts gives 19 and 4 (27 and 12 with the azimuth sidelobes). -35 dB
  /// reproduces the real skirt but lifts the simulated median profile at 20 m by 14 counts: the
  /// simulated structured world has 4 times as many returns above 130 counts as the real frame.
  /// -55 keeps the calibration of tests/test_sim_radar.cpp (RadarCalibration) within its 20 % and
  /// gives 28 and 12; the variation's 3 times is -50.
  double range_sidelobe_db = -55.0;
  /// [dB] saturation level P_sat of the skirts, in output dB. Default 64 (128 counts: the real
  /// frame's strong returns are 130-160).
  double saturation_db = 64.0;
  /// [bins] decay length of the range sidelobes. Default 40.
  double range_sidelobe_bins = 40.0;
  /// [dB] azimuth sidelobes, measured with each row's own chirp: row n receives 10^(this / 10)
  /// rho^(k-1) of the power of the same-chirp rows n +- 2k (n +- k without alternating chirps),
  /// k = 1..4, rho = azimuth_sidelobe_decay. Default -25. Measured: the same-chirp rows 2 away
  /// from the real frame's strong returns are 70 counts above the median profile against 91 at
  /// the return; the simulator's beam alone gives 57 against 96, -22 dB gives 65 against 88 but
  /// widens the runs above threshold past the calibration (their 90th percentile 24 % above the
  /// real frame's), -25 dB 63 against 89 within it (+18 %).
  double azimuth_sidelobe_db = -25.0;
  /// [-] decay rho per same-chirp row of the azimuth sidelobes, in [0, 1). Default 0.5.
  double azimuth_sidelobe_decay = 0.5;

  // --- output (M8) ---
  /// [bits] output bit width, 8 (0..255) or 16 (0..65535); 0 takes the sensor's fft_bits (RAS6
  /// 8, RAS3 16). Default 0.
  int output_bits = 0;
  /// [counts/dB] slope of the 8-bit log law (the real RAS6 frame: 2, i.e. 0.5 dB per count, as
  /// its speckle spread shows). The 16-bit output uses 256 times this. Default 2.
  double output_units_per_db = 2.0;

  // --- Doppler (M4, ALGORITHMS.md section 2) ---
  /// Shift every return to r + s_n beta d^T v. Default true.
  bool doppler = true;
  /// [-] s_n on up-chirp azimuths (up_chirp flag 1); down-chirp ones get the opposite. Default +1
  /// (the Boreas devkit's mapping, 255 = up = +1); -1 emulates the opposite mapping.
  double up_chirp_sign = 1.0;
  /// [-] s for sensors without alternating chirps (one constant sign). Default +1.
  double constant_chirp_sign = 1.0;

  // --- multipath (M5) ---
  /// Ghosts behind specular walls. Default true.
  bool multipath = true;
  /// [-] power of a ghost relative to the direct return of the same target at the same total
  /// range (the two specular bounces). Default 0.1 (-10 dB).
  double multipath_gain = 0.1;

  // --- ground strike (M6) ---
  /// Ground returns from the tilt of the beam. Default true.
  bool ground_strike = true;
  /// [m] height of the radar's phase centre above the ground under the vehicle. Default 1.8.
  double mount_height = 1.8;
  /// [dB] gamma of the ground backscatter: the power per metre of range is
  /// P_ref gamma sin(psi)^n G_v(eps - tau) L(r) (r / r_ref) T^2 (psi the grazing angle, r / r_ref
  /// the width of the footprint). Default -16: a level radar's grazing ground stays under the
  /// floor, a beam tilted 2.5 deg down shows a clear ring.
  double ground_gamma_db = -16.0;
  /// [-] exponent n of the grazing-angle law (1: constant gamma; smooth roads fall faster at low
  /// grazing). Default 2.
  double ground_grazing_exponent = 2.0;

  // --- timing and extent ---
  /// [us] standard deviation of the azimuth time jitter (the real RAS6 rows step by 512-701 us);
  /// clamped to +-(period / azimuths / 2 - 1) so that times strictly increase. Default 0.
  double azimuth_time_jitter_us = 0.0;
  /// [m] farthest simulated return; 0 takes the range of the sensor's last bin. Default 0.
  double max_range = 0.0;

  // --- naming ---
  /// Which azimuth's time names the simulated scans (ScanImage::naming: their file names and the
  /// time odometry reports them at). Unset: simulated_scan_naming(sensor), the convention of the
  /// platform whose recordings the simulator imitates.
  std::optional<ScanNaming> naming;
};

/// The naming of simulated scans when RadarModelOptions::naming is unset: the convention of the
/// recordings the simulator imitates with each sensor, Boreas-RT (RAS6, mid-scan names) and the
/// Warthog (RAS3, first-azimuth names). A choice of the simulator, not a property of the sensor.
inline ScanNaming simulated_scan_naming(const SensorParameters& sensor) {
  return std::string(sensor.name) == RAS3::kName ? ScanNaming::kFirstAzimuth : ScanNaming::kMidScan;
}

namespace detail {

/// SplitMix64 finaliser: a well-mixed 64-bit hash of x.
inline std::uint64_t hash64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

/// An approximately standard normal number fixed by `key` (Irwin-Hall sum of four 16-bit
/// uniforms: integer arithmetic only, so it is the same on every machine).
inline double hash_normal(std::uint64_t key) {
  const std::uint64_t h = hash64(key);
  const double sum =
      static_cast<double>((h & 0xFFFF) + ((h >> 16) & 0xFFFF) + ((h >> 32) & 0xFFFF) + (h >> 48));
  return (sum / 65536.0 - 2.0) * 1.7320508075688772;  // variance 4/12 scaled to 1
}

inline std::uint64_t lattice_key(std::uint64_t seed, std::int64_t i, std::int64_t j) {
  return hash64(seed ^ hash64(static_cast<std::uint64_t>(i) * 0x9E3779B97F4A7C15ULL ^
                              hash64(static_cast<std::uint64_t>(j) + 0x632BE59BD9B4E019ULL)));
}

/// Value noise: hash_normal at integer lattice knots, interpolated bilinearly at (x, y) [knots].
inline double value_noise_2d(std::uint64_t seed, double x, double y) {
  const double fx = std::floor(x), fy = std::floor(y);
  const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy);
  const double u = x - fx, v = y - fy;
  const double a = hash_normal(lattice_key(seed, ix, iy)),
               b = hash_normal(lattice_key(seed, ix + 1, iy));
  const double c = hash_normal(lattice_key(seed, ix, iy + 1)),
               d = hash_normal(lattice_key(seed, ix + 1, iy + 1));
  return (1 - v) * ((1 - u) * a + u * b) + v * ((1 - u) * c + u * d);
}

/// Value noise along a line: knots at the integers, interpolated linearly at x [knots].
inline double value_noise_1d(std::uint64_t seed, double x) {
  const double fx = std::floor(x);
  const auto ix = static_cast<std::int64_t>(fx);
  const double u = x - fx;
  return (1 - u) * hash_normal(lattice_key(seed, ix, -7)) +
         u * hash_normal(lattice_key(seed, ix + 1, -7));
}

/// log2(x) for finite x >= 0 in float (x = 0 gives about -127) with only +, -, *, / and integer
/// operations, so that the same input gives the same output on every IEEE machine (libm log2
/// differs in the last bits between C libraries, which would flip quantised counts): integer
/// arithmetic on the bits centres the mantissa on 1 (in [sqrt(1/2), sqrt(2))), then
/// ln(m) = 2 atanh((m - 1) / (m + 1)) by its series to z^9 (|error| < 2e-6 up to 1e13, the float
/// rounding of the result). Branch-free so that a loop over it vectorises.
inline float portable_log2f(float x) {
  std::uint32_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  const std::int32_t shifted = static_cast<std::int32_t>(bits) - 0x3F3504F3;  // bits of sqrt(1/2)
  const std::int32_t exponent = shifted >> 23;
  const std::uint32_t mantissa_bits = bits - (static_cast<std::uint32_t>(exponent) << 23);
  float m;
  std::memcpy(&m, &mantissa_bits, sizeof m);
  const float z = (m - 1.0f) / (m + 1.0f);
  const float z2 = z * z;
  const float series =
      z * (1.0f + z2 * (1.0f / 3 + z2 * (1.0f / 5 + z2 * (1.0f / 7 + z2 * (1.0f / 9)))));
  return static_cast<float>(exponent) + 2.88539008f * series;
}

/// out[m] = the integer nearest k log2(power[m]), clamped to [0, top] (the Navtech log law).
inline void quantise_log(const float* __restrict power, float* __restrict out, int n, float k,
                         float top) {
  for (int m = 0; m < n; ++m) {
    float value = k * portable_log2f(power[m]) + 0.5f;
    value = value < 0.0f ? 0.0f : value;
    value = value > top ? top : value;
    out[m] = static_cast<float>(static_cast<std::int32_t>(value));
  }
}

inline double wrap_angle(double a) {
  a = std::fmod(a + M_PI, 2.0 * M_PI);
  if (a < 0) a += 2.0 * M_PI;
  return a - M_PI;
}

/// Ray origin + t dir (|dir| = 1) against segment a-b: t > 0 and |cos| of the incidence angle.
inline bool intersect_segment(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                              const Eigen::Vector2d& origin, const Eigen::Vector2d& dir, double* t,
                              double* incidence_cos) {
  const Eigen::Vector2d e = b - a;
  const double denom = dir.x() * e.y() - dir.y() * e.x();
  if (std::abs(denom) < 1e-12) return false;
  const Eigen::Vector2d w = a - origin;
  const double tt = (w.x() * e.y() - w.y() * e.x()) / denom;
  const double u = (w.x() * dir.y() - w.y() * dir.x()) / denom;
  if (tt <= 1e-9 || u < 0 || u > 1) return false;
  *t = tt;
  *incidence_cos = std::abs(denom) / e.norm();  // |dir x e| / |e| = |cos| to the normal
  return true;
}

/// Uniform grid over the world holding wall and scatterer indices per cell, for ray traversal
/// (Amanatides & Woo, "A fast voxel traversal algorithm", 1987).
class SpatialGrid {
 public:
  void build(const World& world, double cell_size) {
    Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::max());
    Eigen::Vector2d hi = -lo;
    for (const auto& w : world.walls) {
      lo = lo.cwiseMin(w.a).cwiseMin(w.b);
      hi = hi.cwiseMax(w.a).cwiseMax(w.b);
    }
    for (const auto& s : world.scatterers) {
      lo = lo.cwiseMin(s.position - Eigen::Vector2d::Constant(s.radius));
      hi = hi.cwiseMax(s.position + Eigen::Vector2d::Constant(s.radius));
    }
    if (world.walls.empty() && world.scatterers.empty()) lo = hi = Eigen::Vector2d::Zero();
    lo -= Eigen::Vector2d::Constant(1.0);
    hi += Eigen::Vector2d::Constant(1.0);
    // At most 2048 cells a side: a huge world gets coarser cells, not gigabytes.
    cell_ = std::max(cell_size, (hi - lo).maxCoeff() / 2048.0);
    origin_ = lo;
    nx_ = std::max(1, static_cast<int>(std::ceil((hi.x() - lo.x()) / cell_)));
    ny_ = std::max(1, static_cast<int>(std::ceil((hi.y() - lo.y()) / cell_)));
    std::vector<std::vector<int>> walls(static_cast<std::size_t>(nx_) * ny_);
    std::vector<std::vector<int>> scatterers(walls.size());
    for (int i = 0; i < static_cast<int>(world.walls.size()); ++i) {
      const auto& w = world.walls[i];
      const int x0 = cell_x(std::min(w.a.x(), w.b.x())), x1 = cell_x(std::max(w.a.x(), w.b.x()));
      const int y0 = cell_y(std::min(w.a.y(), w.b.y())), y1 = cell_y(std::max(w.a.y(), w.b.y()));
      for (int cy = y0; cy <= y1; ++cy)
        for (int cx = x0; cx <= x1; ++cx)
          if (segment_touches_cell(w.a, w.b, cx, cy)) walls[index(cx, cy)].push_back(i);
    }
    for (int i = 0; i < static_cast<int>(world.scatterers.size()); ++i) {
      const auto& s = world.scatterers[i];
      const int x0 = cell_x(s.position.x() - s.radius), x1 = cell_x(s.position.x() + s.radius);
      const int y0 = cell_y(s.position.y() - s.radius), y1 = cell_y(s.position.y() + s.radius);
      for (int cy = y0; cy <= y1; ++cy)
        for (int cx = x0; cx <= x1; ++cx) scatterers[index(cx, cy)].push_back(i);
    }
    flatten(walls, &wall_start_, &wall_items_);
    flatten(scatterers, &scatterer_start_, &scatterer_items_);
  }

  /// Visits the cells crossed by origin + t dir, t in [0, t_max], in order:
  /// visit(cell, t_exit) returns false to stop.
  template <typename Visit>
  void traverse(const Eigen::Vector2d& origin, const Eigen::Vector2d& dir, double t_max,
                Visit&& visit) const {
    // Clip the ray to the grid box (slab method).
    double t0 = 0, t1 = t_max;
    const Eigen::Vector2d hi = origin_ + Eigen::Vector2d(nx_ * cell_, ny_ * cell_);
    for (int k = 0; k < 2; ++k) {
      if (std::abs(dir[k]) < 1e-15) {
        if (origin[k] < origin_[k] || origin[k] > hi[k]) return;
        continue;
      }
      double ta = (origin_[k] - origin[k]) / dir[k], tb = (hi[k] - origin[k]) / dir[k];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    if (t0 > t1) return;
    const Eigen::Vector2d p = origin + (t0 + 1e-9) * dir;
    int cx = std::clamp(cell_x(p.x()), 0, nx_ - 1), cy = std::clamp(cell_y(p.y()), 0, ny_ - 1);
    const int step_x = dir.x() > 0 ? 1 : -1, step_y = dir.y() > 0 ? 1 : -1;
    const double inf = std::numeric_limits<double>::infinity();
    const double dt_x = std::abs(dir.x()) > 1e-15 ? cell_ / std::abs(dir.x()) : inf;
    const double dt_y = std::abs(dir.y()) > 1e-15 ? cell_ / std::abs(dir.y()) : inf;
    const double bx = origin_.x() + (cx + (step_x > 0 ? 1 : 0)) * cell_;
    const double by = origin_.y() + (cy + (step_y > 0 ? 1 : 0)) * cell_;
    double next_x = std::abs(dir.x()) > 1e-15 ? (bx - origin.x()) / dir.x() : inf;
    double next_y = std::abs(dir.y()) > 1e-15 ? (by - origin.y()) / dir.y() : inf;
    while (true) {
      const double t_exit = std::min(next_x, next_y);
      if (!visit(index(cx, cy), std::min(t_exit, t1))) return;
      if (t_exit >= t1) return;
      if (next_x < next_y) {
        cx += step_x;
        next_x += dt_x;
        if (cx < 0 || cx >= nx_) return;
      } else {
        cy += step_y;
        next_y += dt_y;
        if (cy < 0 || cy >= ny_) return;
      }
    }
  }

  template <typename F>
  void for_walls(int cell, F&& f) const {
    for (int i = wall_start_[cell]; i < wall_start_[cell + 1]; ++i) f(wall_items_[i]);
  }
  template <typename F>
  void for_scatterers(int cell, F&& f) const {
    for (int i = scatterer_start_[cell]; i < scatterer_start_[cell + 1]; ++i)
      f(scatterer_items_[i]);
  }

 private:
  int cell_x(double x) const {
    return std::clamp(static_cast<int>(std::floor((x - origin_.x()) / cell_)), 0, nx_ - 1);
  }
  int cell_y(double y) const {
    return std::clamp(static_cast<int>(std::floor((y - origin_.y()) / cell_)), 0, ny_ - 1);
  }
  std::size_t index(int cx, int cy) const { return static_cast<std::size_t>(cy) * nx_ + cx; }

  bool segment_touches_cell(const Eigen::Vector2d& a, const Eigen::Vector2d& b, int cx,
                            int cy) const {
    // Liang-Barsky clip of a-b against the (slightly grown) cell box.
    const double eps = 1e-6 * cell_;
    const Eigen::Vector2d lo = origin_ + Eigen::Vector2d(cx * cell_ - eps, cy * cell_ - eps);
    const Eigen::Vector2d hi = lo + Eigen::Vector2d::Constant(cell_ + 2 * eps);
    const Eigen::Vector2d d = b - a;
    double u0 = 0, u1 = 1;
    for (int k = 0; k < 2; ++k) {
      if (std::abs(d[k]) < 1e-15) {
        if (a[k] < lo[k] || a[k] > hi[k]) return false;
        continue;
      }
      double ua = (lo[k] - a[k]) / d[k], ub = (hi[k] - a[k]) / d[k];
      if (ua > ub) std::swap(ua, ub);
      u0 = std::max(u0, ua);
      u1 = std::min(u1, ub);
      if (u0 > u1) return false;
    }
    return true;
  }

  static void flatten(const std::vector<std::vector<int>>& lists, std::vector<int>* start,
                      std::vector<int>* items) {
    start->assign(lists.size() + 1, 0);
    for (std::size_t i = 0; i < lists.size(); ++i)
      (*start)[i + 1] = (*start)[i] + static_cast<int>(lists[i].size());
    items->clear();
    items->reserve(static_cast<std::size_t>(start->back()));
    for (const auto& l : lists) items->insert(items->end(), l.begin(), l.end());
  }

  Eigen::Vector2d origin_ = Eigen::Vector2d::Zero();
  double cell_ = 4.0;
  int nx_ = 1, ny_ = 1;
  std::vector<int> wall_start_, wall_items_, scatterer_start_, scatterer_items_;
};

}  // namespace detail

/// Simulates scans of one sensor in one world. Not thread-safe (it reuses its buffers); use one
/// simulator per thread.
class RadarSimulator {
 public:
  /// Copies the world. Throws Error(kInvalidArgument) for options out of their domain.
  RadarSimulator(const World& world, const SensorParameters& sensor,
                 const RadarModelOptions& options = {}, std::uint64_t seed = 0)
      : world_(world), sensor_(sensor), options_(options), seed_(seed) {
    validate_options();
    bits_ = options_.output_bits == 0 ? sensor_.fft_bits : options_.output_bits;
    ensure(bits_ == 8 || bits_ == 16, ErrorCode::kInvalidArgument,
           "radar model: output_bits must be 8 or 16 (or 0 for the sensor's), got " +
               std::to_string(bits_));
    beta_ = DopplerConstants::beta(sensor_.doppler_kappa);
    const double last_bin_range = sensor_.range_of_bin(sensor_.bins - 1);
    max_range_ =
        options_.max_range > 0 ? std::min(options_.max_range, last_bin_range) : last_bin_range;
    const double deg = M_PI / 180.0;
    // Two-way Gaussian pattern: one-way power exp(-4 ln2 d^2 / w^2), squared.
    sigma_az_ = options_.beam_width_deg * deg / (4.0 * std::sqrt(std::log(2.0)));
    sigma_el_ = options_.elevation_beam_width_deg * deg / (4.0 * std::sqrt(std::log(2.0)));
    half_span_ = options_.beam_extent_sigmas * sigma_az_;
    const int k_rays = options_.sub_rays;
    slab_width_ = 2.0 * half_span_ / k_rays;
    slab_offset_.resize(k_rays);
    slab_weight_.resize(k_rays);
    double weight_sum = 0;
    for (int k = 0; k < k_rays; ++k) {
      slab_offset_[k] = -half_span_ + (k + 0.5) * slab_width_;
      // Integral of G over the slab, by erf, so that a wall filling the beam sums to 1.
      const double a = (slab_offset_[k] - slab_width_ / 2) / (std::sqrt(2.0) * sigma_az_);
      const double b = (slab_offset_[k] + slab_width_ / 2) / (std::sqrt(2.0) * sigma_az_);
      slab_weight_[k] = std::erf(b) - std::erf(a);
      weight_sum += slab_weight_[k];
    }
    for (double& w : slab_weight_) w /= weight_sum;
    add_glints();
    build_psf();
    noise_profile_.resize(sensor_.bins);
    grid_.build(world_, 4.0);
    wall_stamp_.assign(world_.walls.size(), 0);
    scatterer_stamp_.assign(world_.scatterers.size(), 0);
    // Power at the reference range and noise powers, in the linear unit whose 0 dB is output 0.
    p_ref_ = db_to_power(options_.target_power_db);
    log_reference_range_ = std::log(options_.reference_range);
    n_floor_ = db_to_power(options_.noise_floor_db);
    n_thermal_ = db_to_power(options_.thermal_noise_db);
    // Log-normal textures exp(L g), g ~ N(0, 1), divided by their mean exp(L^2 / 2).
    const double ln10_10 = std::log(10.0) / 10.0;
    wall_texture_log_ = options_.wall_texture_db * ln10_10;
    wall_texture_norm_ = 0.5 * wall_texture_log_ * wall_texture_log_;
    floor_texture_log_ = options_.noise_floor_texture_db * ln10_10;
    floor_texture_norm_ = 0.5 * floor_texture_log_ * floor_texture_log_;
    phase_noise_ = options_.phase_noise_db > -300 ? db_to_power(options_.phase_noise_db) : 0.0;
    // Walls deeper than this many along a slab are below -60 dB two-way: stop tracing there.
    const double t2 = options_.wall_transmission * options_.wall_transmission;
    for (int m = 0; m < sensor_.bins; ++m)
      noise_profile_[m] = static_cast<float>(floor_clutter(sensor_.range_of_bin(m)));
    build_receiver_artefacts();
    max_wall_depth_ = t2 <= 0 ? 1
                      : t2 >= 1
                          ? 64
                          : std::max(1, static_cast<int>(std::ceil(std::log(1e-6) / std::log(t2))));
  }

  const SensorParameters& sensor() const { return sensor_; }
  const RadarModelOptions& options() const { return options_; }
  /// The world as simulated: the given world plus its clutter glints (appended scatterers).
  const World& scene() const { return world_; }
  /// [s] Doppler constant beta of ALGORITHMS.md section 2 for this sensor.
  double beta() const { return beta_; }
  /// 8 or 16.
  int output_bits() const { return bits_; }
  /// [m] farthest simulated return.
  double max_range() const { return max_range_; }
  /// s_n of an azimuth with chirp flag up_chirp (1 up, 0 down).
  double chirp_sign(bool up_chirp) const {
    if (!sensor_.alternating_chirp) return options_.constant_chirp_sign;
    return up_chirp ? options_.up_chirp_sign : -options_.up_chirp_sign;
  }

  /// One revolution: sensor.azimuths azimuths, azimuth n at t_n = start_us + n period / azimuths
  /// [us] (plus jitter), encoder (2n + 1) encoder_size / (2 azimuths) (7 + 14 n on RAS6, 20 + 40 n
  /// on RAS3, as in the real frame), angle from the encoder, up_chirp n % 2 on alternating-chirp
  /// sensors (row 0 down-chirp, like the real frame) and 1 otherwise, valid 1, naming
  /// options.naming (default simulated_scan_naming). motion(t) is the ground truth sampled at
  /// every azimuth time; scan_index selects the random stream
  /// Rng::stream(seed, scan_index). Intensities are integer counts of output_bits(). Throws
  /// Error(kNumerical) if the motion is not finite.
  ScanImagef simulate_scan(std::int64_t start_us, const MotionFunction& motion,
                           std::uint32_t scan_index) {
    const int n_az = sensor_.azimuths, n_bins = sensor_.bins;
    ScanImagef scan = ScanImagef::zeros(sensor_, n_az, n_bins);
    scan.naming = options_.naming ? *options_.naming : simulated_scan_naming(sensor_);
    Rng rng = Rng::stream(seed_, scan_index);

    // Azimuth times: nominal, plus jitter clamped to keep them strictly increasing.
    const double dt_us = 1e6 / sensor_.rotation_hz / n_az;
    const double jitter_limit = std::max(0.0, dt_us / 2 - 1);
    for (int n = 0; n < n_az; ++n) {
      double jitter = 0;
      if (options_.azimuth_time_jitter_us > 0)
        jitter =
            std::clamp(options_.azimuth_time_jitter_us * rng.normal(), -jitter_limit, jitter_limit);
      scan.time_us[n] = start_us + static_cast<std::int64_t>(std::llround(n * dt_us + jitter));
      scan.encoder[n] =
          static_cast<std::uint16_t>(((2LL * n + 1) * sensor_.encoder_size) / (2LL * n_az));
      scan.angle[n] = encoder_to_angle<float>(scan.encoder[n], sensor_.encoder_size);
      scan.up_chirp[n] = sensor_.alternating_chirp ? static_cast<std::uint8_t>(n % 2) : 1;
      scan.valid[n] = 1;
    }

    // Per-azimuth receiver gain (jitter, chirp) and radial streaks (flat extra noise).
    gain_.assign(n_az, 1.0);
    streak_.assign(n_az, 0.0);
    for (int n = 0; n < n_az; ++n) {
      double g_db = options_.gain_jitter_db > 0 ? options_.gain_jitter_db * rng.normal() : 0.0;
      if (sensor_.alternating_chirp && !scan.up_chirp[n]) g_db += options_.down_chirp_gain_db;
      gain_[n] = db_to_power(g_db);
    }
    if (options_.streak_probability > 0) {
      for (int n = 0; n < n_az; ++n) {
        if (rng.uniform() >= options_.streak_probability) continue;
        const int length = rng.uniform_int(1, std::max(1, options_.streak_max_azimuths));
        const double level = n_thermal_ * db_to_power(options_.streak_mean_db * rng.exponential());
        for (int j = 0; j < length; ++j) streak_[(n + j) % n_az] += level;
      }
    }

    std::vector<MotionState> states(n_az);
    for (int n = 0; n < n_az; ++n) {
      states[n] = motion(scan.time_us[n]);
      const MotionState& st = states[n];
      ensure(st.T_world_radar.translation().allFinite() &&
                 std::isfinite(st.T_world_radar.angle()) && st.velocity_radar.allFinite() &&
                 std::isfinite(st.pitch) && std::isfinite(st.roll) &&
                 std::isfinite(st.ground_height),
             ErrorCode::kNumerical,
             "radar model: the motion is not finite at " + std::to_string(scan.time_us[n]) + " us");
    }
    build_scatterer_buckets(states);

    scan_power_.resize(static_cast<std::size_t>(n_az) * n_bins);
    for (int n = 0; n < n_az; ++n) {
      const double alpha = 2.0 * M_PI * scan.encoder[n] / sensor_.encoder_size;
      simulate_azimuth(states[n], alpha, chirp_sign(scan.up_chirp[n] != 0), gain_[n], streak_[n],
                       &rng, power_of_row(n));
    }
    add_receiver_artefacts(scan);
    // value = units * 10 log10(P) = units * (10 log10 2) log2(P), rounded and saturated.
    const double units = options_.output_units_per_db * static_cast<double>(1u << (bits_ - 8));
    const float k = static_cast<float>(units * 3.0102999566398120);
    const float top = static_cast<float>((1u << bits_) - 1u);
    for (int n = 0; n < n_az; ++n)
      detail::quantise_log(power_of_row(n), scan.intensity.row(n).data(), n_bins, k, top);
    return scan;
  }

 private:
  struct Event {
    double range;   ///< [m] along the slab
    double factor;  ///< one-way transmission of the occluder
    int wall;       ///< wall index or -1
    double incidence_cos;
  };
  struct Candidate {
    int index;
    double range, delta, half_width;
    Eigen::Vector2d dir_radar;
  };

  static double db_to_power(double db) { return std::pow(10.0, db / 10.0); }

  void validate_options() const {
    const auto& o = options_;
    auto need = [](bool ok, const char* what) {
      ensure(ok, ErrorCode::kInvalidArgument, std::string("radar model: ") + what);
    };
    need(o.beam_width_deg > 0 && o.beam_width_deg < 90, "beam_width_deg must be in (0, 90)");
    need(o.sub_rays >= 1 && o.sub_rays % 2 == 1 && o.sub_rays <= 101,
         "sub_rays must be odd, 1..101");
    need(o.beam_extent_sigmas > 0, "beam_extent_sigmas must be positive");
    need(o.elevation_beam_width_deg > 0 && o.elevation_beam_width_deg < 90,
         "elevation_beam_width_deg must be in (0, 90)");
    need(o.range_psf_sigma_bins >= 0.25 && o.range_psf_sigma_bins <= 100,
         "range_psf_sigma_bins must be in [0.25, 100]");
    need(o.reference_range > 0 && o.near_range_limit > 0,
         "reference_range and near_range_limit must be positive");
    need(o.wall_transmission >= 0 && o.wall_transmission <= 1,
         "wall_transmission must be in [0, 1]");
    need(o.noise_floor_knee_m > 0 && o.glint_density >= 0 && o.glint_rcs_spread_db >= 0,
         "noise_floor_knee_m must be positive, glint_density and glint_rcs_spread_db >= 0");
    need(o.noise_floor_shadowing >= 0 && o.noise_floor_shadowing <= 1,
         "noise_floor_shadowing must be in [0, 1]");
    need(o.noise_floor_texture_m > 0 && o.wall_texture_m > 0, "texture lengths must be positive");
    need(o.specular_lobe_deg > 0, "specular_lobe_deg must be positive");
    need(o.gain_jitter_db >= 0 && o.streak_probability >= 0 && o.streak_probability <= 1,
         "gain_jitter_db must be >= 0 and streak_probability in [0, 1]");
    need(o.output_units_per_db > 0, "output_units_per_db must be positive");
    need(std::abs(o.up_chirp_sign) == 1.0 && std::abs(o.constant_chirp_sign) == 1.0,
         "chirp signs must be +1 or -1");
    need(o.multipath_gain >= 0 && o.mount_height > 0,
         "multipath_gain must be >= 0 and mount_height > 0");
    need(o.azimuth_time_jitter_us >= 0 && o.max_range >= 0,
         "azimuth_time_jitter_us and max_range must be >= 0");
    need(o.range_ripple_db >= 0 && o.range_ripple_bins > 0 && o.leakage_decay_m > 0 &&
             o.range_sidelobe_bins > 0 && o.azimuth_sidelobe_decay >= 0 &&
             o.azimuth_sidelobe_decay < 1 && std::isfinite(o.leakage_db) && std::isfinite(o.saturation_db) &&
             std::isfinite(o.leakage_peak_m) && std::isfinite(o.leakage_up_chirp_db),
         "receiver artefacts: range_ripple_db >= 0, range_ripple_bins, leakage_decay_m and "
         "range_sidelobe_bins > 0, azimuth_sidelobe_decay in [0, 1), leakage levels finite");
    need(sensor_.azimuths > 0 && sensor_.bins > 0 && sensor_.rotation_hz > 0 &&
             sensor_.range_resolution > 0 && sensor_.encoder_size > 0,
         "the sensor parameters are not usable");
  }

  // Clutter glints: a Poisson-like field of small point reflectors over the world's extent, from
  // a generator seeded by World::seed alone (the same world gets the same glints whatever the
  // simulator's seed), none within glint_route_clearance_m of the route polyline.
  void add_glints() {
    if (options_.glint_density <= 0) return;
    Eigen::Vector2d lo = world_.min_corner, hi = world_.max_corner;
    if (!(hi.x() > lo.x() && hi.y() > lo.y())) {
      lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::max());
      hi = -lo;
      for (const auto& w : world_.walls) {
        lo = lo.cwiseMin(w.a).cwiseMin(w.b);
        hi = hi.cwiseMax(w.a).cwiseMax(w.b);
      }
      for (const auto& sc : world_.scatterers) {
        lo = lo.cwiseMin(sc.position);
        hi = hi.cwiseMax(sc.position);
      }
      if (!(hi.x() > lo.x() && hi.y() > lo.y())) return;
    }
    const double area = (hi - lo).prod();
    const auto count = static_cast<std::int64_t>(std::llround(options_.glint_density * area));
    ensure(count <= 20000000, ErrorCode::kInvalidArgument,
           "radar model: glint_density times the world's area asks for more than 2e7 glints");
    Rng rng(detail::hash64(world_.seed ^ 0xA0761D6478BD642FULL));
    const double spread = options_.glint_rcs_spread_db * std::log(10.0) / 10.0;
    const double median = db_to_power(options_.glint_rcs_db);
    const auto& route = world_.route;
    const double clearance2 = options_.glint_route_clearance_m * options_.glint_route_clearance_m;
    for (std::int64_t i = 0; i < count; ++i) {
      // One draw per statement: the order of evaluation of function arguments is unspecified
      // (GCC and Clang differ), and the same seed must give the same glints everywhere.
      const double x = rng.uniform(lo.x(), hi.x());
      const double y = rng.uniform(lo.y(), hi.y());
      const Eigen::Vector2d p(x, y);
      const double rcs = median * std::exp(spread * rng.normal());
      bool near_route = false;
      for (std::size_t j = 0; j + 1 < route.size() && !near_route; ++j) {
        const Eigen::Vector2d e = route[j + 1] - route[j];
        const double u =
            std::clamp((p - route[j]).dot(e) / std::max(e.squaredNorm(), 1e-12), 0.0, 1.0);
        near_route = (route[j] + u * e - p).squaredNorm() < clearance2;
      }
      if (!near_route) world_.scatterers.push_back(Scatterer{p, rcs, 0.0, 1.0});
    }
  }

  // Gaussian amplitude kernel h (sigma_a = sqrt(2) sigma_p so that |h|^2 has sigma_p), peak 1.
  void build_psf() {
    const double sigma_a = std::sqrt(2.0) * options_.range_psf_sigma_bins;
    psf_half_ = std::max(1, static_cast<int>(std::ceil(3.5 * sigma_a)));
    psf_amp_.resize(2 * psf_half_ + 1);
    psf_pow_.resize(psf_amp_.size());
    psf_energy_ = 0;
    for (int j = -psf_half_; j <= psf_half_; ++j) {
      const double h = std::exp(-0.5 * j * j / (sigma_a * sigma_a));
      psf_amp_[j + psf_half_] = static_cast<float>(h);
      psf_pow_[j + psf_half_] = static_cast<float>(h * h);
      psf_energy_ += h * h;
    }
  }

  /// [linear] loss factor of a return at range r [m].
  double range_loss(double r) const {
    // (r_ref / r)^k 10^(-a r / 10000) as one exp of its log.
    const double rr = std::max(r, options_.near_range_limit);
    return std::exp(options_.range_loss_exponent * (log_reference_range_ - std::log(rr)) -
                    options_.atmospheric_loss_db_per_km * rr * (std::log(10.0) / 10000.0));
  }
  /// [linear] mean noise power at range r [m] before texture, shadowing, streaks and gain.
  double noise_floor(double r) const { return floor_clutter(r) + n_thermal_; }
  /// [linear] the range-dependent (clutter) part of noise_floor.
  double floor_clutter(double r) const {
    const double rr = std::max(r, options_.near_range_limit);
    return n_floor_ /
           (1.0 + std::pow(rr / options_.noise_floor_knee_m, options_.noise_floor_exponent));
  }
  /// Backscatter of wall `index` hit at `point` [m, W] with |cos incidence| c, relative to a
  /// matte reflectivity-1 wall at normal incidence: cos^q(incidence) for matte walls, a mirror lobe
  /// exp(-(theta/theta_s)^2) plus a weak diffuse part for specular ones, times the wall texture.
  double wall_backscatter(int index, const Eigen::Vector2d& point, double incidence_cos) const {
    const Wall& wall = world_.walls[index];
    const double diffuse = std::pow(std::max(incidence_cos, 0.0), options_.wall_incidence_exponent);
    double b = diffuse;
    if (wall.specular) {
      const double theta = std::acos(std::min(1.0, incidence_cos));
      const double lobe = options_.specular_lobe_deg * M_PI / 180.0;
      b = options_.specular_diffuse_fraction * diffuse + std::exp(-(theta * theta) / (lobe * lobe));
    }
    if (options_.wall_texture_db > 0) {
      const double along = (point - wall.a).norm() / options_.wall_texture_m;
      const double g = detail::value_noise_1d(
          world_.seed * 0x2545F4914F6CDD1DULL + static_cast<std::uint64_t>(index), along);
      b *= std::exp(wall_texture_log_ * g - wall_texture_norm_);
    }
    return wall.reflectivity * b;
  }

  // Scatterers bucketed by the world bearing under which they can be seen during the scan: the
  // bearing from 9 poses along the scan, widened by the beam, their angular size and the motion
  // between poses. Nearby ones (inside the motion) go everywhere.
  void build_scatterer_buckets(const std::vector<MotionState>& states) {
    const int n_buckets = kBuckets;
    bucket_start_.assign(n_buckets + 1, 0);
    bucket_items_.clear();
    span_lo_.clear();
    span_hi_.clear();
    span_index_.clear();
    const int n_az = static_cast<int>(states.size());
    constexpr int kSamples = 9;
    Eigen::Vector2d pos[kSamples];
    double step = 0;  // [m] largest motion between successive samples
    for (int j = 0; j < kSamples; ++j) {
      pos[j] =
          states[std::min(n_az - 1, j * (n_az - 1) / (kSamples - 1))].T_world_radar.translation();
      if (j > 0) step = std::max(step, (pos[j] - pos[j - 1]).norm());
    }
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    for (const auto& p : pos) centre += p / kSamples;
    double path_radius = 0;
    for (const auto& p : pos) path_radius = std::max(path_radius, (p - centre).norm());
    const double reach = max_range_ + path_radius;
    std::vector<int> count(n_buckets, 0);
    for (int i = 0; i < static_cast<int>(world_.scatterers.size()); ++i) {
      const Scatterer& s = world_.scatterers[i];
      const double d_centre = (s.position - centre).norm();
      if (d_centre - s.radius > reach) continue;
      double d_min = std::numeric_limits<double>::max();
      double b0 = 0, rel_lo = 0, rel_hi = 0;
      for (int j = 0; j < kSamples; ++j) {
        const Eigen::Vector2d dp = s.position - pos[j];
        d_min = std::min(d_min, dp.norm());
        const double b = std::atan2(dp.y(), dp.x());
        if (j == 0) b0 = b;
        const double rel = detail::wrap_angle(b - b0);
        rel_lo = std::min(rel_lo, rel);
        rel_hi = std::max(rel_hi, rel);
      }
      double lo, hi;
      if (d_min <= s.radius + step + 0.5) {
        lo = -M_PI;
        hi = M_PI;
      } else {
        const double margin = half_span_ + std::asin(std::min(1.0, s.radius / d_min)) +
                              std::atan(step / d_min) + 2.0 * M_PI / n_buckets;
        lo = b0 + rel_lo - margin;
        hi = b0 + rel_hi + margin;
      }
      span_lo_.push_back(lo);
      span_hi_.push_back(hi);
      span_index_.push_back(i);
      for_buckets(lo, hi, [&](int b) { ++count[b]; });
    }
    for (int b = 0; b < n_buckets; ++b) bucket_start_[b + 1] = bucket_start_[b] + count[b];
    bucket_items_.resize(bucket_start_.back());
    std::vector<int> fill(bucket_start_.begin(), bucket_start_.end() - 1);
    for (std::size_t k = 0; k < span_index_.size(); ++k)
      for_buckets(span_lo_[k], span_hi_[k],
                  [&](int b) { bucket_items_[fill[b]++] = span_index_[k]; });
  }

  template <typename F>
  void for_buckets(double lo, double hi, F&& f) const {
    const double w = 2.0 * M_PI / kBuckets;
    if (hi - lo >= 2.0 * M_PI - w) {
      for (int b = 0; b < kBuckets; ++b) f(b);
      return;
    }
    const int b0 = static_cast<int>(std::floor((lo + M_PI) / w));
    const int b1 = static_cast<int>(std::floor((hi + M_PI) / w));
    for (int b = b0; b <= b1; ++b) f(((b % kBuckets) + kBuckets) % kBuckets);
  }

  int bucket_of(double bearing) const {
    const double w = 2.0 * M_PI / kBuckets;
    const int b = static_cast<int>(std::floor((detail::wrap_angle(bearing) + M_PI) / w));
    return std::clamp(b, 0, kBuckets - 1);
  }

  /// (r / r_ref)^x: how much stronger the raw (uncompensated) signal of a return at r [m] is.
  double raw_weight(double r) const {
    return std::exp(options_.phase_noise_range_exponent *
                    (std::log(std::max(r, options_.near_range_limit)) - log_reference_range_));
  }

  // The range-dependent noise floor of this azimuth: the clutter profile times the ground texture
  // at the beam's footprint, shadowed (two-way) by what the central slab meets.
  void shade_floor(const Eigen::Vector2d& origin, const Eigen::Vector2d& u) {
    const int n_bins = sensor_.bins;
    floor_row_.resize(n_bins);
    const auto& ev = events_[options_.sub_rays / 2];
    const bool textured = options_.noise_floor_texture_db > 0;
    if (!textured && ev.empty()) {
      std::copy(noise_profile_.begin(), noise_profile_.end(), floor_row_.begin());
      return;
    }
    const int step = std::max(
        1, static_cast<int>(options_.noise_floor_texture_m / 3.0 / sensor_.range_resolution));
    const std::uint64_t key = detail::hash64(world_.seed ^ 0xC2B2AE3D27D4EB4FULL);
    const double inv_cell = 1.0 / options_.noise_floor_texture_m;
    std::size_t next_event = 0;
    double t = 1.0;
    auto factor_at = [&](int m) {
      const double r = sensor_.range_of_bin(m);
      while (next_event < ev.size() && ev[next_event].range < r) t *= ev[next_event++].factor;
      double f = 1.0 - options_.noise_floor_shadowing * (1.0 - t * t);
      if (textured) {
        const Eigen::Vector2d p = origin + std::max(r, 0.0) * u;
        f *= std::exp(floor_texture_log_ *
                          detail::value_noise_2d(key, p.x() * inv_cell, p.y() * inv_cell) -
                      floor_texture_norm_);
      }
      return f;
    };
    double f0 = factor_at(0);
    for (int m0 = 0; m0 < n_bins; m0 += step) {
      const int m1 = std::min(n_bins - 1, m0 + step);
      const double f1 = m1 > m0 ? factor_at(m1) : f0;
      for (int m = m0; m < m1 || (m == m0 && m1 == m0); ++m) {
        const double w = m1 > m0 ? static_cast<double>(m - m0) / (m1 - m0) : 0.0;
        floor_row_[m] = static_cast<float>(noise_profile_[m] * ((1 - w) * f0 + w * f1));
      }
      f0 = f1;
    }
    floor_row_[n_bins - 1] = static_cast<float>(noise_profile_[n_bins - 1] * f0);
  }

  /// Fractional bin of range r [m].
  double bin_of(double r) const { return sensor_.bin_of_range(r); }

  // A return that stays compact in range: complex amplitude sqrt(P) with a random phase (speckle
  // comes from the sum of such returns), split between the two nearest bins.
  void deposit_point(double range, double power, Rng* rng) {
    if (!(power > 0)) return;
    row_raw_power_ += power * raw_weight(range);
    const double b = bin_of(range);
    const double fl = std::floor(b);
    const int m = static_cast<int>(fl);
    const double f = b - fl;
    if (m < -psf_half_ || m + 1 >= sensor_.bins + psf_half_) return;
    const int i0 = m + psf_half_;
    if (options_.speckle) {
      // Uniform random phase by rejection from the unit disc: +, *, sqrt only (portable).
      double x, y, r2;
      do {
        x = 2.0 * rng->uniform() - 1.0;
        y = 2.0 * rng->uniform() - 1.0;
        r2 = x * x + y * y;
      } while (r2 > 1.0 || r2 < 1e-4);
      const double a = std::sqrt(power / r2);
      re_[i0] += static_cast<float>((1 - f) * a * x);
      im_[i0] += static_cast<float>((1 - f) * a * y);
      re_[i0 + 1] += static_cast<float>(f * a * x);
      im_[i0 + 1] += static_cast<float>(f * a * y);
    } else {
      pw_[i0] += static_cast<float>((1 - f) * power);
      pw_[i0 + 1] += static_cast<float>(f * power);
    }
  }

  // A return spread over [r0, r1] (oblique wall, foliage volume, ground): power P in total, laid
  // into the clutter variance profile, whose speckle the noise generator draws.
  void deposit_spread(double r0, double r1, double power, bool counts_for_streaks = true) {
    if (!(power > 0)) return;
    if (counts_for_streaks) row_raw_power_ += power * raw_weight(0.5 * (r0 + r1));
    double b0 = bin_of(std::min(r0, r1)), b1 = bin_of(std::max(r0, r1));
    const double width = b1 - b0;
    if (width < 1e-9) {
      const int m = static_cast<int>(std::lround(b0));
      if (m >= 0 && m < sensor_.bins) clutter_[m] += static_cast<float>(power);
      return;
    }
    const double density = power / width;
    b0 = std::max(b0, -0.5);
    b1 = std::min(b1, sensor_.bins - 0.5);
    for (int m = static_cast<int>(std::floor(b0 + 0.5));
         m <= static_cast<int>(std::floor(b1 + 0.5)) && m < sensor_.bins; ++m) {
      const double overlap = std::min(b1, m + 0.5) - std::max(b0, m - 0.5);
      if (overlap > 0 && m >= 0) clutter_[m] += static_cast<float>(density * overlap);
    }
  }

  // Walls hit along one slab, nearest first, until max_wall_depth_ of them.
  void trace_walls(const Eigen::Vector2d& origin, const Eigen::Vector2d& dir, double t_max,
                   int ignore_wall, int depth, std::vector<Event>* hits) {
    hits->clear();
    const std::uint32_t stamp = ++wall_counter_;
    grid_.traverse(origin, dir, t_max, [&](std::size_t cell, double t_exit) {
      grid_.for_walls(static_cast<int>(cell), [&](int w) {
        if (wall_stamp_[w] == stamp || w == ignore_wall) return;
        wall_stamp_[w] = stamp;
        double t, c;
        if (detail::intersect_segment(world_.walls[w].a, world_.walls[w].b, origin, dir, &t, &c) &&
            t <= t_max)
          hits->push_back(Event{t, options_.wall_transmission, w, c});
      });
      int known = 0;
      for (const auto& h : *hits) known += h.range <= t_exit ? 1 : 0;
      return known < depth;
    });
    std::sort(hits->begin(), hits->end(),
              [](const Event& a, const Event& b) { return a.range < b.range; });
    if (static_cast<int>(hits->size()) > depth) hits->resize(depth);
  }

  /// Transmission (one way) along slab k in front of range r: product over events nearer than r.
  double transmission(int k, double r) const {
    const auto& ev = events_[k];
    double t = 1.0;
    for (const auto& e : ev) {
      if (e.range >= r) break;
      t *= e.factor;
    }
    return t;
  }

  // The second leg of a specular bounce at `hit` (range t1 along slab k): its first wall and the
  // scatterers in front of it appear at t1 + leg length along the original azimuth.
  void trace_multipath(const Eigen::Vector2d& hit_point, const Eigen::Vector2d& dir_in,
                       const Eigen::Vector2d& normal, double t1, int wall, int k, double t_front,
                       double shift, double gain, Rng* rng) {
    const Eigen::Vector2d dir = dir_in - 2.0 * dir_in.dot(normal) * normal;
    const double leg_max = max_range_ - t1;
    if (leg_max <= 0) return;
    trace_walls(hit_point, dir, leg_max, wall, 1, &leg_hits_);
    const double leg_end = leg_hits_.empty() ? leg_max : leg_hits_.front().range;
    const double base = p_ref_ * options_.multipath_gain * t_front * t_front * gain;
    if (!leg_hits_.empty()) {
      const Event& h = leg_hits_.front();
      const double total = t1 + h.range;
      const double p = base * slab_weight_[k] *
                       wall_backscatter(h.wall, hit_point + h.range * dir, h.incidence_cos) *
                       range_loss(total);
      add_wall_return(total + shift, total, h.incidence_cos, p, rng);
    }
    // Scatterers on the leg, counted in the slab that contains them (angle seen from the mirrored
    // radar, at distance t1 + along). Only the grid cells the leg's axis crosses are searched
    // (4 m cells: wider than a slab out to several hundred metres), and the leg does not shadow.
    const std::uint32_t stamp = ++scatterer_counter_;
    grid_.traverse(hit_point, dir, leg_end, [&](std::size_t cell, double) {
      grid_.for_scatterers(static_cast<int>(cell), [&](int i) {
        if (scatterer_stamp_[i] == stamp) return;
        scatterer_stamp_[i] = stamp;
        const Scatterer& s = world_.scatterers[i];
        const Eigen::Vector2d q = s.position - hit_point;
        const double along = q.dot(dir);
        if (along <= 0 || along > leg_end) return;
        const double perp = dir.x() * q.y() - dir.y() * q.x();
        const double off = std::atan2(perp, t1 + along);
        if (std::abs(off) > slab_width_ / 2) return;
        const double total = t1 + along - s.radius * (1.0 - s.transmission);
        // The mirror flips the beam's orientation: the ghost sits at delta_k - off.
        const double delta = slab_offset_[k] - off;
        const double p = base * s.rcs * std::exp(-0.5 * delta * delta / (sigma_az_ * sigma_az_)) *
                         range_loss(total);
        deposit_point(total + shift, p, rng);
      });
      return true;
    });
  }

  // A wall return from a slab: compact (random-phase point) when its range extent across the slab
  // is under 1.5 bins, else spread uniformly over that extent.
  void add_wall_return(double measured_range, double true_range, double incidence_cos, double power,
                       Rng* rng) {
    const double sin_i = std::sqrt(std::max(0.0, 1.0 - incidence_cos * incidence_cos));
    const double tan_i = std::min(50.0, sin_i / std::max(incidence_cos, 1e-6));
    const double extent = true_range * slab_width_ * tan_i;
    if (extent < 1.5 * sensor_.range_resolution)
      deposit_point(measured_range, power, rng);
    else
      deposit_spread(measured_range - extent / 2, measured_range + extent / 2, power);
  }

  void simulate_azimuth(const MotionState& state, double alpha, double chirp, double gain,
                        double streak, Rng* rng, float* power) {
    const int n_bins = sensor_.bins;
    const int k_rays = options_.sub_rays;
    const std::size_t padded = static_cast<std::size_t>(n_bins + 2 * psf_half_);
    clutter_.assign(n_bins, 0.0f);
    row_raw_power_ = 0;
    if (options_.speckle) {
      re_.assign(padded, 0.0f);
      im_.assign(padded, 0.0f);
    } else {
      pw_.assign(padded, 0.0f);
    }
    const SE2d& T = state.T_world_radar;
    const Eigen::Vector2d origin = T.translation();
    const Eigen::Matrix2d R = T.rotation_matrix();
    const double heading = T.angle();
    const Eigen::Vector2d& v = state.velocity_radar;
    // Measured range = true range + s_n beta d^T v (section 2), d the radar-frame direction.
    auto doppler_shift = [&](const Eigen::Vector2d& d_radar) {
      return options_.doppler ? chirp * beta_ * d_radar.dot(v) : 0.0;
    };

    // Candidate scatterers inside the beam at this instant.
    candidates_.clear();
    const int bucket = bucket_of(heading + alpha);
    for (int i = bucket_start_[bucket]; i < bucket_start_[bucket + 1]; ++i) {
      const int idx = bucket_items_[i];
      const Scatterer& s = world_.scatterers[idx];
      const Eigen::Vector2d q = R.transpose() * (s.position - origin);
      const double rho = q.norm();
      if (rho < 1e-3 || rho - s.radius > max_range_) continue;
      const double delta = detail::wrap_angle(std::atan2(q.y(), q.x()) - alpha);
      const double half_width = std::asin(std::min(1.0, s.radius / rho));
      if (std::abs(delta) > half_span_ + half_width) continue;
      candidates_.push_back(Candidate{idx, rho, delta, half_width, q / rho});
    }

    // Occluders per slab: walls along the slab's axis, scatterers by the fraction they cover.
    events_.resize(k_rays);
    slab_dir_radar_.resize(k_rays);
    for (int k = 0; k < k_rays; ++k) {
      const double a = alpha + slab_offset_[k];
      slab_dir_radar_[k] = Eigen::Vector2d(std::cos(a), std::sin(a));
      trace_walls(origin, R * slab_dir_radar_[k], max_range_, -1, max_wall_depth_, &events_[k]);
      const double lo = slab_offset_[k] - slab_width_ / 2, hi = slab_offset_[k] + slab_width_ / 2;
      for (const auto& c : candidates_) {
        const Scatterer& s = world_.scatterers[c.index];
        if (s.transmission >= 1.0 || c.half_width <= 0) continue;
        const double cover =
            std::min(hi, c.delta + c.half_width) - std::max(lo, c.delta - c.half_width);
        if (cover <= 0) continue;
        const double factor = 1.0 - (1.0 - s.transmission) * std::min(1.0, cover / slab_width_);
        events_[k].push_back(Event{c.range - s.radius, factor, -1, 1.0});
      }
      std::sort(events_[k].begin(), events_[k].end(),
                [](const Event& x, const Event& y) { return x.range < y.range; });
    }

    // Wall returns (and their multipath ghosts).
    for (int k = 0; k < k_rays; ++k) {
      double t_front = 1.0;
      const Eigen::Vector2d dir_world = R * slab_dir_radar_[k];
      const double shift = doppler_shift(slab_dir_radar_[k]);
      for (const auto& e : events_[k]) {
        if (t_front * t_front < 1e-7) break;
        if (e.wall >= 0) {
          const Wall& wall = world_.walls[e.wall];
          const Eigen::Vector2d hit = origin + e.range * dir_world;
          const double p = p_ref_ * slab_weight_[k] *
                           wall_backscatter(e.wall, hit, e.incidence_cos) * range_loss(e.range) *
                           t_front * t_front * gain;
          add_wall_return(e.range + shift, e.range, e.incidence_cos, p, rng);
          if (wall.specular && options_.multipath && options_.multipath_gain > 0) {
            Eigen::Vector2d normal(-(wall.b - wall.a).y(), (wall.b - wall.a).x());
            normal.normalize();
            trace_multipath(hit, dir_world, normal, e.range, e.wall, k, t_front, shift, gain, rng);
          }
        }
        t_front *= e.factor;
      }
    }

    // Scatterer returns: exact two-way pattern, widened by the scatterer's angular size.
    const double s2 = sigma_az_ * sigma_az_;
    for (const auto& c : candidates_) {
      const Scatterer& s = world_.scatterers[c.index];
      const double spread2 = s2 + c.half_width * c.half_width / 4.0;
      const double pattern = std::sqrt(s2 / spread2) * std::exp(-0.5 * c.delta * c.delta / spread2);
      const int k = std::clamp(static_cast<int>(std::floor((c.delta + half_span_) / slab_width_)),
                               0, k_rays - 1);
      const double front = c.range - s.radius;
      const double t = transmission(k, front);
      const double p = p_ref_ * s.rcs * pattern * range_loss(c.range) * t * t * gain;
      if (p < 1e-6 * noise_floor(c.range)) continue;
      const double shift = doppler_shift(c.dir_radar);
      if (s.transmission >= 0.5 && 2.0 * s.radius > 2.0 * sensor_.range_resolution)
        deposit_spread(front + shift, c.range + s.radius + shift, p);  // a foliage volume
      else
        deposit_point(c.range - s.radius * (1.0 - s.transmission) + shift, p, rng);
    }

    shade_floor(origin, R * Eigen::Vector2d(std::cos(alpha), std::sin(alpha)));
    if (options_.ground_strike)
      add_ground(state, alpha, R, origin,
                 doppler_shift(Eigen::Vector2d(std::cos(alpha), std::sin(alpha))), gain);

    finish_row(gain, streak + phase_noise_ * row_raw_power_, rng, power);
  }

  // Ground returns of the tilted beam (M6) along the beam axis, sampled every 1 % of range (at
  // least 2 bins) over the window where the elevation pattern is above -35 dB, and laid into the
  // clutter profile as distributed returns (they speckle like ground clutter does).
  void add_ground(const MotionState& state, double alpha, const Eigen::Matrix2d& R,
                  const Eigen::Vector2d& origin, double shift, double gain) {
    const double tau = -state.pitch * std::cos(alpha) + state.roll * std::sin(alpha);
    const double z_radar = state.ground_height + options_.mount_height;
    const Eigen::Vector2d u = R * Eigen::Vector2d(std::cos(alpha), std::sin(alpha));
    const double z0 = z_radar - world_.terrain.height(origin);
    const double eps_hi = tau + 4.0 * sigma_el_, eps_lo = tau - 4.0 * sigma_el_;
    if (eps_hi <= 0 || z0 <= 0) return;
    // Range window of the flat-ground approximation, widened for terrain relief.
    double rho = std::max(options_.near_range_limit, z0 / std::tan(std::min(eps_hi, 1.4)) / 1.5);
    const double rho_end =
        eps_lo > 0 ? std::min(max_range_, 1.5 * z0 / std::tan(eps_lo)) : max_range_;
    const int centre = options_.sub_rays / 2;
    const bool flat = world_.terrain.waves.empty();
    const double gamma = db_to_power(options_.ground_gamma_db);
    double prev_rho = -1, prev_density = 0;
    while (rho <= rho_end) {
      double z = z0, slope = 0;
      if (!flat) {
        const Eigen::Vector2d q = origin + rho * u;
        z = z_radar - world_.terrain.height(q);
        slope = world_.terrain.gradient(q).dot(u);  // ground rising along the ray: steeper grazing
      }
      double density = 0;  // [power per metre of range]
      const double eps = std::atan2(z, rho);
      const double psi = eps + std::atan(slope);
      if (psi > 0) {
        const double de = eps - tau;
        const double t = transmission(centre, rho);
        density = p_ref_ * gamma * std::pow(std::sin(psi), options_.ground_grazing_exponent) *
                  std::exp(-0.5 * de * de / (sigma_el_ * sigma_el_)) * range_loss(rho) *
                  (rho / options_.reference_range) * t * t * gain;
      }
      if (prev_rho >= 0 && (density > 0 || prev_density > 0)) {
        const double p = 0.5 * (density + prev_density) * (rho - prev_rho);
        if (p > 1e-6 * noise_floor(rho)) deposit_spread(prev_rho + shift, rho + shift, p, false);
      }
      prev_rho = rho;
      prev_density = density;
      rho = std::max(rho + 2.0 * sensor_.range_resolution, rho * 1.01);
    }
  }

  float* power_of_row(int n) {
    return scan_power_.data() + static_cast<std::size_t>(n) * sensor_.bins;
  }

  // The fixed parts of (M9): the ripple r(m) (a linear gain) and the leakage L(m) [power].
  void build_receiver_artefacts() {
    const int n_bins = sensor_.bins;
    ripple_.assign(n_bins, 1.0f);
    leakage_.assign(n_bins, 0.0f);
    const std::uint64_t ripple_seed = seed_ ^ 0x72697070'6c65ULL;  // one radar, one ripple
    for (int m = 0; m < n_bins; ++m) {
      if (options_.range_ripple_db > 0)
        ripple_[m] = static_cast<float>(db_to_power(
            options_.range_ripple_db * detail::value_noise_1d(ripple_seed, m / options_.range_ripple_bins)));
      const double excess = sensor_.range_of_bin(m) - options_.leakage_peak_m;
      const double shape = excess <= 0 ? std::exp(-0.5 * excess * excess / (0.1 * 0.1))
                                       : std::exp(-excess / options_.leakage_decay_m);
      if (options_.leakage_db > -300)
        leakage_[m] = static_cast<float>(db_to_power(options_.leakage_db) * shape);
    }
    sidelobe_level_ = options_.range_sidelobe_db > -300 ? db_to_power(options_.range_sidelobe_db) : 0;
    azimuth_sidelobe_ =
        options_.azimuth_sidelobe_db > -300 ? db_to_power(options_.azimuth_sidelobe_db) : 0;
  }

  // (M9) on the pre-log power of every row P_n(m): azimuth sidelobes (same-chirp rows), range
  // sidelobes (both in the order the antenna and the FFT apply them), then the fixed ripple and
  // leakage of the receiver.
  void add_receiver_artefacts(const ScanImagef& scan) {
    const int n_az = sensor_.azimuths, n_bins = sensor_.bins;
    if (azimuth_sidelobe_ > 0 && n_az > 2) {
      // P'_n = P_n + a sum_k rho^(k-1) (P_{n-kq} + P_{n+kq}), q = 2 with alternating chirps: the
      // rows that see the sidelobe with the chirp it was sent with (the scan wraps around).
      const int step = sensor_.alternating_chirp ? 2 : 1;
      sidelobe_copy_ = scan_power_;
      for (int n = 0; n < n_az; ++n) {
        float* out = power_of_row(n);
        double weight = azimuth_sidelobe_;
        for (int k = 1; k <= 4; ++k, weight *= options_.azimuth_sidelobe_decay) {
          const float w = static_cast<float>(weight);
          const float* a = sidelobe_copy_.data() +
                           static_cast<std::size_t>(((n - k * step) % n_az + n_az) % n_az) * n_bins;
          const float* b =
              sidelobe_copy_.data() + static_cast<std::size_t>((n + k * step) % n_az) * n_bins;
          for (int m = 0; m < n_bins; ++m) out[m] += w * (a[m] + b[m]);
        }
      }
    }
    const float decay = static_cast<float>(std::exp(-1.0 / options_.range_sidelobe_bins));
    const float level = static_cast<float>(sidelobe_level_);
    const float up_leak = static_cast<float>(db_to_power(options_.leakage_up_chirp_db));
    const float saturation = static_cast<float>(db_to_power(options_.saturation_db));
    skirt_.resize(n_bins);
    excess_.resize(n_bins);
    for (int n = 0; n < n_az; ++n) {
      float* p = power_of_row(n);
      if (level > 0) {
        // s * max(0, P - P_sat) by two first-order recursions: sum_{k >= 1} e^(-k / L) (E(m - k) +
        // E(m + k)), E the excess.
        for (int m = 0; m < n_bins; ++m) excess_[m] = std::max(0.0f, p[m] - saturation);
        float acc = 0;
        for (int m = 0; m < n_bins; ++m) {
          skirt_[m] = acc;
          acc = decay * (acc + excess_[m]);
        }
        acc = 0;
        for (int m = n_bins - 1; m >= 0; --m) {
          skirt_[m] += acc;
          acc = decay * (acc + excess_[m]);
        }
        for (int m = 0; m < n_bins; ++m) p[m] += level * skirt_[m];
      }
      const bool up = sensor_.alternating_chirp && scan.up_chirp[n];
      const float leak = static_cast<float>(gain_[n]) * (up ? up_leak : 1.0f);
      for (int m = 0; m < n_bins; ++m) p[m] = ripple_[m] * p[m] + leak * leakage_[m];
    }
  }

  // Noise + clutter speckle, range point-spread and gain for one azimuth, into its pre-log power
  // row. Float arrays and branch-free loops so that the compiler vectorises all but the random
  // draws.
  void finish_row(double gain, double streak, Rng* rng, float* power) {
    const int n_bins = sensor_.bins;
    const int taps = 2 * psf_half_ + 1;
    // Pre-filter variance per bin: what the PSF (energy psf_energy_) turns into the noise floor,
    // plus the distributed clutter deposited above.
    const float a = static_cast<float>(gain / psf_energy_);
    const float b = static_cast<float>((n_thermal_ * gain + streak) / psf_energy_);
    const float* floor_row = floor_row_.data();
    const float* clutter = clutter_.data();
    conv_re_.assign(n_bins, 0.0f);
    float* cr = conv_re_.data();
    if (options_.speckle) {
      random_bits_.resize(n_bins);
      std::uint64_t* bits = random_bits_.data();
      for (int m = 0; m < n_bins; ++m) bits[m] = rng->next();
      // Complex white noise from two 32-bit uniforms in [-1, 1) (variance 1/3 each, so scaled by
      // sqrt(3 var / 2)): after the PSF sum it is Gaussian to within a few per cent.
      float* xr = re_.data() + psf_half_;
      float* xi = im_.data() + psf_half_;
      float* scale = power;  // scratch until the power is computed below
      for (int m = 0; m < n_bins; ++m)
        scale[m] = std::sqrt(1.5f * (floor_row[m] * a + b + clutter[m]));
      for (int m = 0; m < n_bins; ++m) {
        const float s = scale[m] * 0x1.0p-31f;
        xr[m] += s * static_cast<float>(
                         static_cast<std::int32_t>(static_cast<std::uint32_t>(bits[m] >> 32)));
        xi[m] +=
            s * static_cast<float>(static_cast<std::int32_t>(static_cast<std::uint32_t>(bits[m])));
      }
      conv_im_.assign(n_bins, 0.0f);
      float* ci = conv_im_.data();
      for (int j = 0; j < taps; ++j) {
        const float h = psf_amp_[j];
        const float* yr = re_.data() + j;
        const float* yi = im_.data() + j;
        for (int m = 0; m < n_bins; ++m) {
          cr[m] += h * yr[m];
          ci[m] += h * yi[m];
        }
      }
      for (int m = 0; m < n_bins; ++m) power[m] = cr[m] * cr[m] + ci[m] * ci[m];
    } else {
      float* x = pw_.data() + psf_half_;
      for (int m = 0; m < n_bins; ++m) x[m] += floor_row[m] * a + b + clutter[m];
      for (int j = 0; j < taps; ++j) {
        const float h = psf_pow_[j];
        const float* y = pw_.data() + j;
        for (int m = 0; m < n_bins; ++m) cr[m] += h * y[m];
      }
      for (int m = 0; m < n_bins; ++m) power[m] = cr[m];
    }
  }

  static constexpr int kBuckets = 1440;  // 0.25 deg

  World world_;
  SensorParameters sensor_;
  RadarModelOptions options_;
  std::uint64_t seed_;
  int bits_ = 8;
  double beta_ = 0, max_range_ = 0;
  double sigma_az_ = 0, sigma_el_ = 0, half_span_ = 0, slab_width_ = 0;
  std::vector<double> slab_offset_, slab_weight_;
  int psf_half_ = 1;
  std::vector<float> psf_amp_, psf_pow_;
  double psf_energy_ = 1;
  double p_ref_ = 1, n_floor_ = 1, n_thermal_ = 1, phase_noise_ = 0, log_reference_range_ = 0;
  double wall_texture_log_ = 0, wall_texture_norm_ = 0, floor_texture_log_ = 0,
         floor_texture_norm_ = 0;
  double row_raw_power_ = 0;  ///< sum of P_i (r_i / r_ref)^x of the current azimuth (streaks)
  int max_wall_depth_ = 2;
  detail::SpatialGrid grid_;
  std::vector<std::uint32_t> wall_stamp_, scatterer_stamp_;
  std::uint32_t wall_counter_ = 0, scatterer_counter_ = 0;
  // Per-scan and per-azimuth work buffers.
  std::vector<double> gain_, streak_;
  std::vector<int> bucket_start_, bucket_items_, span_index_;
  std::vector<double> span_lo_, span_hi_;
  std::vector<Candidate> candidates_;
  std::vector<std::vector<Event>> events_;
  std::vector<Event> leg_hits_;
  std::vector<Eigen::Vector2d> slab_dir_radar_;
  std::vector<float> clutter_, floor_row_, noise_profile_;
  std::vector<float> scan_power_, sidelobe_copy_, skirt_, excess_, ripple_, leakage_;  // (M9)
  double sidelobe_level_ = 0, azimuth_sidelobe_ = 0;
  std::vector<float> re_, im_, pw_, conv_re_, conv_im_;
  std::vector<std::uint64_t> random_bits_;
};

}  // namespace drtr::sim
