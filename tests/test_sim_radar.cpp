// The radar model (sim/radar_model.hpp): the physics, not only that images exist.
//
// Every prediction below is computed independently of the model, from the motion, the sensor
// traits and beta = DopplerConstants::beta(kappa) (ALGORITHMS.md section 2): where a target must
// appear (row from the azimuth time at which the beam points at it, bin from the range plus
// s_n beta d^T v), what occlusion, multipath and ground strike must do, and that the radiometry
// of a simulated scan matches the real Boreas-RT RAS6 frame.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "drtr/core/scan_image.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/io/polar_png.hpp"
#include "drtr/sim/motion_state.hpp"
#include "drtr/sim/radar_model.hpp"
#include "drtr/sim/radiometry.hpp"
#include "drtr/sim/receiver_artefacts.hpp"
#include "drtr/sim/world.hpp"
#include "drtr/sim/world_generator.hpp"
#include "test_data.hpp"

namespace drtr::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Everything random or diffuse off: the output is the expected power of the returns alone, in
// 16-bit counts (512 per dB) so that peaks can be located to a fraction of a bin.
RadarModelOptions quiet_options() {
  RadarModelOptions o;
  o.speckle = false;
  o.output_bits = 16;
  o.noise_floor_db = -30;
  o.thermal_noise_db = -30;
  o.noise_floor_texture_db = 0;
  o.wall_texture_db = 0;
  o.gain_jitter_db = 0;
  o.streak_probability = 0;
  o.phase_noise_db = -1000;
  o.down_chirp_gain_db = 0;
  o.glint_density = 0;
  o.multipath = false;
  o.ground_strike = false;
  o.range_ripple_db = 0;
  o.leakage_db = -400;
  o.range_sidelobe_db = -400;
  o.azimuth_sidelobe_db = -400;
  return o;
}

// The radar moving at constant body velocity v [m/s] with constant heading, through p0 at t0.
MotionFunction constant_velocity(const Eigen::Vector2d& p0, double heading,
                                 const Eigen::Vector2d& v, std::int64_t t0_us = 0) {
  return [=](std::int64_t t_us) {
    MotionState s;
    s.time_us = t_us;
    const double dt = 1e-6 * static_cast<double>(t_us - t0_us);
    const Eigen::Matrix2d R = SE2d(heading, Eigen::Vector2d::Zero()).rotation_matrix();
    s.T_world_radar = SE2d(heading, p0 + R * v * dt);
    s.velocity_radar = v;
    return s;
  };
}

MotionFunction stationary(const Eigen::Vector2d& p0 = Eigen::Vector2d::Zero(), double heading = 0,
                          double pitch = 0, double roll = 0) {
  return [=](std::int64_t t_us) {
    MotionState s;
    s.time_us = t_us;
    s.T_world_radar = SE2d(heading, p0);
    s.pitch = pitch;
    s.roll = roll;
    return s;
  };
}

World world_with(std::vector<Scatterer> scatterers, std::vector<Wall> walls = {}) {
  World w;
  w.seed = 11;
  w.scatterers = std::move(scatterers);
  w.walls = std::move(walls);
  return w;
}

// Sub-bin peak of row `row` in bins [lo, hi]: the maximum, refined by a parabola through it and
// its neighbours (exact for a Gaussian power spread on the log scale of the output).
double peak_bin(const ScanImagef& scan, int row, int lo, int hi) {
  lo = std::max(lo, 1);
  hi = std::min(hi, scan.bins() - 2);
  int best = lo;
  for (int m = lo; m <= hi; ++m)
    if (scan.intensity(row, m) > scan.intensity(row, best)) best = m;
  const double a = scan.intensity(row, best - 1), b = scan.intensity(row, best),
               c = scan.intensity(row, best + 1);
  const double denom = a - 2 * b + c;
  return denom < 0 ? best + 0.5 * (a - c) / denom : best;
}

float row_max(const ScanImagef& scan, int row, int lo, int hi) {
  lo = std::max(lo, 0);
  hi = std::min(hi, scan.bins() - 1);
  float best = 0;
  for (int m = lo; m <= hi; ++m) best = std::max(best, scan.intensity(row, m));
  return best;
}

// The row whose angle is nearest to `bearing` [rad].
int row_of_bearing(const ScanImagef& scan, double bearing) {
  int best = 0;
  double best_error = 1e9;
  for (int n = 0; n < scan.azimuths(); ++n) {
    const double e =
        std::abs(std::remainder(bearing - static_cast<double>(scan.angle[n]), 2 * M_PI));
    if (e < best_error) {
      best_error = e;
      best = n;
    }
  }
  return best;
}

// ---------------------------------------------------------------------------------------------
// Receiver artefacts (M9), each alone on the quiet model: one point target 30 m ahead.
TEST(RadarModel, ReceiverArtefactsEachDoWhatTheySay) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  const World world = world_with({Scatterer{Eigen::Vector2d(30.0, 0.0), 0.3, 0.0, 0.0}});
  auto scan_with = [&](const RadarModelOptions& o, std::uint32_t index = 0) {
    RadarSimulator sim(world, ras6, o, 4);
    return sim.simulate_scan(0, stationary(), index);
  };
  const RadarModelOptions quiet = quiet_options();
  const ScanImagef base = scan_with(quiet);
  const int row = row_of_bearing(base, 0.0);
  const int target = static_cast<int>(std::lround(peak_bin(base, row, 600, 800)));
  const double counts_per_db = 512;

  // Leakage: the same near-range power in every row, leakage_up_chirp_db more on up-chirp rows.
  RadarModelOptions leak = quiet;
  leak.leakage_db = quiet.noise_floor_db + 40;
  const ScanImagef l = scan_with(leak);
  const int near = static_cast<int>(std::lround((leak.leakage_peak_m + 0.31) / ras6.range_resolution));
  for (int n = 2; n < 6; ++n)
    EXPECT_NEAR(l.intensity(n, near) - l.intensity(n - 2, near), 0.0, 1.0);
  const double up_minus_down = l.up_chirp[1] ? l.intensity(1, near) - l.intensity(0, near)
                                             : l.intensity(0, near) - l.intensity(1, near);
  EXPECT_NEAR(up_minus_down / counts_per_db, leak.leakage_up_chirp_db, 0.05);
  EXPECT_EQ(l.intensity(row, target), base.intensity(row, target));  // nothing far away

  // Range ripple: a fixed gain per bin, the same in every row and every scan.
  RadarModelOptions flat = quiet;
  flat.thermal_noise_db = 20;  // a flat floor for the ripple to show on
  RadarModelOptions ripple = flat;
  ripple.range_ripple_db = 0.5;
  const ScanImagef r0 = scan_with(ripple, 0), r1 = scan_with(ripple, 1), f0 = scan_with(flat);
  double sum2 = 0;
  for (int m = 0; m < r0.bins(); ++m) {
    EXPECT_EQ(r0.intensity(5, m), r1.intensity(5, m));
    const double d = (r0.intensity(7, m) - f0.intensity(7, m)) / counts_per_db;
    sum2 += d * d;
  }
  const double ripple_std = std::sqrt(sum2 / r0.bins());
  EXPECT_GT(ripple_std, 0.25);
  EXPECT_LT(ripple_std, 0.6);

  // Saturation skirts: only above P_sat, falling as exp(-k / L) away from the return.
  RadarModelOptions skirt = quiet;
  skirt.range_sidelobe_db = -30;
  skirt.saturation_db = quiet.noise_floor_db;  // everything above the floor saturates
  const ScanImagef k = scan_with(skirt);
  const double at30 = k.intensity(row, target + 30), at70 = k.intensity(row, target + 70);
  EXPECT_GT(at30, base.intensity(row, target + 30) + 10 * counts_per_db);
  // 40 bins further on, 40 / L nepers lower: 10 log10(e) 40 / L dB.
  EXPECT_NEAR((at30 - at70) / counts_per_db, 10.0 * std::log10(std::exp(1.0)) * 40.0 / skirt.range_sidelobe_bins, 0.3);
  skirt.saturation_db = 300;  // nothing saturates: no skirt
  EXPECT_EQ(scan_with(skirt).intensity(row, target + 30), base.intensity(row, target + 30));

  // Azimuth sidelobes: row n gains a rho^(k-1) of the power of the same-chirp rows n +- 2k.
  RadarModelOptions side = quiet;
  side.azimuth_sidelobe_db = -20;
  const ScanImagef a = scan_with(side);
  const int n_az = a.azimuths();
  auto power = [&](const ScanImagef& s, int n, int m) {
    return std::pow(10.0, s.intensity((n % n_az + n_az) % n_az, m) / (10.0 * counts_per_db));
  };
  for (const int n : {row + 3, row + 4, row + 6}) {
    double expected = power(base, n, target), weight = std::pow(10.0, -2.0);
    for (int j = 1; j <= 4; ++j, weight *= side.azimuth_sidelobe_decay)
      expected += weight * (power(base, n - 2 * j, target) + power(base, n + 2 * j, target));
    EXPECT_NEAR(power(a, n, target) / expected, 1.0, 0.002) << "row offset " << n - row;
  }
}

TEST(ReceiverArtefacts, VariationDrawsFactorsInTheDocumentedRange) {
  const ReceiverArtefactFactors none = draw_receiver_artefact_factors(0, 1, 0);
  for (std::size_t i = 0; i < ReceiverArtefactFactors::kNames.size(); ++i) EXPECT_EQ(none[i], 1.0);
  double lo = 10, hi = -10;
  for (std::uint32_t run = 0; run < 200; ++run) {
    const ReceiverArtefactFactors f = draw_receiver_artefact_factors(1, 7, run);
    for (std::size_t i = 0; i < ReceiverArtefactFactors::kNames.size(); ++i) {
      lo = std::min(lo, f[i]);
      hi = std::max(hi, f[i]);
    }
  }
  EXPECT_GE(lo, 0.0);
  EXPECT_LT(lo, 0.05);
  EXPECT_LE(hi, 3.0);
  EXPECT_GT(hi, 2.95);
  const ReceiverArtefactFactors half = draw_receiver_artefact_factors(0.5, 7, 3);
  for (std::size_t i = 0; i < ReceiverArtefactFactors::kNames.size(); ++i) {
    EXPECT_GE(half[i], 0.5);
    EXPECT_LE(half[i], 2.0);
  }
  EXPECT_EQ(draw_receiver_artefact_factors(1, 7, 3).leakage, draw_receiver_artefact_factors(1, 7, 3).leakage);
  EXPECT_NE(draw_receiver_artefact_factors(1, 7, 3).leakage, draw_receiver_artefact_factors(1, 7, 4).leakage);
  EXPECT_THROW(draw_receiver_artefact_factors(1.5, 7, 0), Error);
  EXPECT_THROW(draw_receiver_artefact_factors(std::nan(""), 7, 0), Error);

  // Scaling: 0 turns each effect off, 3 is 3 times its level.
  ReceiverArtefactFactors off;
  for (std::size_t i = 0; i < ReceiverArtefactFactors::kNames.size(); ++i) off[i] = 0;
  const RadarModelOptions d;
  const RadarModelOptions z = scale_receiver_artefacts(d, off);
  EXPECT_EQ(z.range_ripple_db, 0);
  EXPECT_EQ(z.down_chirp_gain_db, 0);
  EXPECT_EQ(z.streak_probability, 0);
  EXPECT_LT(z.leakage_db, -300);
  EXPECT_LT(z.range_sidelobe_db, -300);
  EXPECT_LT(z.azimuth_sidelobe_db, -300);
  EXPECT_LT(z.noise_floor_db, -300);
  ReceiverArtefactFactors three;
  for (std::size_t i = 0; i < ReceiverArtefactFactors::kNames.size(); ++i) three[i] = 3;
  const RadarModelOptions t = scale_receiver_artefacts(d, three);
  EXPECT_NEAR(t.leakage_db - d.leakage_db, 10 * std::log10(3.0), 1e-12);
  EXPECT_NEAR(t.range_ripple_db, 3 * d.range_ripple_db, 1e-12);
  EXPECT_NEAR(t.streak_probability, 3 * d.streak_probability, 1e-12);
  three.leakage = -1;
  EXPECT_THROW(scale_receiver_artefacts(d, three), Error);
  // The simulator accepts what the scaling gives.
  EXPECT_NO_THROW(RadarSimulator(world_with({}), sensor_parameters<RAS6>(), z, 1));
}

TEST(RadarModel, ScanMetadataLikeTheRealFrame) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  RadarSimulator sim(world_with({}), ras6, quiet_options(), 1);
  const std::int64_t start = 1733239501859565;
  const ScanImagef scan = sim.simulate_scan(start, stationary(), 0);
  ASSERT_EQ(scan.azimuths(), 400);
  ASSERT_EQ(scan.bins(), 6848);
  EXPECT_NO_THROW(scan.validate("simulated RAS6"));
  for (int n = 0; n < 400; ++n) {
    EXPECT_EQ(scan.encoder[n], 7 + 14 * n);  // the real frame: 7, 21, 35, ... 5593
    EXPECT_FLOAT_EQ(scan.angle[n], encoder_to_angle<float>(7 + 14 * n, 5600));
    EXPECT_EQ(scan.up_chirp[n], n % 2);  // row 0 down-chirp, like the real frame
    EXPECT_EQ(scan.valid[n], 1);
    EXPECT_EQ(scan.time_us[n], start + 625 * n);  // 1/1600 s per azimuth, no jitter by default
  }
  // The same encoder counts and chirp flags as the real frame, row by row.
  if (std::filesystem::exists(test::real_ras6_frame())) {
    const ScanImagef real = read_polar_png(test::real_ras6_frame());
    EXPECT_EQ(scan.encoder, real.encoder);
    EXPECT_EQ(scan.up_chirp, real.up_chirp);
    EXPECT_EQ(scan.valid, real.valid);
  }

  const SensorParameters ras3 = sensor_parameters<RAS3>();
  RadarModelOptions jittery = quiet_options();
  jittery.azimuth_time_jitter_us = 200;  // large, to exercise the clamp
  RadarSimulator sim3(world_with({}), ras3, jittery, 1);
  const ScanImagef scan3 = sim3.simulate_scan(start, stationary(), 0);
  EXPECT_NO_THROW(scan3.validate("simulated RAS3"));
  ASSERT_EQ(scan3.bins(), 1712);
  bool jittered = false;
  for (int n = 0; n < 400; ++n) {
    EXPECT_EQ(scan3.encoder[n], 20 + 40 * n);  // 16000 counts / 400 azimuths, half-step offset
    EXPECT_EQ(scan3.up_chirp[n], 1);
    EXPECT_LE(std::abs(scan3.time_us[n] - (start + 625 * n)), 312);  // +-(625/2 - 1), rounded
    jittered = jittered || scan3.time_us[n] != start + 625 * n;
    if (n > 0) {
      EXPECT_GT(scan3.time_us[n], scan3.time_us[n - 1]);
    }
  }
  EXPECT_TRUE(jittered);
  EXPECT_EQ(sim3.output_bits(), 16);  // the RAS3 streams 16-bit bins (sensor traits)
  EXPECT_EQ(RadarSimulator(world_with({}), ras6).output_bits(), 8);
}

TEST(RadarModel, RejectsOptionsOutOfTheirDomain) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  RadarModelOptions o;
  o.output_bits = 12;
  EXPECT_THROW(RadarSimulator(world_with({}), ras6, o), Error);
  o = {};
  o.sub_rays = 4;
  EXPECT_THROW(RadarSimulator(world_with({}), ras6, o), Error);
  o = {};
  o.up_chirp_sign = 0.5;
  EXPECT_THROW(RadarSimulator(world_with({}), ras6, o), Error);
  o = {};
  o.wall_transmission = 1.5;
  EXPECT_THROW(RadarSimulator(world_with({}), ras6, o), Error);
}

// A stationary radar and one point target: the brightest pixel is the row whose angle is the
// target's bearing and the bin whose range is the target's range.
TEST(RadarModel, PointTargetAtTheRightRowAndBin) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  for (const auto& [row, range] :
       std::vector<std::pair<int, double>>{{37, 23.4}, {250, 61.87}, {399, 8.02}}) {
    const double bearing = 2 * M_PI * (7 + 14 * row) / 5600.0;
    const Eigen::Vector2d p0(3.0, -2.0);
    const double heading = 0.4;
    // Target at (range, bearing) in the radar frame, placed in the world.
    const Eigen::Vector2d target =
        SE2d(heading, p0) * Eigen::Vector2d(range * std::cos(bearing), range * std::sin(bearing));
    RadarSimulator sim(world_with({Scatterer{target, 1.0, 0.0, 0.0}}), ras6, quiet_options(), 3);
    const ScanImagef scan = sim.simulate_scan(0, stationary(p0, heading), 0);
    Eigen::Index r, c;
    scan.intensity.maxCoeff(&r, &c);
    EXPECT_EQ(r, row);
    const double expected_bin = ras6.bin_of_range(range);
    EXPECT_NEAR(static_cast<double>(c), expected_bin, 0.51);
    EXPECT_NEAR(peak_bin(scan, row, static_cast<int>(c) - 20, static_cast<int>(c) + 20),
                expected_bin, 0.05);
    // The beam: neighbouring azimuths (0.9 deg off) see it about 6 dB weaker (two-way Gaussian,
    // one-way FWHM 1.8 deg: G = exp(-(0.9 deg)^2 / (2 sigma^2)), sigma = 1.8 deg / (4 sqrt(ln 2))).
    const double sigma = 1.8 * kDeg / (4 * std::sqrt(std::log(2.0)));
    const double expected_db = 10 * std::log10(std::exp(-0.5 * std::pow(0.9 * kDeg / sigma, 2)));
    const int next = (row + 1) % 400;
    const double measured_db =
        (row_max(scan, next, static_cast<int>(c) - 3, static_cast<int>(c) + 3) -
         scan.intensity(r, c)) /
        512.0;
    EXPECT_NEAR(measured_db, expected_db, 0.1);
  }
}

// Received power follows P_ref * rcs * (r_ref / r)^k * 10^(-a r / 10000) on the beam axis.
TEST(RadarModel, RangeAttenuationAndLogLaw) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  RadarModelOptions o = quiet_options();
  std::vector<Scatterer> targets;
  // Bin-centred ranges near 10, 40 and 160 m, so that a sample falls on the peak.
  std::vector<double> ranges;
  for (const double r : {10.0, 40.0, 160.0})
    ranges.push_back(ras6.range_of_bin(std::round(ras6.bin_of_range(r))));
  const std::vector<int> rows = {10, 110, 210};
  for (std::size_t i = 0; i < ranges.size(); ++i) {
    const double a = 2 * M_PI * (7 + 14 * rows[i]) / 5600.0;
    targets.push_back(
        Scatterer{ranges[i] * Eigen::Vector2d(std::cos(a), std::sin(a)), 1.0, 0.0, 0.0});
  }
  RadarSimulator sim(world_with(targets), ras6, o, 1);
  const ScanImagef scan = sim.simulate_scan(0, stationary(), 0);
  for (std::size_t i = 0; i < ranges.size(); ++i) {
    const double r = ranges[i];
    const double expected_db = o.target_power_db -
                               10 * o.range_loss_exponent * std::log10(r / o.reference_range) -
                               o.atmospheric_loss_db_per_km * r / 1000.0;
    const int m = static_cast<int>(std::lround(ras6.bin_of_range(r)));
    EXPECT_NEAR(row_max(scan, rows[i], m - 5, m + 5) / 512.0, expected_db, 0.01) << "range " << r;
  }
}

// Moving at 10 m/s: each azimuth is taken at its own time and pose (motion distortion), and its
// range is shifted by s_n beta d^T v (Doppler). The prediction below uses only the motion, the
// azimuth times and angles of the scan, and beta.
TEST(RadarModel, MovingTargetLandsWhereMotionAndDopplerPredict) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  const double beta = DopplerConstants::beta(ras6.doppler_kappa);
  const Eigen::Vector2d v(10.0, 0.0);
  const double heading = 0.3;
  const Eigen::Vector2d p0(5.0, 7.0);
  const MotionFunction motion = constant_velocity(p0, heading, v);
  // Targets seen early, mid-scan and late (when the radar has moved about 2 m): each is placed
  // on the axis of a row at that row's nominal time, so that exactly one row points at it.
  std::vector<Eigen::Vector2d> targets;
  for (const auto& [design_row, range] :
       std::vector<std::pair<int, double>>{{23, 31.0}, {151, 26.0}, {330, 36.0}, {370, 35.5}}) {
    const double a = 2 * M_PI * (7 + 14 * design_row) / 5600.0;
    targets.push_back(motion(1000000 + 625 * design_row).T_world_radar *
                      (range * Eigen::Vector2d(std::cos(a), std::sin(a))));
  }
  for (const Eigen::Vector2d& q : targets) {
    RadarSimulator sim(world_with({Scatterer{q, 1.0, 0.0, 0.0}}), ras6, quiet_options(), 5);
    const ScanImagef scan = sim.simulate_scan(1000000, motion, 0);
    // Predicted row: the azimuth whose beam points closest to the target at its own time.
    int row = -1;
    double best = 1e9, second = 1e9;
    for (int n = 0; n < 400; ++n) {
      const MotionState st = motion(scan.time_us[n]);
      const Eigen::Vector2d q_r = st.T_world_radar.inverse() * q;
      const double e =
          std::abs(std::remainder(std::atan2(q_r.y(), q_r.x()) - scan.angle[n], 2 * M_PI));
      if (e < best) {
        second = best;
        best = e;
        row = n;
      } else if (e < second) {
        second = e;
      }
    }
    ASSERT_GT(second - best, 0.2 * kDeg) << "ambiguous test geometry";
    const MotionState st = motion(scan.time_us[row]);
    const Eigen::Vector2d q_r = st.T_world_radar.inverse() * q;
    const double s = scan.up_chirp[row] ? 1.0 : -1.0;
    const double measured_range = q_r.norm() + s * beta * (q_r / q_r.norm()).dot(v);
    const double expected_bin = ras6.bin_of_range(measured_range);

    Eigen::Index r, c;
    scan.intensity.maxCoeff(&r, &c);
    EXPECT_EQ(r, row);
    const double bin = peak_bin(scan, row, static_cast<int>(c) - 20, static_cast<int>(c) + 20);
    EXPECT_NEAR(bin, expected_bin, 0.1);
    // The Doppler shift is many bins: the other sign or no shift is far off.
    EXPECT_GT(std::abs(bin - ras6.bin_of_range(q_r.norm())), 3.0);

    // The undistortion operator h (section 2) with the true motion maps the pixel back onto the
    // target in the scan-start frame: radially to a small fraction of a bin.
    const double tau = 1e-6 * static_cast<double>(scan.time_us[row] - scan.time_us[0]);
    const Eigen::Vector2d d(std::cos(scan.angle[row]), std::sin(scan.angle[row]));
    const Eigen::Vector2d undistorted =
        (ras6.range_of_bin(bin) - s * beta * d.dot(v)) * d + v * tau;
    const Eigen::Vector2d truth = motion(scan.time_us[0]).T_world_radar.inverse() * q;
    const Eigen::Vector2d rel = truth - v * tau;  // target seen from the radar at its row time
    const Eigen::Vector2d u = rel.normalized();
    EXPECT_NEAR((undistorted - truth).dot(u), 0.0, 0.01);
    EXPECT_LT(std::abs((undistorted - truth).dot(Eigen::Vector2d(-u.y(), u.x()))),
              rel.norm() * 0.5 * kDeg);
  }
}

// Alternating chirps: up and down rows see the same target 2 beta d^T v / range_resolution bins
// apart (RAS6); a sensor with one chirp direction shifts every row the same way (RAS3).
TEST(RadarModel, ChirpParityShiftsReturnsByTheExpectedBins) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  const double beta = DopplerConstants::beta(ras6.doppler_kappa);
  const Eigen::Vector2d v(12.0, 1.5);
  const int row = 51;  // up-chirp (odd), 46 deg: d^T v = 9.4 m/s
  const double bearing = 2 * M_PI * (7 + 14 * row) / 5600.0;
  // Place the target where the beam of `row` points at it, at its own time.
  const MotionFunction motion = constant_velocity(Eigen::Vector2d::Zero(), 0.0, v);
  const double t_row = 625e-6 * row;
  const Eigen::Vector2d q =
      v * t_row + 40.0 * Eigen::Vector2d(std::cos(bearing), std::sin(bearing));
  RadarSimulator sim(world_with({Scatterer{q, 1.0, 0.0, 0.0}}), ras6, quiet_options(), 2);
  const ScanImagef scan = sim.simulate_scan(0, motion, 0);
  ASSERT_EQ(scan.up_chirp[row], 1);
  ASSERT_EQ(scan.up_chirp[row - 1], 0);
  ASSERT_EQ(scan.up_chirp[row + 1], 0);
  const Eigen::Vector2d d(std::cos(bearing), std::sin(bearing));
  const double sigma_bins = 2 * beta * d.dot(v) / ras6.range_resolution;
  ASSERT_GT(sigma_bins, 10.0);
  const int centre = static_cast<int>(ras6.bin_of_range(40.0));
  const double up = peak_bin(scan, row, centre - 40, centre + 40);
  for (int other : {row - 1, row + 1}) {
    const double down = peak_bin(scan, other, centre - 40, centre + 40);
    // Between adjacent rows the geometry changes by a few hundredths of a bin only: the radar
    // moves 7.5 mm and the target's bearing by 0.9 deg.
    const MotionState a = motion(scan.time_us[row]), b = motion(scan.time_us[other]);
    const double geometric =
        ((a.T_world_radar.inverse() * q).norm() - (b.T_world_radar.inverse() * q).norm()) /
        ras6.range_resolution;
    EXPECT_NEAR(up - down - geometric, sigma_bins, 0.3) << "rows " << row << " and " << other;
  }

  // RAS3: no alternation, one constant sign (+1 by default): no parity difference between rows,
  // but every row is shifted by +beta d^T v.
  const SensorParameters ras3 = sensor_parameters<RAS3>();
  const double beta3 = DopplerConstants::beta(ras3.doppler_kappa);
  const double bearing3 = 2 * M_PI * (20 + 40 * row) / 16000.0;
  const Eigen::Vector2d d3(std::cos(bearing3), std::sin(bearing3));
  const Eigen::Vector2d q3 = v * t_row + 40.0 * d3;
  RadarSimulator sim3(world_with({Scatterer{q3, 1.0, 0.0, 0.0}}), ras3, quiet_options(), 2);
  const ScanImagef scan3 = sim3.simulate_scan(0, motion, 0);
  const int c3 = static_cast<int>(ras3.bin_of_range(40.0));
  const double b0 = peak_bin(scan3, row, c3 - 40, c3 + 40);
  EXPECT_NEAR(b0, ras3.bin_of_range(40.0 + beta3 * d3.dot(v)), 0.1);
  for (int other : {row - 1, row + 1}) {
    const MotionState a = motion(scan3.time_us[row]), b = motion(scan3.time_us[other]);
    const double geometric =
        ((a.T_world_radar.inverse() * q3).norm() - (b.T_world_radar.inverse() * q3).norm()) /
        ras3.range_resolution;
    // The other rows see the target 0.9 deg off their axis: its direction d differs by that much.
    EXPECT_NEAR(b0 - peak_bin(scan3, other, c3 - 40, c3 + 40) - geometric, 0.0, 0.3);
  }

  // The flag-to-sign mapping is an option: flipping it swaps the parity difference.
  RadarModelOptions flipped = quiet_options();
  flipped.up_chirp_sign = -1;
  RadarSimulator sim_flipped(world_with({Scatterer{q, 1.0, 0.0, 0.0}}), ras6, flipped, 2);
  const ScanImagef scan_flipped = sim_flipped.simulate_scan(0, motion, 0);
  EXPECT_NEAR(peak_bin(scan_flipped, row, centre - 40, centre + 40),
              ras6.bin_of_range(40.0 - beta * d.dot(v)), 0.1);
  // Doppler off: the true range.
  RadarModelOptions still = quiet_options();
  still.doppler = false;
  RadarSimulator sim_still(world_with({Scatterer{q, 1.0, 0.0, 0.0}}), ras6, still, 2);
  EXPECT_NEAR(peak_bin(sim_still.simulate_scan(0, motion, 0), row, centre - 40, centre + 40),
              ras6.bin_of_range(40.0), 0.1);
}

// The nearest strong return shadows what is behind it: a wall lets wall_transmission through
// (two ways), a scatterer its transmission times the part of the beam it covers.
TEST(RadarModel, OcclusionHidesATargetBehindAWall) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  const RadarModelOptions o = quiet_options();
  const int row = 0;  // beam along +x (0.45 deg)
  const double a = 2 * M_PI * 7 / 5600.0;
  const Eigen::Vector2d target = 30.0 * Eigen::Vector2d(std::cos(a), std::sin(a));
  const Wall wall{Eigen::Vector2d(15, -6), Eigen::Vector2d(15, 6), 1.0, false};
  const int m = static_cast<int>(std::lround(ras6.bin_of_range(30.0)));

  RadarSimulator open(world_with({Scatterer{target, 1.0, 0.0, 0.0}}), ras6, o, 1);
  RadarSimulator walled(world_with({Scatterer{target, 1.0, 0.0, 0.0}}, {wall}), ras6, o, 1);
  const ScanImagef seen = open.simulate_scan(0, stationary(), 0);
  const ScanImagef hidden = walled.simulate_scan(0, stationary(), 0);
  const double visible_db = row_max(seen, row, m - 5, m + 5) / 512.0;
  const double hidden_db = row_max(hidden, row, m - 5, m + 5) / 512.0;
  EXPECT_GT(visible_db, 60.0);
  // Two passes through the wall: 20 log10(0.03) = -30.5 dB.
  EXPECT_NEAR(hidden_db - visible_db, 20 * std::log10(o.wall_transmission), 0.5);
  // The wall itself is there, at 15 m / cos(0.45 deg).
  EXPECT_NEAR(peak_bin(hidden, row, 200, 500), ras6.bin_of_range(15.0 / std::cos(a)), 0.1);

  // An opaque wall hides it completely (down to the output floor).
  RadarModelOptions opaque = o;
  opaque.wall_transmission = 0;
  RadarSimulator blocked(world_with({Scatterer{target, 1.0, 0.0, 0.0}}, {wall}), ras6, opaque, 1);
  EXPECT_EQ(row_max(blocked.simulate_scan(0, stationary(), 0), row, m - 5, m + 5), 0.0f);

  // A wide opaque scatterer (a tree trunk covering the whole beam) shadows like an opaque wall;
  // a thin pole covering a small part of the beam only dims it a little.
  RadarSimulator trunk(
      world_with({Scatterer{target, 1.0, 0.0, 0.0},
                  Scatterer{10.0 * Eigen::Vector2d(std::cos(a), std::sin(a)), 1.0, 0.6, 0.0}}),
      ras6, o, 1);
  EXPECT_LT(row_max(trunk.simulate_scan(0, stationary(), 0), row, m - 5, m + 5) / 512.0,
            visible_db - 40.0);
  RadarSimulator pole(
      world_with({Scatterer{target, 1.0, 0.0, 0.0},
                  Scatterer{10.0 * Eigen::Vector2d(std::cos(a), std::sin(a)), 0.1, 0.02, 0.0}}),
      ras6, o, 1);
  const double dimmed_db =
      row_max(pole.simulate_scan(0, stationary(), 0), row, m - 5, m + 5) / 512.0;
  EXPECT_LT(dimmed_db, visible_db - 0.05);
  EXPECT_GT(dimmed_db, visible_db - 6.0);
}

// A specular wall mirrors the beam: a target in front of it appears again behind the wall, at its
// mirror image (azimuth and total path length), weaker; a matte wall makes no ghost.
TEST(RadarModel, MultipathGhostBehindASpecularWall) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  RadarModelOptions o = quiet_options();
  o.multipath = true;
  const Eigen::Vector2d target(20.0, 5.0);
  const Eigen::Vector2d ghost(20.0, 15.0);  // mirrored across the wall y = 10
  const Wall glass{Eigen::Vector2d(-50, 10), Eigen::Vector2d(50, 10), 1.0, true};
  Wall brick = glass;
  brick.specular = false;

  const double ghost_range = ghost.norm();  // 25 m: 16.7 m to the wall, 8.3 m back to the target
  RadarSimulator mirror(world_with({Scatterer{target, 1.0, 0.0, 0.0}}, {glass}), ras6, o, 1);
  RadarSimulator matte(world_with({Scatterer{target, 1.0, 0.0, 0.0}}, {brick}), ras6, o, 1);
  const ScanImagef with_ghost = mirror.simulate_scan(0, stationary(), 0);
  const ScanImagef without = matte.simulate_scan(0, stationary(), 0);
  const int ghost_row = row_of_bearing(with_ghost, std::atan2(ghost.y(), ghost.x()));
  const int m = static_cast<int>(std::lround(ras6.bin_of_range(ghost_range)));
  const int direct_row = row_of_bearing(with_ghost, std::atan2(target.y(), target.x()));
  const int md = static_cast<int>(std::lround(ras6.bin_of_range(target.norm())));

  const double direct_db = row_max(with_ghost, direct_row, md - 5, md + 5) / 512.0;
  const double ghost_db = row_max(with_ghost, ghost_row, m - 30, m + 30) / 512.0;
  EXPECT_NEAR(peak_bin(with_ghost, ghost_row, m - 30, m + 30), ras6.bin_of_range(ghost_range), 0.6);
  // Weaker than the direct return by the multipath gain and the longer path (the beam pattern
  // of the ghost row costs a little more: its axis is not exactly on the mirror image).
  const double expected_drop = 10 * std::log10(o.multipath_gain) -
                               10 * o.range_loss_exponent * std::log10(ghost_range / target.norm());
  EXPECT_LT(ghost_db - direct_db, expected_drop + 0.5);
  EXPECT_GT(ghost_db - direct_db, expected_drop - 3.0);
  // Behind the matte wall there is only what leaks through it (nothing is there) and the wall's
  // own spread: far below the ghost.
  EXPECT_LT(row_max(without, ghost_row, m - 30, m + 30) / 512.0, ghost_db - 30.0);
  EXPECT_NEAR(row_max(without, direct_row, md - 5, md + 5) / 512.0, direct_db, 0.01);
  // Nothing ghosts with multipath switched off.
  RadarModelOptions off = o;
  off.multipath = false;
  RadarSimulator no_multipath(world_with({Scatterer{target, 1.0, 0.0, 0.0}}, {glass}), ras6, off,
                              1);
  EXPECT_LT(
      row_max(no_multipath.simulate_scan(0, stationary(), 0), ghost_row, m - 30, m + 30) / 512.0,
      ghost_db - 30.0);
}

// Pitched down, the beam meets flat ground at mount_height / tan(tilt) ahead (its axis) and at
// mount_height / tan(tilt + FWHM/2) (its lower half-power edge); the ring peaks between the two
// (nearer ground is brighter), moves in as the pitch grows, is absent when level, and roll tilts
// it to the side.
TEST(RadarModel, GroundStrikeFollowsPitchAndRoll) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  RadarModelOptions o = quiet_options();
  o.ground_strike = true;
  o.mount_height = 1.8;
  RadarSimulator sim(world_with({}), ras6, o, 1);
  const int ahead = 0, right = 100, behind = 200, left = 300;
  auto peak_range = [&](const ScanImagef& scan, int row) {
    return ras6.range_of_bin(peak_bin(scan, row, 20, scan.bins() - 3));
  };
  const ScanImagef level = sim.simulate_scan(0, stationary(), 0);
  const float level_max = level.intensity.maxCoeff();

  double previous = 1e9;
  for (const double pitch_deg : {-2.5, -3.5, -5.0}) {
    const double tilt = -pitch_deg * kDeg;
    const ScanImagef scan =
        sim.simulate_scan(0, stationary(Eigen::Vector2d::Zero(), 0, pitch_deg * kDeg), 0);
    const double axis_hit = o.mount_height / std::tan(tilt);
    const double edge_hit =
        o.mount_height / std::tan(tilt + 0.5 * o.elevation_beam_width_deg * kDeg);
    const double r = peak_range(scan, ahead);
    EXPECT_GT(r, edge_hit) << "pitch " << pitch_deg;
    EXPECT_LT(r, axis_hit) << "pitch " << pitch_deg;
    EXPECT_LT(r, previous);
    previous = r;
    // Clearly visible: far above what a level radar sees anywhere.
    EXPECT_GT(scan.intensity.row(ahead).maxCoeff() / 512.0, level_max / 512.0 + 15.0);
    // Tilted up behind: no strike.
    EXPECT_LT(scan.intensity.row(behind).maxCoeff(), level_max + 1.0f);
    // At 90 deg the pitch does not tilt the beam.
    EXPECT_LT(scan.intensity.row(right).maxCoeff(),
              scan.intensity.row(ahead).maxCoeff() - 10 * 512.0f);
  }
  // Right side down: the ring moves to the right, at the same range law.
  const ScanImagef rolled =
      sim.simulate_scan(0, stationary(Eigen::Vector2d::Zero(), 0, 0, 4.0 * kDeg), 0);
  EXPECT_GT(peak_range(rolled, right), o.mount_height / std::tan((4.0 + 0.9) * kDeg));
  EXPECT_LT(peak_range(rolled, right), o.mount_height / std::tan(4.0 * kDeg));
  EXPECT_LT(rolled.intensity.row(left).maxCoeff(), level_max + 1.0f);
  // It repeats exactly when the viewpoint repeats (not random per scan), even with speckle off
  // or on: the expected image is the same whatever the scan index.
  const ScanImagef again =
      sim.simulate_scan(500000, stationary(Eigen::Vector2d::Zero(), 0, 0, 4.0 * kDeg), 7);
  EXPECT_TRUE(again.intensity == rolled.intensity);
}

TEST(RadarModel, SameSeedSameBytesDifferentSeedDiffers) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  World w = world_with({Scatterer{Eigen::Vector2d(20, 3), 1.0, 0.1, 0.0},
                        Scatterer{Eigen::Vector2d(-8, 12), 0.3, 1.0, 0.9}},
                       {Wall{Eigen::Vector2d(-30, -15), Eigen::Vector2d(40, -15), 1.5, true},
                        Wall{Eigen::Vector2d(35, -20), Eigen::Vector2d(35, 25), 0.8, false}});
  w.min_corner = Eigen::Vector2d(-40, -30);
  w.max_corner = Eigen::Vector2d(40, 30);
  const MotionFunction motion =
      constant_velocity(Eigen::Vector2d(1, 2), 0.2, Eigen::Vector2d(3.0, 0.1));
  RadarModelOptions o;  // defaults: speckle, streaks, jitter, glints, textures all on
  o.azimuth_time_jitter_us = 40;
  RadarSimulator a(w, ras6, o, 42), b(w, ras6, o, 42), c(w, ras6, o, 43);
  const ScanImagef sa = a.simulate_scan(123456789, motion, 5);
  const ScanImagef sb = b.simulate_scan(123456789, motion, 5);
  const ScanImagef sa_again = a.simulate_scan(123456789, motion, 5);
  EXPECT_TRUE(sa.intensity == sb.intensity);
  EXPECT_TRUE(sa.intensity == sa_again.intensity);
  EXPECT_EQ(sa.time_us, sb.time_us);
  EXPECT_EQ(encode_polar_png(sa), encode_polar_png(sb));  // the same PNG bytes
  const ScanImagef sc = c.simulate_scan(123456789, motion, 5);
  const ScanImagef sd = a.simulate_scan(123456789, motion, 6);
  const auto differing = [&](const ScanImagef& x, const ScanImagef& y) {
    return (x.intensity.array() != y.intensity.array()).count();
  };
  EXPECT_GT(differing(sa, sc), sa.intensity.size() / 2);  // speckle is per seed ...
  EXPECT_GT(differing(sa, sd), sa.intensity.size() / 2);  // ... and per scan index
  EXPECT_NE(sa.time_us, sc.time_us);                      // the time jitter too
  // Every value is a quantised, saturated count.
  EXPECT_GE(sa.intensity.minCoeff(), 0.0f);
  EXPECT_LE(sa.intensity.maxCoeff(), 255.0f);
  EXPECT_TRUE((sa.intensity.array() == sa.intensity.array().round()).all());
}

// 8-bit output saturates at 255 and 16-bit at 65535; both are the same log law (16-bit counts are
// 256 times finer).
TEST(RadarModel, QuantisationAndSaturation) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  const int row = 50;
  const double a = 2 * M_PI * (7 + 14 * row) / 5600.0;
  const Eigen::Vector2d dir(std::cos(a), std::sin(a));
  // One return far beyond full scale (rcs 60 dB above a unit target at 6 m: about 150 dB against
  // the 127.5 dB of 255 counts) and one well inside it (rcs 10 at 40 m: about 89 dB).
  const World w =
      world_with({Scatterer{6.0 * dir, 1e6, 0.0, 0.0}, Scatterer{40.0 * dir, 10.0, 0.0, 0.0}});
  for (const bool speckle : {false, true}) {
    RadarModelOptions o;
    o.speckle = speckle;
    o.glint_density = 0;
    o.output_bits = 8;
    RadarSimulator sim8(w, ras6, o, 9);
    o.output_bits = 16;
    RadarSimulator sim16(w, ras6, o, 9);
    const ScanImagef s8 = sim8.simulate_scan(0, stationary(), 0);
    const ScanImagef s16 = sim16.simulate_scan(0, stationary(), 0);
    const int m6 = static_cast<int>(std::lround(ras6.bin_of_range(6.0)));
    const int m40 = static_cast<int>(std::lround(ras6.bin_of_range(40.0)));
    EXPECT_EQ(row_max(s8, row, m6 - 3, m6 + 3), 255.0f);
    EXPECT_EQ(row_max(s16, row, m6 - 3, m6 + 3), 65535.0f);
    EXPECT_EQ(s8.intensity.maxCoeff(), 255.0f);
    EXPECT_EQ(s16.intensity.maxCoeff(), 65535.0f);
    EXPECT_GE(s8.intensity.minCoeff(), 0.0f);
    EXPECT_GE(s16.intensity.minCoeff(), 0.0f);
    EXPECT_TRUE((s8.intensity.array() == s8.intensity.array().round()).all());
    EXPECT_TRUE((s16.intensity.array() == s16.intensity.array().round()).all());
    if (!speckle) {
      // Same law: the unsaturated return reads the same in both, to the 8-bit step.
      const float v8 = row_max(s8, row, m40 - 3, m40 + 3),
                  v16 = row_max(s16, row, m40 - 3, m40 + 3);
      EXPECT_LT(v8, 255.0f);
      EXPECT_NEAR(v16 / 256.0f, v8, 0.51f);
      // Saturation clips a plateau several bins wide around the overloaded return.
      int clipped = 0;
      for (int m = m6 - 30; m <= m6 + 30; ++m) clipped += s8.intensity(row, m) == 255.0f ? 1 : 0;
      EXPECT_GT(clipped, 5);
    }
  }
}

// Noise alone: complex Gaussian noise through the range point-spread, so the power of every pixel
// is exponential (speckle) with the noise floor N(r) as its mean, and neighbouring bins are
// correlated as |h|^2 (power correlation exp(-lag^2 / (4 sigma_p^2)) for a Gaussian PSF).
TEST(RadarModel, SpeckleStatisticsOfTheNoiseFloor) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  RadarModelOptions o;
  o.noise_floor_texture_db = 0;
  o.glint_density = 0;
  o.ground_strike = false;
  o.gain_jitter_db = 0;
  o.down_chirp_gain_db = 0;
  o.streak_probability = 0;
  o.phase_noise_db = -1000;
  o.output_bits = 16;  // fine steps: no quantisation bias in the statistics
  RadarSimulator sim(world_with({}), ras6, o, 77);
  const ScanImagef scan = sim.simulate_scan(0, stationary(), 3);
  const int m0 = static_cast<int>(ras6.bin_of_range(150.0)), m1 = ras6.bins - 1;
  // Expected mean power over the band: N(r) = N_0 / (1 + (r / r_knee)^k_n) + N_th.
  double expected = 0, measured = 0;
  std::vector<float> counts;
  for (int m = m0; m < m1; ++m)
    expected +=
        std::pow(10.0, o.noise_floor_db / 10) /
            (1 + std::pow(ras6.range_of_bin(m) / o.noise_floor_knee_m, o.noise_floor_exponent)) +
        std::pow(10.0, o.thermal_noise_db / 10);
  expected /= (m1 - m0);
  double c6 = 0, c0 = 0, mean_p = 0;
  long pixels = 0;
  for (int n = 0; n < scan.azimuths(); ++n)
    for (int m = m0; m < m1; ++m) {
      const double p = std::pow(10.0, scan.intensity(n, m) / 5120.0);  // 512 counts per dB
      measured += p;
      mean_p += p;
      ++pixels;
      counts.push_back(scan.intensity(n, m));
    }
  measured /= pixels;
  mean_p /= pixels;
  EXPECT_NEAR(measured / expected, 1.0, 0.03);
  // The median of an exponential power is ln 2 times its mean (-1.59 dB).
  std::nth_element(counts.begin(), counts.begin() + counts.size() / 2, counts.end());
  EXPECT_NEAR(counts[counts.size() / 2] / 512.0, 10 * std::log10(std::log(2.0) * expected), 0.15);
  for (int n = 0; n < scan.azimuths(); ++n)
    for (int m = m0; m + 6 < m1; ++m) {
      const double a = std::pow(10.0, scan.intensity(n, m) / 5120.0) - mean_p;
      const double b = std::pow(10.0, scan.intensity(n, m + 6) / 5120.0) - mean_p;
      c0 += a * a;
      c6 += a * b;
    }
  const double sigma_p = o.range_psf_sigma_bins;
  EXPECT_NEAR(c6 / c0, std::exp(-36.0 / (4 * sigma_p * sigma_p)), 0.03);
}

// Radial streaks: an azimuth with a strong far return gets a raised flat floor over its whole
// length (phase noise of the raw signal); one without does not.
TEST(RadarModel, StrongFarReturnsMakeRadialStreaks) {
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  RadarModelOptions o = quiet_options();
  o.thermal_noise_db = 9;
  o.phase_noise_db = -81;
  const int row = 120;
  const double a = 2 * M_PI * (7 + 14 * row) / 5600.0;
  const double range = 60.0;
  RadarSimulator sim(
      world_with({Scatterer{range * Eigen::Vector2d(std::cos(a), std::sin(a)), 30.0, 0.0, 0.0}}),
      ras6, o, 1);
  const ScanImagef scan = sim.simulate_scan(0, stationary(), 0);
  // The row's return P (on the axis) weighted by (r / r_ref)^2, times the coupling.
  const double p = std::pow(10.0, o.target_power_db / 10) * 30.0 *
                   std::pow(o.reference_range / range, o.range_loss_exponent) *
                   std::pow(10.0, -o.atmospheric_loss_db_per_km * range / 10000.0);
  const double streak =
      std::pow(10.0, o.phase_noise_db / 10) * p * std::pow(range / o.reference_range, 2.0);
  const double thermal = std::pow(10.0, o.thermal_noise_db / 10);
  const int far = static_cast<int>(ras6.bin_of_range(250.0));
  EXPECT_NEAR(scan.intensity(row, far) / 512.0, 10 * std::log10(thermal + streak), 0.05);
  EXPECT_NEAR(scan.intensity(row + 20, far) / 512.0, o.thermal_noise_db, 0.05);
  EXPECT_GT(scan.intensity(row, far) / 512.0, o.thermal_noise_db + 10.0);
}

// ---------------------------------------------------------------------------------------------
// Radiometric calibration: one shared function computes the statistics of the real frame and of
// simulated near-stationary RAS6 scans of the structured world; each must be within 20 %.

void print_statistics(const char* name, const RadiometryStatistics& s) {
  std::printf("%-10s", name);
  for (const auto& b : s.bands) std::printf(" | %5.1f %5.1f %5.1f", b.mean, b.median, b.stddev);
  std::printf(" | frac %.4f runs %.2f w %.0f/%.0f | cv %.3f %.3f\n", s.fraction_above,
              s.runs_per_row, s.run_width_median, s.run_width_p90, s.streak_cv, s.streak_cv_far);
}

TEST(RadarCalibration, SimulatedRas6MatchesTheRealFrameWithin20Percent) {
  const std::string path = test::real_ras6_frame();
  const ScanImagef real = read_polar_png(path);
  const RadiometryStatistics rs = radiometry_statistics(real);
  // The README's table, as a check on the shared function itself.
  EXPECT_NEAR(rs.bands[0].mean, 56.4, 0.05);
  EXPECT_NEAR(rs.bands[1].stddev, 19.5, 0.05);
  EXPECT_NEAR(rs.bands[3].median, 21.0, 1e-9);
  EXPECT_NEAR(rs.fraction_above, 0.043, 0.0005);
  EXPECT_NEAR(rs.runs_per_row, 3.8, 0.05);
  EXPECT_EQ(rs.run_width_median, 14);
  EXPECT_EQ(rs.run_width_p90, 33);

  // Three viewpoints along the structured world's route (the real frame is one street scene; one
  // viewpoint of the simulated town would calibrate to that street alone), near-stationary.
  const World world = make_world(WorldKind::kStructured, 1);
  ASSERT_GE(world.route.size(), 4u);
  const SensorParameters ras6 = sensor_parameters<RAS6>();
  RadarSimulator sim(world, ras6, RadarModelOptions{}, 1);
  std::vector<RadiometryStatistics> sims;
  const double fractions[3] = {0.3, 0.5, 0.7};
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector2d a = world.route[i], b = world.route[i + 1];
    const MotionFunction motion =
        constant_velocity(a + fractions[i] * (b - a), std::atan2((b - a).y(), (b - a).x()),
                          Eigen::Vector2d(0.3, 0.0), 1733239501859565);
    const ScanImagef scan =
        sim.simulate_scan(1733239501859565, motion, static_cast<std::uint32_t>(i));
    ASSERT_NO_THROW(scan.validate("simulated scan"));
    sims.push_back(radiometry_statistics(scan));
    print_statistics(("sim " + std::to_string(i)).c_str(), sims.back());
  }
  print_statistics("real", rs);

  struct Statistic {
    std::string name;
    double real;
    double simulated;
  };
  std::vector<Statistic> table;
  auto add = [&](const std::string& name, double real_value, auto get) {
    double mean = 0;
    for (const auto& s : sims) mean += get(s) / static_cast<double>(sims.size());
    table.push_back({name, real_value, mean});
  };
  const char* band_names[4] = {"4-20 m", "20-70 m", "70-150 m", "150-300 m"};
  for (int k = 0; k < 4; ++k) {
    add(std::string("mean ") + band_names[k], rs.bands[k].mean,
        [k](const RadiometryStatistics& s) { return s.bands[k].mean; });
    add(std::string("median ") + band_names[k], rs.bands[k].median,
        [k](const RadiometryStatistics& s) { return s.bands[k].median; });
    add(std::string("std ") + band_names[k], rs.bands[k].stddev,
        [k](const RadiometryStatistics& s) { return s.bands[k].stddev; });
  }
  for (int k = 1; k < 4; ++k)
    add(std::string("fall-off mean ") + band_names[k] + " / 4-20 m", rs.mean_falloff[k],
        [k](const RadiometryStatistics& s) { return s.mean_falloff[k]; });
  add("fraction above mean+2std (4-70 m)", rs.fraction_above,
      [](const RadiometryStatistics& s) { return s.fraction_above; });
  add("runs above threshold per row", rs.runs_per_row,
      [](const RadiometryStatistics& s) { return s.runs_per_row; });
  add("median run width [bins]", rs.run_width_median,
      [](const RadiometryStatistics& s) { return s.run_width_median; });
  add("p90 run width [bins]", rs.run_width_p90,
      [](const RadiometryStatistics& s) { return s.run_width_p90; });
  add("streak CV of azimuth means (4 m-)", rs.streak_cv,
      [](const RadiometryStatistics& s) { return s.streak_cv; });
  add("streak CV of azimuth means (70 m-)", rs.streak_cv_far,
      [](const RadiometryStatistics& s) { return s.streak_cv_far; });

  std::printf("%-40s %10s %10s %8s\n", "statistic", "real", "simulated", "diff");
  for (const auto& st : table) {
    const double diff = st.simulated / st.real - 1.0;
    std::printf("%-40s %10.4g %10.4g %+7.1f%%\n", st.name.c_str(), st.real, st.simulated,
                100 * diff);
    EXPECT_LT(std::abs(diff), 0.20)
        << st.name << ": real " << st.real << ", simulated " << st.simulated;
  }
}

}  // namespace
}  // namespace drtr::sim
