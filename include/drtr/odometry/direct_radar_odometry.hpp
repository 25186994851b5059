// drtr/odometry/direct_radar_odometry.hpp: DRO, the Doppler-aware direct radar odometry of
// ALGORITHMS.md section 2, as one pipeline that composes the odometry components:
//
//   per scan k (first azimuth time t_k, report time t'_k = the scan's PNG-name time):
//   1. preprocess_scan                                        (P1)-(P4)   preprocessing.hpp
//   2. predict the start pose from the previous motion state:
//        T_map_k = T_map_{k-1} * T(x_{k-1}; t_{k-1} -> t_k)   (G4)/(G6)  gyro_preintegration.hpp
//      (without gyro the constant twist (G6), or with constant_twist = false the reference's
//      chord (G5); the scan's own undistortion likewise, undistortion.hpp (U6)/(U7) or (U4)/(U5))
//      A constant-velocity fit over a scan whose velocity changes at a rate a is the velocity
//      at about 3/8 of the scan (the displacement's lever arm is tau), so with
//      acceleration_compensation the interval [t_{k-1}, t_k] is integrated with
//        (A1) v = v_{k-1} + a ((t_k - t_{k-1}) / 2 - 3 T / 8),  a = (v_{k-1} - v_{k-3}) / (t_{k-1} - t_{k-3}),
//      |a| <= max_acceleration (a = 0 until three scans follow a failed frame or a gap); with
//      prediction_smoothing and no gyro, the yaw rate is the mean of the last two scans' carried
//      to the middle of the interval by their yaw acceleration,
//        (A2) w = (w_{k-1} + w_{k-2}) / 2 + alpha ((t_k - t_{k-2}) / 2 - 3 T / 8),
//             alpha = S((w_{k-1} - w_{k-3}) / (t_{k-1} - t_{k-3})),  S(x) = sign(x) max(|x| - n, 0)
//      (n = yaw_acceleration_noise: a smaller two-scan difference is the scans' noise; alpha = 0
//      until three scans follow a failed frame or a gap);
//      (R1) (free) the start moved by pair_prediction_weight of the way (rotation without gyro:
//      pair_prediction_rotation_weight) towards the pose the pair alignment of this scan with
//      the previous one gives (scan_pair_alignment.hpp, kRelativePose);
//      (R0) (free) motion recovery when there is no trustworthy previous motion: the first scan
//      pair when the first velocity was only assumed (no Doppler, or no gyro for its yaw rate),
//      the scan after a failed frame, and the scan after a time gap or after scans without
//      returns. The global search (motion_search.hpp) finds the pose between the last scan with
//      returns and this one, over every motion up to search_max_speed and search_max_yaw_rate
//      (or around the constant-velocity guess across a gap), then the pair alignment refines it:
//      with the motion of both unknown, one velocity, acceleration and yaw rate (or the gyro's
//      rotation) over both scans, which also re-inserts a first scan into the map with its
//      motion; across a gap, the relative pose with both motions given. The solve starts from
//      the recovered state; when it ends more than recovery_tolerance from it, the recovered
//      motion is kept (kRecoveryDisagreement), and after a recovery of unknown motion the pair's
//      velocity is kept anyway (the map then holds one scan, the pair modelled two);
//   3. maximise J(x_k) = J_C + lambda J_D against the smoothed scan at T_map_k
//                                                             (O1)        odometry_problem.hpp
//      from x_{k-1} (0 when its speed < min_init_speed); on the first scan only J_D can be used,
//      from the single-frame Doppler estimate;                           doppler_term.hpp
//      (I1)-(I4) (free) information balance, when J_D is there: along a velocity direction where
//      the direct term has little curvature (a corridor's walls: along them), its valley is flat
//      and biased (the smoothed scan holds the walls as seen from where the radar was), so the
//      solution gives that direction to the Doppler term:
//        (I1) A_C = -d2J_C/dv2 at x (the yaw-rate coupling eliminated when it is a state),
//             A_D = -lambda d2J_D/dv2 at v_D, the local maximum of lambda J_D from x;
//        (I2) A_C e_i = mu_i A_D e_i, e_i^T A_D e_i = 1: mu_i the direct term's information along
//             e_i relative to the Doppler term's (about 0.3 along a corridor, 1-3 elsewhere);
//        (I3) in c = E^T A_D v the two terms' quadratic models meet at
//             c_i = (mu_i c_C,i + c_D,i) / (mu_i + 1), which is x; weighting the direct term by
//             g_i = mu_i mu_i^p / (mu_i^p + mu_0^p) instead of mu_i gives
//             c_i = c_D,i + g_i (mu_i + 1) / (mu_i (g_i + 1)) (c_J,i - c_D,i);
//             (a yaw-rate state then moves with v along J_C's model: J_D does not depend on it);
//        (I4) g_i is the inverse mean squared error of an estimate of information mu_i whose bias
//             grows as the valley flattens, b^2 = mu_0^p / mu_i^(p+1): mu_0 =
//             information_balance_ratio, p = information_balance_power (measured on the project's
//             worlds: README, "Degenerate scenes");
//   4. degraded mode: when |v_k - v_{k-1}| > max_acceleration * scan period, re-solve with the
//      robust weights (C4) from x_{k-1}; if the change is still too large the frame FAILS: it
//      keeps the constant-velocity prediction x_{k-1} and is flagged, never silently accepted;
//   5. insert the scan, undistorted at x_k, into the smoothed scan at T_map_k  (S1) smoothed_scan.hpp
//   6. gyro bias: stationary scans update it (B1)-(B4), gyro_bias.hpp, and while moving (free)
//      every few seconds the scan is registered to an older one (the keyframe: the global search
//      around the odometry's relative pose, then the pair alignment) and the heading the gyro
//      integrated in between is compared with the radar's, (B5)-(B7). "Speed < 0.05 m/s over
//      several consecutive scans" is judged on the mean velocity of the last bias_min_run scans:
//      a single scan's velocity of a radar standing still scatters by a few cm/s (more without
//      Doppler), which would break the runs of (B2) too often. A stationary scan (that mean and
//      its own speed below stationary_speed, turning slower than zero_velocity_max_yaw_rate)
//      does not move the pose (zero-velocity update, free);
//   7. report T_first_k = T_map_first^-1 T_map_k T(x_k; t_k -> t'_k), T_prev_curr, x_k; without
//      gyro the yaw rate of T(x_k; t_k -> t'_k) is the mean of the last two scans' carried to the
//      middle of [t_k, t'_k] as in (A2),
//        (A3) w = (w_k + w_{k-1}) / 2 + alpha ((t'_k - t_k) / 2 - 3 T / 8 + (t_k - t_{k-1}) / 2),
//             alpha = S((w_k - w_{k-2}) / (t_k - t_{k-2})):
//      a mid-scan report time otherwise carries one scan's yaw-rate noise.
//
// The map is kept in the frame of the first scan start ("map"), which is the reference's moving
// the old map by the predicted motion without re-interpolating it (smoothed_scan.hpp). Inserting
// scan k right after its solve, at T_map_k, is the same as the reference's inserting it when
// scan k+1 arrives, re-expressed in that scan's start frame.
//
// Bad input never throws out of process() for a property of the data; it is flagged on the frame:
//   - scan times that jump by more than max_time_gap_factor scan periods: kTimeGap (constant
//     velocity over the gap; the solve then corrects the new scan's own motion);
//   - gyro samples missing or NaN over the scan: GyroCoverage not usable -> the frame is solved
//     with the yaw-rate model instead (kGyroUnusable); patched spans give kGyroPatched;
//   - a scan with no return above threshold (or too few inside the map): kNoReturns, the frame
//     fails and keeps the prediction, the map is not updated;
//   - the radar moving clearly (|v_x| > reversal_speed) against its last clear direction:
//     kReversal, reported, solved normally;
//   - a first scan whose velocity could not be measured (no Doppler): kVelocityAssumed; Doppler
//     wanted but the chirps do not alternate (lost azimuths): kDopplerOff; motion recovered
//     (R0): kMotionRecovered, and kRecoveryDisagreement when the solve left it.
// Structural errors (a scan of another sensor, non-increasing azimuth times, bad options) throw
// Error with a clear message.
#pragma once

#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <optional>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/gyro_sample.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/odometry/correlation_objective.hpp"
#include "drtr/odometry/doppler_term.hpp"
#include "drtr/odometry/gyro_bias.hpp"
#include "drtr/odometry/gyro_preintegration.hpp"
#include "drtr/odometry/motion_search.hpp"
#include "drtr/odometry/odometry_problem.hpp"
#include "drtr/odometry/odometry_solver.hpp"
#include "drtr/odometry/preprocessing.hpp"
#include "drtr/odometry/scan_pair_alignment.hpp"
#include "drtr/odometry/smoothed_scan.hpp"
#include "drtr/odometry/undistortion.hpp"

namespace drtr {

/// Which maximiser step 3 uses.
enum class OdometrySolverKind {
  /// The reference where it is as fast, Newton where it is not (bench_odometry BM_DroFrame_*,
  /// same drift): with a gyro (2 states) both solve a RAS6 frame in about 9 ms, so the reference
  /// gradient ascent is kept; without (3 states) its normalised steps crawl along the yaw rate
  /// (about 60 evaluations, 46 ms) and Newton takes 12 ms.
  kAuto,
  kNewton,          ///< damped Newton on the smooth model, (N1)-(N3)
  kGradientAscent,  ///< the reference normalised gradient ascent, (R1)-(R3)
};

/// Every option of the pipeline, flat. Defaults are the published values of ALGORITHMS.md
/// section 2 unless marked "free"; negative "sensor default" values resolve per sensor.
struct DirectRadarOdometryOptions {
  // --- preprocessing (P1)-(P4)
  double min_range_m = -1.0;      ///< [m] nearest range used; < 0: sensor (4 m RAS6, 2.5 m RAS3)
  double max_range_m = -1.0;      ///< [m] farthest range used; < 0: sensor (70 m RAS6, 68 m RAS3)
  double threshold_std = 2.0;     ///< [row std] (P2)
  int blur_taps = 9;              ///< [bins] (P3), odd
  double blur_sigma_bins = 3.0;   ///< [bins] (P3)
  // --- smoothed scan (S1)
  double map_resolution_m = -1.0; ///< [m/px] < 0: 0.1, 0.05 on RAS3
  double map_radius_m = -1.0;     ///< [m] < 0: 150, 80 on RAS3
  double beta_ema = 0.25;         ///< EMA weight of the new scan (DRT&R; the odometry code used 0.1)
  double map_recentre_distance_m = 20.0;  ///< [m] free: how far the window lags the radar
  /// free: (S1') a map pixel never covered before takes the scan's value instead of beta_ema of
  /// it (smoothed_scan.hpp); false: the reference's EMA everywhere.
  bool map_fill_unseen = true;
  /// free: the direct term leaves out the scan pixels whose predicted map position no earlier
  /// scan covered ((S9) of smoothed_scan.hpp): they would pull the scan back onto the map.
  bool mask_uncovered = true;
  // --- Doppler (U1), (O1)
  /// Use the Doppler term J_D (and the first scan's single-frame velocity) when chirps alternate.
  /// The range-Doppler correction of (U1) stays on either way: it is physics, not an estimator
  /// (a scan whose rows alternate by +-beta v undistorted without it is smeared by metres at
  /// speed); doppler_beta = 0 turns it off.
  bool use_doppler = true;
  std::optional<double> doppler_beta;  ///< [s] unset: DopplerConstants::beta(sensor kappa)
  double up_chirp_sign = 1.0;     ///< s_n on up-chirp rows: +1 devkit (default), -1 DRO code
  double constant_chirp_sign = 1.0;  ///< s_n of sensors without alternating chirps
  double doppler_weight = 1.0;    ///< lambda of (O1)
  /// [m] free: (D8) of doppler_term.hpp, the Doppler term's window widened by this on both sides
  /// for its interpolation, its sum over whole returns inside [min_range_m, max_range_m]; 0: the
  /// reference's (every return cut at the window's edges, which pulls the term towards standing
  /// still). Default 2.5 (shifts up to 20 m/s on a RAS6).
  double doppler_window_margin_m = kDopplerWindowMarginM;
  /// [-] free: mu_0 of the information balance (I1)-(I4): along a velocity direction where the
  /// direct term's curvature is below mu_0 times the Doppler term's, the direct term's flat and
  /// biased valley gives way to the Doppler term. 0: the fixed lambda of (O1) (the reference).
  /// Default 1.
  double information_balance_ratio = 1.0;
  /// [-] free: p of (I3) (the bias of a flat valley taken to grow as mu^-(p+1)/2). Default 3.
  double information_balance_power = 3.0;
  double doppler_hessian_step_mps = 0.05;  ///< [m/s] (O4)
  DopplerTermOptions doppler_term;         ///< GP length scales and noise of J_D
  DopplerVelocityOptions doppler_velocity; ///< first-scan single-frame estimate
  // --- gyro (G1)-(G4), bias (B1)-(B4)
  bool use_gyro = true;           ///< use gyro samples when process() is given them
  std::int64_t max_gyro_gap_us = 25000;  ///< [us] longer spans without a sample: gyro unusable
  double stationary_speed_mps = 0.05;    ///< [m/s] (B1)
  int bias_min_run = 3;           ///< [scans] (B2)
  int bias_guard_scans = 1;       ///< [scans] (B2)
  double bias_init_duration_s = 2.0;  ///< [s] (B3)
  double bias_ema_alpha = 0.01;   ///< (B4)
  double initial_gyro_bias = 0.0; ///< [rad/s] before the first stationary estimate
  double gyro_bias_sigma = 0.01;  ///< [rad/s] its standard deviation (B7)
  double gyro_bias_walk = 5e-6;   ///< [rad/s/sqrt(s)] random walk of the bias (B6)
  double gyro_bias_drift_sigma = 5e-5;  ///< [rad/s^2] its drift before any measurement (B7)
  double gyro_bias_drift_walk = 1e-6;   ///< [rad/s^2/sqrt(s)] random walk of the drift (B6)
  /// Free (not in the reference): estimate the bias while moving too, (B5): every few seconds the
  /// scan is registered to an older one (the keyframe) and the heading the gyro integrated in
  /// between is compared with the radar's, until a standstill measures it (B3). false:
  /// stationary scans only (the reference).
  bool gyro_bias_while_moving = true;
  /// [s] keyframe checks at most this often: a registration's heading error (0.1 deg) over a
  /// shorter interval would say little of the bias
  double bias_check_min_interval_s = 3.0;
  double bias_check_max_interval_s = 30.0;  ///< [s] and at least this often
  double bias_check_max_distance_m = 25.0;  ///< [m] or when the radar moved this far
  /// [rad] expected heading error of the keyframe check when it is made: with the bias known
  /// to sigma_b, the check waits about this / sigma_b (a wider search otherwise)
  double bias_check_heading_target_rad = 0.03;
  /// [rad] precision of one registration (measured: 0.1-0.15 deg between scans 20-30 m apart,
  /// off-road)
  double bias_check_heading_sigma_rad = 2.5e-3;
  /// Free: zero-velocity update. A scan that is stationary by the test of step 6, and turns
  /// slower than zero_velocity_max_yaw_rate, does not move the pose: the gyro bias is not known
  /// during the stationary start, and integrating it would turn the whole trajectory.
  bool zero_velocity_update = true;
  double zero_velocity_max_yaw_rate = 0.02;  ///< [rad/s] faster turning: never stationary
  // --- solver
  OdometrySolverKind solver = OdometrySolverKind::kAuto;
  GradientAscentOptions gradient_ascent;  ///< (R1)-(R3): q 0.1, 1e-5, 1e-5, 1e-6, 250
  NewtonOptions newton;                   ///< (N1)-(N3)
  double min_init_speed_mps = 0.75;  ///< [m/s] below: start the solve from 0
  /// Free (not in the reference): carry the previous scan start to the next one with the mean
  /// velocity of that interval under constant acceleration, (A1), instead of the scan's own
  /// constant-velocity fit, which lags it by a T/8 (T the scan duration): 8 mm per scan at
  /// 1 m/s^2, 0.5 % of the distance over an acceleration. false: the reference behaviour.
  bool acceleration_compensation = true;
  /// Free (not in the reference): without gyro, turn the scan start with the mean yaw rate of
  /// the last two scans, (A2). A yaw-rate error of one scan misplaces the next scan's start,
  /// whose solve over-corrects it: the yaw rate and the lateral velocity then alternate in sign
  /// from scan to scan, growing at speed; the two-scan mean does not feed that mode. (Averaging
  /// the velocity too would add a lag that destabilises slower modes; it is not done.) false:
  /// the previous scan's yaw rate (reference).
  bool prediction_smoothing = true;
  /// [rad/s^2] (A2)/(A3): the two-scan mean lags a changing yaw rate by a scan, 2 deg per scan
  /// in a slalom at 1 rad/s^2, so it is carried forward by the yaw acceleration of the last
  /// three scans, less this much (soft threshold): at constant rates that difference is noise,
  /// 0.03-0.05 rad/s^2 RMS on the simulated RAS6 drives, and would cost up to 0.05 deg per
  /// scan. 0: always carried; a large value: the plain mean.
  double yaw_acceleration_noise = 0.05;
  /// Free (not in the reference): without gyro, the velocity is a body velocity constant in the
  /// rotating radar frame, so the radar moves on an arc over the scan, (U6)/(U7) and (G6), as it
  /// does with gyro. false: the reference's chord, v constant in the scan-start frame (U4)/(U5),
  /// (G5), which leaves a turning radar's arc by v w T^2 / 8 at mid-scan (7 cm at 22 m/s and
  /// 0.4 rad/s on a RAS6).
  bool constant_twist = true;
  double max_acceleration_mps2 = 10.0;  ///< [m/s^2] speed change that triggers the degraded mode
  double degraded_power = 6.0;     ///< exponent of (C4)
  int min_pixels = 200;            ///< fewer non-zero pixels (inside the map): kNoReturns
  double reversal_speed_mps = 0.3; ///< [m/s] |v_x| that counts as moving in a direction (kReversal)
  // --- time
  double max_time_gap_factor = 1.5;  ///< scan starts further apart than this many periods: kTimeGap
  // --- motion recovery (R0): start anywhere (free, not in the reference)
  /// Recover the motion by a global search and a pair alignment when there is no trustworthy
  /// previous motion: the first scan pair when the first scan's velocity is only assumed, after a
  /// failed frame, and across a time gap. false: the reference (start from zero velocity).
  bool motion_recovery = true;
  MotionSearchOptions motion_search;          ///< (M1)-(M4)
  ScanPairAlignmentOptions pair_alignment;    ///< (PA1)-(PA4)
  double search_max_speed_mps = 25.0;         ///< [m/s] forward and backward speeds searched
  double search_max_lateral_mps = 5.0;        ///< [m/s] sideways speeds searched (slip)
  double search_max_yaw_rate = 1.0;           ///< [rad/s] yaw rates searched without gyro
  double search_max_gyro_bias = 0.02;         ///< [rad/s] bias uncertainty searched with gyro
  /// Across a gap: the motion may have changed by this much from the constant-velocity guess.
  double search_max_acceleration_mps2 = 3.0;  ///< [m/s^2]
  double search_max_yaw_acceleration = 0.5;   ///< [rad/s^2] (without gyro)
  /// The direct solve of a recovered frame disagrees with the recovered motion when the
  /// velocities differ by more than this (and 10 % of the speed): the recovered one is kept.
  double recovery_tolerance_mps = 1.0;        ///< [m/s]
  /// Scans after a recovery of unknown motion whose motion comes from the pair alignment too
  /// (warm-started), while the map holds few scans.
  int recovery_settling_frames = 3;
  /// The pair alignment of those scans: from the previous scan's motion, close, so without the
  /// pooled first stage and with half the steps (RAS3 at 3 m/s: 4.6 cm worst against 4.3 cm
  /// with pair_alignment, at 60 % of the time; fewer pixels lose accuracy: 6.1 cm with 3000).
  ScanPairAlignmentOptions recovery_settling_alignment = [] {
    ScanPairAlignmentOptions o;
    o.pool_bins = 1;
    o.max_iterations = 4;
    return o;
  }();
  /// Free (not in the reference): the prediction of each scan's start refined by the pair
  /// alignment with the previous scan, (R1): the start is moved by these fractions of the way
  /// from the constant-velocity prediction to the aligned pose (translation; rotation without
  /// gyro: with one the gyro's rotation stays). The reference's start follows the previous
  /// velocity, whose error the next solve absorbs and overshoots, so the per-scan motion
  /// alternates around the truth; the pair measures the start directly. Not all the way: the
  /// map keeps what the chain of pairs alone would drift by. false: the reference.
  bool pair_prediction = true;
  /// (R1) translation, in [0, 1]; < 0: the sensor's, 0.3 with the Doppler term (alternating
  /// chirps), 0.5 without: the direct term alone constrains the along-track velocity less, so
  /// the alternation is stronger (RAS3 at 22 m/s, moving-start drives: 5.0 cm against 3.1 cm
  /// worst per frame; the RAS6 routes drift less with 0.3: 0.173 % against 0.191 %, structured)
  double pair_prediction_weight = -1.0;
  double pair_prediction_rotation_weight = 0.7;  ///< (R1) rotation without gyro, in [0, 1]
  ScanPairAlignmentOptions pair_prediction_alignment = [] {
    ScanPairAlignmentOptions o;  // from a close start: the sharp stage, fewer pixels and steps
    o.pool_bins = 1;
    o.max_pixels = 3000;
    o.max_iterations = 4;
    return o;
  }();
};

/// How a frame's motion was obtained.
enum class FrameStatus {
  kOk,          ///< solved against the smoothed scan (with the Doppler term where available)
  kFirstFrame,  ///< first scan: Doppler term alone (alternating chirps) or zero velocity
  kDegraded,    ///< solved again with the robust weights (C4); accepted
  kFailed,      ///< no trustworthy solve: constant-velocity prediction kept; see flags/message
};

inline const char* to_string(FrameStatus status) {
  switch (status) {
    case FrameStatus::kOk: return "ok";
    case FrameStatus::kFirstFrame: return "first frame";
    case FrameStatus::kDegraded: return "degraded";
    case FrameStatus::kFailed: return "failed";
  }
  return "unknown";
}

/// Conditions reported on a frame (bit flags).
enum FrameFlag : unsigned {
  kTimeGap = 1u << 0,        ///< the scan started more than max_time_gap_factor periods late
  kGyroUnusable = 1u << 1,   ///< gyro missing/gapped: solved with the yaw-rate model
  kGyroPatched = 1u << 2,    ///< some gyro samples were NaN/skipped or extrapolated
  kNoReturns = 1u << 3,      ///< too few returns above threshold
  kReversal = 1u << 4,       ///< the forward velocity changed sign
  kSolverFailure = 1u << 5,  ///< the solver reported a numerical failure
  kAcceleration = 1u << 6,   ///< the speed change exceeded max_acceleration * period
  kLostAzimuths = 1u << 7,   ///< the scan has fewer azimuths than the sensor (lost packets)
  kVelocityAssumed = 1u << 8,  ///< first scan without a measured velocity: zero assumed
  kDopplerOff = 1u << 9,     ///< the Doppler term was wanted but the chirps do not alternate
  kMotionRecovered = 1u << 10,  ///< the motion came from the global search and pair alignment
  kRecoveryDisagreement = 1u << 11,  ///< the direct solve left the recovered motion: kept it
};

/// Wall-clock time of the stages of one frame [ms].
struct FrameTimings {
  double preprocess_ms = 0;
  double solve_ms = 0;
  double map_update_ms = 0;
  double total_ms = 0;
};

struct OdometryFrame {
  int index = 0;                 ///< scan number since construction / reset
  std::int64_t time_us = 0;      ///< [us] report time: the scan's name time
  std::int64_t start_us = 0;     ///< [us] first azimuth time
  SE2<double> T_prev_curr;       ///< radar pose at time_us in the frame at the previous time_us
  SE2<double> T_first_curr;      ///< radar pose at time_us in the frame of the first scan
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();  ///< [m/s] v_k (radar frame)
  double yaw_rate = 0;           ///< [rad/s] w_k estimated, or the mean gyro rate over the scan
  bool used_gyro = false;        ///< the scan was solved with the gyro model
  bool stationary = false;       ///< zero-velocity update: the radar stood still (step 6)
  double gyro_bias = 0;          ///< [rad/s] bias subtracted for this scan
  double gyro_bias_sigma = 0;    ///< [rad/s] its standard deviation (B7)
  /// [m, m, rad] how far (R1) moved the predicted start (0: not applied)
  Eigen::Vector3d prediction_correction = Eigen::Vector3d::Zero();
  bool bias_check = false;       ///< a keyframe check (B5) measured the bias on this scan
  FrameStatus status = FrameStatus::kOk;
  unsigned flags = 0;            ///< FrameFlag bits
  SolverStatus solver_status = SolverStatus::kConverged;
  int iterations = 0;            ///< solver iterations (both solves in the degraded mode)
  /// (I2) min_i mu_i: the direct term's information relative to the Doppler term's along the
  /// velocity direction where it has least (NaN: not balanced, e.g. no Doppler term).
  double direct_information_ratio = std::numeric_limits<double>::quiet_NaN();
  int pixels = 0;                ///< non-zero preprocessed pixels
  double objective = 0;          ///< J at the solution
  std::string message;           ///< why, for flagged frames
  FrameTimings timings;

  bool failed() const { return status == FrameStatus::kFailed; }
  bool has(FrameFlag flag) const { return (flags & flag) != 0; }
};

/// The options with every "sensor default" replaced by the sensor's value, as the pipeline
/// resolves them: a negative range bound by the sensor's min/max range (P1), a map resolution or
/// radius <= 0 by 0.1 m / 150 m (0.05 m / 80 m on the RAS3: its shorter range and finer bins), a
/// negative pair_prediction_weight by 0.3 with the Doppler term, 0.5 without.
inline DirectRadarOdometryOptions resolve_sensor_defaults(DirectRadarOdometryOptions o,
                                                          const SensorParameters& sensor) {
  const bool ras3 = std::string(sensor.name) == RAS3::kName;
  if (o.min_range_m < 0) o.min_range_m = sensor.min_range;
  if (o.max_range_m < 0) o.max_range_m = sensor.max_range;
  if (!(o.map_resolution_m > 0)) o.map_resolution_m = ras3 ? 0.05 : 0.1;
  if (!(o.map_radius_m > 0)) o.map_radius_m = ras3 ? 80.0 : 150.0;
  if (o.pair_prediction_weight < 0)
    o.pair_prediction_weight = o.use_doppler && sensor.alternating_chirp ? 0.3 : 0.5;
  return o;
}

template <typename Scalar = float>
class DirectRadarOdometry {
 public:
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;

  explicit DirectRadarOdometry(const SensorParameters& sensor,
                               const DirectRadarOdometryOptions& options = {})
      : sensor_(sensor),
        options_(options),
        map_(map_options(sensor, options)),
        bias_(bias_options(options)),
        search_(options.motion_search),
        aligner_(options.pair_alignment),
        corrector_(options.pair_prediction_alignment),
        settler_(options.recovery_settling_alignment),
        pair_prediction_weight_(resolve_sensor_defaults(options, sensor).pair_prediction_weight) {
    ensure(options.max_acceleration_mps2 > 0 && options.max_time_gap_factor > 1 &&
               options.min_init_speed_mps >= 0 && options.min_pixels >= 0 &&
               options.doppler_weight >= 0 && options.doppler_hessian_step_mps > 0 &&
               options.degraded_power >= 0 && options.yaw_acceleration_noise >= 0 &&
               options.doppler_window_margin_m >= 0 && options.information_balance_ratio >= 0 &&
               options.information_balance_power > 0 &&
               std::isfinite(options.information_balance_ratio) &&
               std::isfinite(options.information_balance_power),
           ErrorCode::kInvalidArgument,
           "odometry options: max_acceleration > 0, max_time_gap_factor > 1, min_init_speed >= 0, "
           "min_pixels >= 0, doppler_weight >= 0, doppler_hessian_step > 0, degraded_power >= 0, "
           "yaw_acceleration_noise >= 0, doppler_window_margin >= 0, information_balance_ratio >= 0 "
           "and information_balance_power > 0 (finite)");
    options_.gradient_ascent.validate();
    options_.newton.validate();
    ensure(options.search_max_speed_mps > 0 && options.search_max_lateral_mps >= 0 &&
               options.search_max_yaw_rate >= 0 && options.search_max_gyro_bias >= 0 &&
               options.search_max_acceleration_mps2 >= 0 && options.search_max_yaw_acceleration >= 0 &&
               options.recovery_tolerance_mps > 0 && options.pair_prediction_weight <= 1 &&
               options.pair_prediction_rotation_weight >= 0 &&
               options.pair_prediction_rotation_weight <= 1 && options.bias_check_min_interval_s > 0 &&
               options.bias_check_max_interval_s >= options.bias_check_min_interval_s &&
               options.bias_check_max_distance_m > 0 && options.bias_check_heading_target_rad > 0 &&
               options.bias_check_heading_sigma_rad > 0,
           ErrorCode::kInvalidArgument,
           "odometry options: search bounds >= 0 (max speed > 0), recovery tolerance > 0, pair "
           "prediction weights in [0, 1] (translation < 0: the sensor's), bias-check intervals "
           "0 < min <= max, distance, target and sigma > 0");
    preprocess_options_.min_range_m = options.min_range_m;
    preprocess_options_.max_range_m = options.max_range_m;
    preprocess_options_.threshold_std = options.threshold_std;
    preprocess_options_.blur_taps = options.blur_taps;
    preprocess_options_.blur_sigma_bins = options.blur_sigma_bins;
    doppler_options_.beta = options.doppler_beta;
    doppler_options_.up_chirp_sign = options.up_chirp_sign;
    doppler_options_.constant_chirp_sign = options.constant_chirp_sign;
  }

  const DirectRadarOdometryOptions& options() const { return options_; }
  const SensorParameters& sensor() const { return sensor_; }
  /// The local map M (in the map frame: the first scan's start).
  const SmoothedScan<Scalar>& smoothed_scan() const { return map_; }
  /// The first scan's report pose in the map frame: the radar of frame k is at
  /// T_map_first() * frame.T_first_curr in smoothed_scan()'s frame.
  const SE2<double>& T_map_first() const { return T_map_first_report_; }
  const GyroBiasEstimator& gyro_bias() const { return bias_; }
  int frames() const { return frame_index_; }

  /// Forgets every scan (the next one is a first frame); keeps the gyro bias estimate.
  void reset() {
    map_.reset();
    recent_velocity_.clear();
    history_.clear();
    direction_ = 0;
    frame_index_ = 0;
    stored_ = StoredScan{};
    keyframe_ = Keyframe{};
    first_motion_known_ = false;
    settling_frames_ = 0;
  }

  /// Processes the next scan. `gyro`: yaw-rate samples about the radar z axis (down) [rad/s],
  /// increasing in time, covering at least the previous scan start to this scan's last azimuth
  /// (the whole recording is fine); nullptr or use_gyro = false: the yaw-rate model.
  template <typename ImageScalar>
  OdometryFrame process(const ScanImage<ImageScalar>& scan,
                        const std::vector<GyroSample>* gyro = nullptr) {
    using Clock = std::chrono::steady_clock;
    const auto t0 = Clock::now();
    ensure(scan.bins() == sensor_.bins && std::string(scan.sensor.name) == sensor_.name,
           ErrorCode::kInconsistent,
           std::string("odometry: the scan is from ") + scan.sensor.name + " with " +
               std::to_string(scan.bins()) + " bins, the odometry was made for " + sensor_.name +
               " with " + std::to_string(sensor_.bins));
    // Sizes, finite intensities, increasing times, encoder range; then the constants of (U1).
    scan.validate("odometry scan");
    std::vector<AzimuthConstants<Scalar>> azimuths =
        azimuth_constants<Scalar>(scan, doppler_options_);
    OdometryFrame frame;
    frame.index = frame_index_;
    frame.start_us = scan.time_us.front();
    frame.time_us = scan.name_time();
    if (scan.azimuths() < sensor_.azimuths) {
      frame.flags |= kLostAzimuths;
      add_message(frame, std::to_string(sensor_.azimuths - scan.azimuths()) +
                             " azimuths missing from the scan");
    }

    // 1. preprocessing
    preprocess_scan(cast_scan(scan), preprocess_options_, pre_);
    frame.pixels = static_cast<int>(pre_.pixels.size());
    const auto t1 = Clock::now();

    const bool first = frame_index_ == 0;
    const double period_s = sensor_.scan_period();
    // 2. prediction of this scan's start pose
    std::optional<GyroSignal> signal;
    bool gyro_ok = false;
    if (gyro && options_.use_gyro && !gyro->empty()) {
      GyroPreintegrationOptions gopt;
      gopt.max_gap_us = options_.max_gyro_gap_us;
      std::int64_t begin = first ? frame.start_us : std::min(previous_.start_us, frame.start_us);
      if (stored_.valid) begin = std::min(begin, stored_.start_us);
      signal.emplace(*gyro, bias_.bias(), begin, scan.time_us.back(), gopt);
      const GyroCoverage& coverage = signal->coverage();
      gyro_ok = coverage.usable();
      if (!gyro_ok) {
        frame.flags |= kGyroUnusable;
        add_message(frame, coverage.message() + "; yaw rate estimated instead");
      } else if (coverage.status == GyroStatus::kPatched) {
        frame.flags |= kGyroPatched;
        add_message(frame, coverage.message());
      }
    }
    frame.gyro_bias = bias_.bias();
    frame.gyro_bias_sigma = bias_.sigma();
    SE2<double> T_map_start;  // this scan's start in the map frame
    if (!first) {
      const std::int64_t dt_us = frame.start_us - previous_.start_us;
      ensure(dt_us > 0, ErrorCode::kInconsistent,
             "odometry: scan starts at " + std::to_string(frame.start_us) +
                 " us, not after the previous scan's start " + std::to_string(previous_.start_us));
      if (static_cast<double>(dt_us) * 1e-6 > options_.max_time_gap_factor * period_s) {
        frame.flags |= kTimeGap;
        add_message(frame, "scan started " + std::to_string(dt_us / 1000) +
                               " ms after the previous one: constant velocity over the gap");
      }
      const Prediction prediction = predicted_motion(frame.start_us);
      T_map_start = previous_.stationary
                        ? previous_.T_map_start
                        : previous_.T_map_start *
                              motion(prediction.velocity, prediction.yaw_rate,
                                     previous_.used_gyro && gyro_ok ? &*signal : nullptr,
                                     previous_.start_us, frame.start_us);
    }
    // (R0) motion recovery: no trustworthy previous motion to predict from.
    std::optional<Eigen::Vector3d> recovered;
    bool recovered_measured = false;  // the recovered velocity overrules the solve's
    // (R1) the prediction refined by the pair alignment with the previous scan.
    if (!first && options_.pair_prediction && stored_.valid && stored_.motion_known &&
        stored_.start_us == previous_.start_us && !frame.has(kTimeGap) && !previous_.stationary &&
        previous_.velocity.norm() >= options_.min_init_speed_mps &&
        static_cast<int>(pre_.pixels.size()) >= options_.min_pixels)
      refine_prediction(frame, azimuths, gyro_ok ? &*signal : nullptr, T_map_start);
    if (!first && options_.motion_recovery && stored_.valid &&
        static_cast<int>(pre_.pixels.size()) >= options_.min_pixels) {
      const bool unknown = !stored_.motion_known;
      const bool bridged = frame.has(kTimeGap) || stored_.start_us != previous_.start_us;
      // After a recovery of unknown motion the map is young: the next scans' motion comes from
      // the pair too (warm-started, no search), recovery_settling_frames of them.
      const bool settling = !unknown && !bridged && settling_frames_ > 0;
      if (unknown || bridged || settling) {
        recovered = recover_motion(frame, azimuths, scan.time_us, gyro_ok ? &*signal : nullptr,
                                   unknown || settling, T_map_start, /*search=*/!settling);
        // The pair's velocity overrules the solve's when the motion was unknown, except near a
        // standstill: there the direct solve from zero is in the right basin (the reference's
        // case) and a pair's acceleration is ill-determined, so no settling frames either.
        recovered_measured = (unknown || settling) && recovered &&
                             recovered->head<2>().norm() >= options_.min_init_speed_mps;
        if (unknown && recovered)
          settling_frames_ = recovered_measured ? options_.recovery_settling_frames : 0;
        else if (settling) --settling_frames_;
      }
    }

    // 3. solve
    const bool use_gyro_model = gyro_ok;
    frame.used_gyro = use_gyro_model;
    std::optional<Undistortion<Scalar>> h;
    if (use_gyro_model) {
      const GyroPreintegration<Scalar> pre_gyro = preintegrate_gyro<Scalar>(*signal, scan.time_us);
      h.emplace(std::move(azimuths), pre_gyro);
    } else {
      h.emplace(std::move(azimuths), no_gyro_model());
    }
    objective_.reset(pre_, sensor_.range_resolution, sensor_.range_offset);
    const bool doppler_wanted = options_.use_doppler && sensor_.alternating_chirp;
    std::optional<DopplerTerm<Scalar>> doppler;
    if (doppler_wanted) {
      DopplerTermOptions term_options = options_.doppler_term;
      const PreprocessOptions wide = doppler_preprocess_options(
          preprocess_options_, sensor_, options_.doppler_window_margin_m, &term_options);
      preprocess_scan(cast_scan(scan), wide, pre_doppler_);
      doppler.emplace(pre_doppler_, scan, doppler_options_, term_options);
      if (!doppler->available()) {
        frame.flags |= kDopplerOff;
        add_message(frame, "Doppler term off: " + doppler->reason());
      }
    }
    SE2<Scalar> T_map_start_s = T_map_start.template cast<Scalar>();
    const bool has_map = !map_.empty();

    Eigen::Vector3d x0 = Eigen::Vector3d::Zero();
    if (recovered) {
      x0 = *recovered;
      if (use_gyro_model) x0[2] = 0;
    } else if (!first && previous_.velocity.norm() >= options_.min_init_speed_mps) {
      x0.head<2>() = previous_.velocity;
      x0[2] = use_gyro_model ? 0.0 : previous_.yaw_rate;
    }

    Eigen::Vector3d x = x0;
    bool solved = false;
    if (static_cast<int>(pre_.pixels.size()) < options_.min_pixels) {
      frame.flags |= kNoReturns;
      add_message(frame, "only " + std::to_string(pre_.pixels.size()) +
                             " pixels above threshold: motion predicted, map not updated");
    } else if (first || !has_map) {
      frame.status = FrameStatus::kFirstFrame;
      bool measured = false;
      if (doppler && doppler->available()) {
        const DopplerVelocity dv = estimate_doppler_velocity(*doppler, options_.doppler_velocity);
        if (dv.ok) {
          measured = true;
          x.head<2>() = dv.velocity;
          x[2] = 0;
          OdometryProblem<Scalar, SmoothedScan<Scalar>> problem(
              *h, objective_, nullptr, T_map_start_s, &*doppler, options_.doppler_weight,
              options_.doppler_hessian_step_mps, /*fix_yaw_rate=*/true);
          const SolverSummary summary = run_solver(problem, x);
          frame.iterations += summary.iterations;
          x = summary.x;
          frame.objective = summary.value;
        } else {
          add_message(frame, "single-frame Doppler velocity: " + dv.reason);
        }
      }
      if (!measured) {
        frame.flags |= kVelocityAssumed;
        add_message(frame, "first scan: no Doppler velocity, zero assumed" +
                               std::string(options_.motion_recovery
                                               ? " until the next scan recovers the motion"
                                               : ""));
      }
      first_motion_known_ = measured && use_gyro_model;
      solved = true;
    } else {
      OdometryProblem<Scalar, SmoothedScan<Scalar>> problem(
          *h, objective_, &map_, T_map_start_s, doppler ? &*doppler : nullptr,
          options_.doppler_weight, options_.doppler_hessian_step_mps);
      objective_.clear_weights();
      objective_.clear_mask();
      if (options_.mask_uncovered) {
        h->set_state(to_v(x0), static_cast<Scalar>(x0[2]));
        objective_.mask_uncovered(*h, map_, T_map_start_s);
      }
      SolverSummary summary = run_solver(problem, x0);
      frame.iterations += summary.iterations;
      frame.solver_status = summary.status;
      const int inside = summary.pixels_inside;  // of the solution's own evaluation
      const double max_change = options_.max_acceleration_mps2 * period_s;
      auto too_fast = [&](const Eigen::Vector3d& xs) {
        return (xs.head<2>() - previous_.velocity).norm() > max_change;
      };
      if (inside < options_.min_pixels) {
        frame.flags |= kNoReturns;
        add_message(frame, "only " + std::to_string(inside) +
                               " pixels fall on the smoothed scan: motion predicted");
      } else if (summary.status == SolverStatus::kNumericalFailure) {
        frame.flags |= kSolverFailure;
        add_message(frame, "solver: numerical failure: motion predicted");
      } else if (too_fast(summary.x)) {
        // 4. degraded mode
        frame.flags |= kAcceleration;
        const Eigen::Vector3d first_solution = summary.x;
        h->set_state(to_v(x0), static_cast<Scalar>(x0[2]));
        objective_.set_degraded_weights(*h, map_, T_map_start_s, options_.degraded_power);
        summary = run_solver(problem, x0);
        objective_.clear_weights();
        frame.iterations += summary.iterations;
        frame.solver_status = summary.status;
        if (summary.status != SolverStatus::kNumericalFailure && !too_fast(summary.x)) {
          frame.status = FrameStatus::kDegraded;
          x = summary.x;
          solved = true;
          add_message(frame, "speed change " + fmt(velocity_change(first_solution)) +
                                 " m/s over one scan: re-solved with robust weights");
        } else {
          add_message(frame, "speed change " + fmt(velocity_change(summary.x)) +
                                 " m/s over one scan even with robust weights: motion predicted");
        }
      } else {
        x = summary.x;
        solved = true;
        if (doppler && doppler->available())
          x = balance_information(*h, T_map_start_s, *doppler, x, &frame);
      }
      frame.objective = summary.value;
    }
    if (solved && recovered && !first) {
      const double tolerance =
          std::max(options_.recovery_tolerance_mps, 0.1 * recovered->head<2>().norm());
      if ((x.head<2>() - recovered->head<2>()).norm() > tolerance) {
        frame.flags |= kRecoveryDisagreement;
        add_message(frame, "the direct solve went to " + fmt(x.x()) + ", " + fmt(x.y()) +
                               " m/s from the recovered " + fmt((*recovered)[0]) + ", " +
                               fmt((*recovered)[1]) + " m/s: kept the recovered motion");
        x = *recovered;
        if (use_gyro_model) x[2] = 0;
      }
    }
    // After a recovery of unknown motion the pair's velocity is the better one: the map holds
    // one scan only, while the pair modelled both (not near a standstill, see above).
    if (recovered_measured && solved) {
      x = *recovered;
      if (use_gyro_model) x[2] = 0;
    }
    if (!solved || (frame.flags & kNoReturns)) {
      frame.status = FrameStatus::kFailed;
      x.setZero();
      if (!first) {
        x.head<2>() = previous_.velocity;
        x[2] = previous_.yaw_rate;
      }
    }
    h->set_state(to_v(x), static_cast<Scalar>(use_gyro_model ? 0.0 : x[2]));
    const auto t2 = Clock::now();

    // 5. stationary scans (below) and the gyro bias, then the start pose the solve found, then the
    //    map update (not with a failed frame: its motion is a guess)
    frame.velocity = x.head<2>();
    if (use_gyro_model) {
      const double tau = 1e-6 * static_cast<double>(scan.time_us.back() - scan.time_us.front());
      frame.yaw_rate = tau > 0 ? (signal->angle(scan.time_us.back()) -
                                  signal->angle(scan.time_us.front())) / tau
                               : 0.0;
    } else {
      frame.yaw_rate = x[2];
    }
    const double recent_speed = frame.failed() ? std::numeric_limits<double>::infinity()
                                               : stationary_speed(frame.velocity);
    if (use_gyro_model && !frame.failed())
      bias_.add_scan(samples_in(*gyro, scan.time_us.front(), scan.time_us.back()), recent_speed);
    frame.stationary = options_.zero_velocity_update &&
                       recent_speed < options_.stationary_speed_mps &&
                       frame.velocity.norm() < options_.stationary_speed_mps &&
                       std::abs(frame.yaw_rate) < options_.zero_velocity_max_yaw_rate;
    // A reversal: moving clearly (|v_x| > reversal_speed) against the last clear direction, so
    // that the scatter of a radar standing still is never one.
    if (!frame.failed() && std::abs(frame.velocity.x()) > options_.reversal_speed_mps) {
      const int direction = frame.velocity.x() > 0 ? 1 : -1;
      if (direction_ != 0 && direction != direction_) {
        frame.flags |= kReversal;
        add_message(frame, std::string("driving ") + (direction > 0 ? "forwards" : "backwards") +
                               " now (v_x " + fmt(frame.velocity.x()) + " m/s)");
      }
      direction_ = direction;
    }
    const auto t3a = Clock::now();
    if (frame.status != FrameStatus::kFailed)
      map_.insert(pre_, *h, T_map_start_s, sensor_.range_resolution, sensor_.range_offset);
    const auto t3 = Clock::now();

    // 7. poses at the report time
    // (A3) what carries the start to the report time (mid-scan on Boreas): without gyro, the yaw
    // rate is the mean of the last two scans', like the prediction's (A2), one scan's being the
    // noisiest part of the estimate. Without gyro, at a time inside the scan the point on the
    // constant-twist arc through the scan's end is taken, exp((tau / T) log T(x_k; t_k -> t_k + T)):
    // (G6) itself, and with the chord (G5) not the chord's direction for part of it (at 22 m/s and
    // 0.4 rad/s those differ by 7 cm at mid-scan).
    double w_report = frame.yaw_rate;
    if (options_.prediction_smoothing && !use_gyro_model && !history_.empty() && !frame.failed()) {
      const std::size_t n = history_.size();
      w_report = 0.5 * (w_report + history_[n - 1].yaw_rate);
      if (n >= 2) {  // (A3)
        const double lead = 0.5e-6 * static_cast<double>(frame.time_us - frame.start_us) -
                            0.375e-6 * static_cast<double>(scan.time_us.back() - frame.start_us) +
                            0.5e-6 * static_cast<double>(frame.start_us - history_[n - 1].start_us);
        w_report += lead * yaw_acceleration(frame.yaw_rate, frame.start_us, history_[n - 2]);
      }
    }
    SE2<double> T_start_report;
    if (!frame.stationary) {
      if (use_gyro_model) {
        T_start_report = motion(frame.velocity, w_report, &*signal, frame.start_us, frame.time_us);
      } else {
        const std::int64_t span = scan.time_us.back() - frame.start_us;
        const double f =
            span > 0 ? static_cast<double>(frame.time_us - frame.start_us) / static_cast<double>(span) : 0.0;
        T_start_report = SE2<double>::exp(
            f * motion(frame.velocity, w_report, nullptr, frame.start_us, frame.start_us + span).log());
      }
    }
    const SE2<double> T_map_report = T_map_start * T_start_report;
    if (first) T_map_first_report_ = T_map_report;
    frame.T_first_curr = T_map_first_report_.inverse() * T_map_report;
    frame.T_prev_curr = first ? SE2<double>() : previous_.T_map_report.inverse() * T_map_report;

    // (A1) differences over two scans: blind to a velocity error alternating from scan to scan,
    // which a one-scan difference would amplify.
    if (frame.failed() || frame.has(kTimeGap)) history_.clear();
    if (!frame.failed()) history_.push_back({frame.start_us, frame.velocity, frame.yaw_rate});
    while (history_.size() > 3) history_.erase(history_.begin());
    previous_.scan_duration_us = scan.time_us.back() - scan.time_us.front();
    previous_.start_us = frame.start_us;
    previous_.velocity = frame.velocity;
    previous_.yaw_rate = frame.yaw_rate;
    previous_.used_gyro = use_gyro_model;
    previous_.stationary = frame.stationary;
    previous_.T_map_start = T_map_start;
    previous_.T_map_report = T_map_report;
    previous_.time_us = frame.time_us;
    // (B5): the gyro bias from the heading against the keyframe, until a standstill measured it
    // (see check_bias).
    if (options_.gyro_bias_while_moving && !bias_.measured_at_standstill() && use_gyro_model &&
        !frame.failed() && frame.pixels >= options_.min_pixels)
      check_bias(frame, *gyro, *signal, scan, *h, T_map_start);
    // (R0): keep the last scan with returns and whether its motion is known.
    if (options_.motion_recovery && static_cast<int>(pre_.pixels.size()) >= options_.min_pixels) {
      std::swap(stored_.pre, pre_);
      stored_.azimuths = h->azimuth_constants();
      stored_.time_us = scan.time_us;
      stored_.start_us = frame.start_us;
      stored_.T_map_start = T_map_start;
      stored_.velocity = frame.velocity;
      stored_.yaw_rate = frame.yaw_rate;
      stored_.used_gyro = use_gyro_model;
      stored_.valid = true;
      stored_.motion_known = first ? first_motion_known_ : !frame.failed();
      stored_.map_only = first;
    }
    ++frame_index_;

    const auto t4 = Clock::now();
    frame.timings.preprocess_ms = ms(t1 - t0);
    frame.timings.solve_ms = ms(t2 - t1);
    frame.timings.map_update_ms = ms(t3 - t3a);
    frame.timings.total_ms = ms(t4 - t0);
    return frame;
  }

 private:
  struct HistoryEntry {
    std::int64_t start_us;
    Eigen::Vector2d velocity;
    double yaw_rate;
  };
  struct Previous {
    std::int64_t start_us = 0;
    Eigen::Vector2d velocity = Eigen::Vector2d::Zero();
    std::int64_t scan_duration_us = 0;
    double yaw_rate = 0;
    bool used_gyro = false;
    bool stationary = false;
    SE2<double> T_map_start;
    SE2<double> T_map_report;
    std::int64_t time_us = 0;  // report time
  };

  // (R0): the last scan with returns, for the motion recovery.
  struct StoredScan {
    PreprocessedScan<Scalar> pre;
    std::vector<AzimuthConstants<Scalar>> azimuths;
    std::vector<std::int64_t> time_us;
    std::int64_t start_us = 0;
    SE2<double> T_map_start;
    Eigen::Vector2d velocity = Eigen::Vector2d::Zero();  // as OdometryFrame::velocity
    double yaw_rate = 0;
    bool used_gyro = false;
    bool valid = false;         // holds a scan
    bool motion_known = false;  // its motion was solved (or measured, on a first scan)
    bool map_only = false;      // it is the first scan: the map holds it alone
  };

  // (B5): the scan the heading is checked against, and the bias integrated since.
  struct Keyframe {
    PreprocessedScan<Scalar> pre;
    std::vector<AzimuthConstants<Scalar>> azimuths;
    std::vector<std::int64_t> time_us;
    std::int64_t start_us = 0;
    SE2<double> T_map_start;
    Eigen::Vector2d velocity = Eigen::Vector2d::Zero();
    double bias = 0;            // [rad/s] subtracted while it was taken
    double bias_integral = 0;   // [rad] of the estimate from its start to the last scan's
    std::int64_t last_us = 0;   // [us] start of the last scan integrated
    bool held = false;          // a stationary scan since: the heading was held, not integrated
    bool valid = false;
  };

  void make_keyframe(const ScanImage<Scalar>& scan, const Undistortion<Scalar>& h,
                     const SE2<double>& T_map_start, const OdometryFrame& frame) {
    keyframe_.pre = pre_;
    keyframe_.azimuths = h.azimuth_constants();
    keyframe_.time_us = scan.time_us;
    keyframe_.start_us = frame.start_us;
    keyframe_.T_map_start = T_map_start;
    keyframe_.velocity = frame.velocity;
    keyframe_.bias = frame.gyro_bias;
    keyframe_.bias_integral = 0;
    keyframe_.last_us = frame.start_us;
    keyframe_.held = frame.stationary;
    keyframe_.valid = true;
  }

  // (B5)-(B7): when due, register this scan to the keyframe (the global search around the
  // odometry's relative pose, then the pair alignment with both scans' motions), compare the
  // headings, update the bias, and make this scan the keyframe. Called only until a standstill
  // has measured the bias (B3): the gyro's mean at rest is far more precise than a registration over
  // 25-40 m, and on the simulated routes at up to 10 m/s the checks carried a systematic
  // 2-4e-4 rad/s (structured 0.095 deg/100 m with them against 0.027 without).
  void check_bias(OdometryFrame& frame, const std::vector<GyroSample>& gyro, const GyroSignal& signal,
                  const ScanImage<Scalar>& scan, const Undistortion<Scalar>& h,
                  const SE2<double>& T_map_start) {
    if (!keyframe_.valid || frame.start_us <= keyframe_.start_us) {
      make_keyframe(scan, h, T_map_start, frame);
      return;
    }
    const double step = 1e-6 * static_cast<double>(frame.start_us - keyframe_.last_us);
    bias_.predict(step);
    keyframe_.bias_integral += step * frame.gyro_bias;
    keyframe_.last_us = frame.start_us;
    keyframe_.held = keyframe_.held || frame.stationary;
    const double dt = 1e-6 * static_cast<double>(frame.start_us - keyframe_.start_us);
    const SE2<double> P = keyframe_.T_map_start.inverse() * T_map_start;
    const double wait = std::clamp(options_.bias_check_heading_target_rad / bias_.sigma(),
                                   options_.bias_check_min_interval_s, options_.bias_check_max_interval_s);
    // Due after the wait, a turn of 0.5 rad or the distance, whichever first, but not before the
    // minimum interval (a shorter baseline says little of the bias); beyond a turn of 1 rad or
    // 1.6 times the distance the scans share too little to compare: start again.
    const double distance = P.translation().norm();
    const bool due = dt >= options_.bias_check_min_interval_s &&
                     (dt >= wait || std::abs(P.angle()) >= 0.5 ||
                      distance >= options_.bias_check_max_distance_m);
    const bool turned = std::abs(P.angle()) > 1.0 || distance > 1.6 * options_.bias_check_max_distance_m;
    if (!due && !turned) return;
    // The keyframe's own scan under its own bias (its rows' rotation as it was undistorted).
    GyroPreintegrationOptions gopt;
    gopt.max_gap_us = options_.max_gyro_gap_us;
    const GyroSignal key_signal(gyro, keyframe_.bias, keyframe_.start_us, keyframe_.time_us.back(), gopt);
    // A stationary scan in between held the heading (zero-velocity update): no comparison then.
    if (key_signal.coverage().usable() && !turned && !keyframe_.held) {
      const double res = sensor_.range_resolution, off = sensor_.range_offset;
      const double turn = 4 * bias_.sigma() * dt + 0.01;
      const double reach = 0.3 + 0.02 * distance + turn * distance;
      search_.set_reference(keyframe_.pre, keyframe_.azimuths, res, off);
      const MotionSearchResult found = search_.search(
          pre_, h.azimuth_constants(), res, off,
          MotionSearchWindow::around(Eigen::Vector3d(P.x(), P.y(), P.angle()), Eigen::Vector3d(reach, reach, turn)));
      std::string outcome = "no match";
      if (found.found) {
        ScanMotion motion_a{keyframe_.velocity, 0.0, &key_signal, keyframe_.start_us};
        ScanMotion motion_b{frame.velocity, 0.0, &signal, frame.start_us};
        aligner_.set_reference(keyframe_.pre, keyframe_.azimuths, res, off);
        const SE2d& P0 = found.T_a_b;
        const ScanPairAlignmentResult r = aligner_.align(
            pre_, h.azimuth_constants(), dt, PairMotionModel::kRelativePose,
            Eigen::Vector4d(P0.x(), P0.y(), P0.angle(), 0), nullptr, 0, &motion_a, &motion_b);
        if (r.ok) {
          const double dtheta = wrap_angle(P.angle() - r.z[2]);  // odometry minus radar, (B5)
          const double m = keyframe_.bias_integral / dt + dtheta / dt;
          const double sigma = options_.bias_check_heading_sigma_rad / dt;
          frame.bias_check = bias_.add_measurement(m, sigma, dt);
          outcome = "measured " + fmt_precise(m) + " +- " + fmt_precise(sigma) + " rad/s" +
                    (frame.bias_check ? "" : ", refused (beyond 4 sigma)");
        } else {
          outcome = "alignment failed";
        }
      }
      add_message(frame, "gyro bias check against the scan " + fmt(dt) + " s and " + fmt(distance) +
                             " m back: " + outcome);
    }
    make_keyframe(scan, h, T_map_start, frame);
  }

  static double wrap_angle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

  // (R1): align this scan to the previous one from the predicted relative pose, both scans'
  // motions as predicted, and move the start towards the aligned pose.
  void refine_prediction(OdometryFrame& frame, const std::vector<AzimuthConstants<Scalar>>& azimuths,
                         const GyroSignal* signal, SE2<double>& T_map_start) {
    const StoredScan& a = stored_;
    const double dt = 1e-6 * static_cast<double>(frame.start_us - a.start_us);
    const bool gyro = signal && signal->begin_us() <= a.start_us;
    const ScanMotion motion_a{a.velocity, a.yaw_rate, a.used_gyro && gyro ? signal : nullptr, a.start_us,
                              options_.constant_twist};
    const ScanMotion motion_b{previous_.velocity, previous_.yaw_rate, gyro ? signal : nullptr, frame.start_us,
                              options_.constant_twist};
    const SE2<double> P0 = a.T_map_start.inverse() * T_map_start;
    corrector_.set_reference(a.pre, a.azimuths, sensor_.range_resolution, sensor_.range_offset);
    const ScanPairAlignmentResult r =
        corrector_.align(pre_, azimuths, dt, PairMotionModel::kRelativePose,
                         Eigen::Vector4d(P0.x(), P0.y(), P0.angle(), 0), nullptr, 0, &motion_a, &motion_b);
    if (!r.ok) return;
    const SE2<double> P = SE2<double>::from_xytheta(r.z[0], r.z[1], r.z[2]);
    Eigen::Vector3d d = (P0.inverse() * P).log();
    d.head<2>() *= pair_prediction_weight_;
    d[2] *= gyro ? 0.0 : options_.pair_prediction_rotation_weight;
    T_map_start = T_map_start * SE2<double>::exp(d);
    frame.prediction_correction = d;
  }

  // (R0) the motion recovery of a scan with no trustworthy prediction, against the stored scan a:
  //   unknown motion of a (a first scan whose velocity was assumed, a failed frame): the global
  //   search (motion_search.hpp) for the pose between the scans, then the pair alignment with one
  //   velocity, acceleration and yaw rate (or the gyro's rotation) over both scans; a's motion,
  //   its place in the map when it is the first scan, and this scan's start and velocity follow;
  //   known motion of a (a time gap, scans without returns in between): the search around the
  //   constant-velocity guess of the pose, then the pair alignment of the relative pose with both
  //   scans' motions given.
  // Sets T_map_start and returns the state to start the solve from; nothing on failure (the
  // prediction stands, flagged).
  // With search = false (the frames after a recovery) the pair alignment starts from the previous
  // scan's motion instead.
  std::optional<Eigen::Vector3d> recover_motion(OdometryFrame& frame,
                                                const std::vector<AzimuthConstants<Scalar>>& azimuths,
                                                const std::vector<std::int64_t>& time_us,
                                                const GyroSignal* signal, bool unknown,
                                                SE2<double>& T_map_start, bool search = true) {
    const StoredScan& a = stored_;
    const double dt = 1e-6 * static_cast<double>(frame.start_us - a.start_us);
    const double res = sensor_.range_resolution, off = sensor_.range_offset;
    const bool gyro = signal && signal->begin_us() <= a.start_us;
    const SE2<double> P_guess = a.T_map_start.inverse() * T_map_start;
    MotionSearchWindow window;
    if (unknown) {
      const double rotation = gyro ? signal->angle(frame.start_us) - signal->angle(a.start_us) : 0.0;
      const double turn = gyro ? options_.search_max_gyro_bias * dt + 0.01 : options_.search_max_yaw_rate * dt;
      window.lower = Eigen::Vector3d(-options_.search_max_speed_mps * dt, -options_.search_max_lateral_mps * dt,
                                     rotation - turn);
      window.upper = Eigen::Vector3d(options_.search_max_speed_mps * dt, options_.search_max_lateral_mps * dt,
                                     rotation + turn);
    } else {
      const double reach = 0.5 * options_.search_max_acceleration_mps2 * dt * dt + 0.5;
      const double turn = gyro ? 0.02 + options_.search_max_gyro_bias * dt
                               : std::min(M_PI, 0.5 * options_.search_max_yaw_acceleration * dt * dt + 0.05);
      window = MotionSearchWindow::around(Eigen::Vector3d(P_guess.x(), P_guess.y(), P_guess.angle()),
                                          Eigen::Vector3d(reach, reach, turn));
    }
    const std::string what =
        !search ? "motion after a recovery" : unknown ? "motion recovery" : "gap recovery";
    MotionSearchResult found;
    if (search) {
      search_.set_reference(a.pre, a.azimuths, res, off);
      found = search_.search(pre_, azimuths, res, off, window);
    } else {
      found.found = true;
      found.T_a_b = P_guess;
    }
    if (!found.found) {
      add_message(frame, what + ": the global search found no match: motion predicted");
      return std::nullopt;
    }
    // The settling scans (no search) use their own aligner; set_reference costs as much as a
    // few alignment steps.
    ScanPairAligner<Scalar>& pair = search ? aligner_ : settler_;
    pair.set_reference(a.pre, a.azimuths, res, off);
    if (!unknown) {
      ScanMotion motion_a{a.velocity, a.yaw_rate, a.used_gyro && gyro ? signal : nullptr, a.start_us,
                          options_.constant_twist};
      ScanMotion motion_b{previous_.velocity, previous_.yaw_rate, gyro ? signal : nullptr, frame.start_us,
                          options_.constant_twist};
      const SE2d& P0 = found.T_a_b;
      const ScanPairAlignmentResult r =
          pair.align(pre_, azimuths, dt, PairMotionModel::kRelativePose,
                     Eigen::Vector4d(P0.x(), P0.y(), P0.angle(), 0), nullptr, 0, &motion_a, &motion_b);
      if (!r.ok) {
        add_message(frame, what + ": the pair alignment failed: motion predicted");
        return std::nullopt;
      }
      const SE2<double> P = SE2<double>::from_xytheta(r.z[0], r.z[1], r.z[2]);
      T_map_start = a.T_map_start * P;
      frame.flags |= kMotionRecovered;
      add_message(frame, what + ": " + fmt((P.translation() - P_guess.translation()).norm()) +
                             " m and " + fmt(std::abs(P.angle() - P_guess.angle()) * 180 / M_PI) +
                             " deg from the constant-velocity guess over " + fmt(dt) + " s");
      Eigen::Vector3d x(previous_.velocity.x(), previous_.velocity.y(), previous_.yaw_rate);
      return x;
    }
    const PairMotionModel model = gyro ? PairMotionModel::kWithGyro : PairMotionModel::kRadarOnly;
    const SE2d& T = found.T_a_b;
    Eigen::Vector4d z0 = gyro ? Eigen::Vector4d(T.x() / dt, T.y() / dt, 0, 0)
                              : Eigen::Vector4d(T.x() / dt, T.y() / dt, T.angle() / dt, 0);
    if (!search) {
      // The previous scan's body velocity at its start (with the chord, DRO's velocity is the
      // chord over the scan, at the heading of mid-scan).
      Eigen::Vector2d u = a.velocity;
      if (!a.used_gyro && !options_.constant_twist) {
        const double h = -0.5 * a.yaw_rate * 1e-6 * static_cast<double>(a.time_us.back() - a.time_us.front());
        u = Eigen::Vector2d(std::cos(h) * u.x() - std::sin(h) * u.y(),
                            std::sin(h) * u.x() + std::cos(h) * u.y());
      }
      z0 = gyro ? Eigen::Vector4d(u.x(), u.y(), 0, 0) : Eigen::Vector4d(u.x(), u.y(), a.yaw_rate, 0);
    }
    const ScanPairAlignmentResult r =
        pair.align(pre_, azimuths, dt, model, z0, gyro ? signal : nullptr, a.start_us);
    if (!r.ok) {
      add_message(frame, what + ": the pair alignment failed: motion predicted");
      return std::nullopt;
    }
    const PairTrajectory& pi = r.trajectory;
    // a's motion in DRO's terms: with gyro the body velocity at mid-scan (G4), without the twist
    // of the constant-twist motion over its scan (G6) or the chord velocity in its start frame
    // (G5).
    const double Ta = 1e-6 * static_cast<double>(a.time_us.back() - a.time_us.front());
    const double Tb = 1e-6 * static_cast<double>(time_us.back() - time_us.front());
    const auto dro_state = [&](double t0, double span) {
      const SE2d rel = pi.pose(t0).inverse() * pi.pose(t0 + span);
      if (gyro) {
        const Eigen::Vector2d u = pi.velocity(t0 + 0.5 * span);
        return Eigen::Vector3d(u.x(), u.y(), 0.0);
      }
      if (options_.constant_twist) return Eigen::Vector3d(rel.log() / span);
      return Eigen::Vector3d(rel.x() / span, rel.y() / span, rel.angle() / span);
    };
    const Eigen::Vector3d xa = dro_state(0.0, Ta);
    if (a.map_only) {
      // The map holds a alone, inserted with its assumed motion: insert it again with this one.
      std::optional<Undistortion<Scalar>> ha;
      if (gyro)
        ha.emplace(a.azimuths, preintegrate_gyro<Scalar>(*signal, a.time_us));
      else
        ha.emplace(a.azimuths, no_gyro_model());
      ha->set_state(Vector2(static_cast<Scalar>(xa[0]), static_cast<Scalar>(xa[1])),
                    static_cast<Scalar>(gyro ? 0.0 : xa[2]));
      map_.reset();
      map_.insert(a.pre, *ha, a.T_map_start.template cast<Scalar>(), res, off);
    }
    if (a.start_us == previous_.start_us) {
      previous_.velocity = xa.head<2>();
      previous_.yaw_rate = gyro ? previous_.yaw_rate : xa[2];
      previous_.T_map_report = previous_.T_map_start * pi.pose(1e-6 * static_cast<double>(previous_.time_us - a.start_us));
      if (a.map_only) T_map_first_report_ = previous_.T_map_report;
      history_.clear();
      history_.push_back({a.start_us, previous_.velocity, previous_.yaw_rate});
    }
    T_map_start = a.T_map_start * pi.pose(dt);
    frame.flags |= kMotionRecovered;
    const Eigen::Vector2d u = pi.velocity(dt);
    add_message(frame, what + ": " + fmt(u.norm()) + " m/s, " +
                           fmt((pi.heading(dt + Tb) - pi.heading(dt)) / Tb) + " rad/s, " +
                           fmt(gyro ? r.z[2] : r.z[3]) + " m/s^2 from the scan pair (search score " +
                           fmt(found.score) + ")");
    return dro_state(dt, Tb);
  }

  static SmoothedScanOptions map_options(const SensorParameters& sensor,
                                         const DirectRadarOdometryOptions& o) {
    const DirectRadarOdometryOptions resolved = resolve_sensor_defaults(o, sensor);
    SmoothedScanOptions m;
    m.resolution_m = resolved.map_resolution_m;
    m.radius_m = resolved.map_radius_m;
    m.beta_ema = o.beta_ema;
    m.recentre_distance_m = o.map_recentre_distance_m;
    m.fill_unseen = o.map_fill_unseen;
    return m;
  }

  static GyroBiasEstimator::Options bias_options(const DirectRadarOdometryOptions& o) {
    GyroBiasEstimator::Options b;
    b.stationary_speed = o.stationary_speed_mps;
    b.min_run = o.bias_min_run;
    b.guard_scans = o.bias_guard_scans;
    b.init_duration = o.bias_init_duration_s;
    b.ema_alpha = o.bias_ema_alpha;
    b.initial_bias = o.initial_gyro_bias;
    b.initial_sigma = o.gyro_bias_sigma;
    b.bias_walk = o.gyro_bias_walk;
    b.initial_drift_sigma = o.gyro_bias_drift_sigma;
    b.drift_walk = o.gyro_bias_drift_walk;
    return b;
  }

  // (I1)-(I4): the velocity with each direction weighted by the information of the two terms;
  // x unchanged when the balance is off, the Doppler curvature is not negative definite or its
  // local maximum lies far from x.
  Eigen::Vector3d balance_information(Undistortion<Scalar>& h, const SE2<Scalar>& T_map_start_s,
                                      const DopplerTerm<Scalar>& doppler, const Eigen::Vector3d& x,
                                      OdometryFrame* frame) {
    const double mu0 = options_.information_balance_ratio;
    if (!(mu0 > 0) || options_.doppler_weight <= 0) return x;
    OdometryProblem<Scalar, SmoothedScan<Scalar>> direct(h, objective_, &map_, T_map_start_s,
                                                        nullptr, 0.0);
    OdometryProblem<Scalar, SmoothedScan<Scalar>> alone(h, objective_, nullptr, T_map_start_s,
                                                       &doppler, options_.doppler_weight,
                                                       options_.doppler_hessian_step_mps, true);
    // (I1)
    const Eigen::Matrix3d Hc = -direct.smooth_model(x).hessian;
    Eigen::Matrix2d Ac = Hc.topLeftCorner<2, 2>();
    if (direct.dimension() == 3 && Hc(2, 2) > 0)
      Ac -= Hc.topRightCorner<2, 1>() * Hc.bottomLeftCorner<1, 2>() / Hc(2, 2);
    const SolverSummary ds = solve_newton(alone, x, options_.newton);
    const Eigen::Vector2d vJ = x.head<2>(), vD = ds.x.head<2>();
    if (ds.status == SolverStatus::kNumericalFailure || (vD - vJ).norm() > 0.2 + 0.1 * vJ.norm())
      return x;
    const Eigen::Matrix3d Hd = -alone.smooth_model(ds.x).hessian;
    const Eigen::Matrix2d Ad = Hd.topLeftCorner<2, 2>();
    if (!Ac.allFinite() || !Ad.allFinite() ||
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(Ad).eigenvalues().minCoeff() <= 0)
      return x;
    // (I2)
    const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::Matrix2d> ge(Ac, Ad);
    const Eigen::Vector2d mu = ge.eigenvalues();
    const Eigen::Matrix2d to_c = ge.eigenvectors().transpose() * Ad;  // c = E^T A_D v
    const Eigen::Vector2d cJ = to_c * vJ, cD = to_c * vD;
    // (I3)
    const double p = options_.information_balance_power;
    Eigen::Vector2d c = cJ;
    for (int i = 0; i < 2; ++i) {
      if (!(mu[i] > 0)) {
        c[i] = cD[i];  // the direct term knows nothing along e_i
        continue;
      }
      const double mp = std::pow(mu[i], p);
      const double g = mu[i] * mp / (mp + std::pow(mu0, p));
      c[i] = cD[i] + g * (mu[i] + 1) / (mu[i] * (g + 1)) * (cJ[i] - cD[i]);
    }
    frame->direct_information_ratio = std::max(0.0, mu.minCoeff());
    Eigen::Vector3d out = x;
    out.head<2>() = to_c.inverse() * c;
    // A yaw-rate state follows the velocity along the direct term's quadratic model (J_D does not
    // depend on it): w = w_x - (A_wv / A_ww) (v - v_x).
    if (direct.dimension() == 3 && Hc(2, 2) > 0)
      out[2] = x[2] - Hc.bottomLeftCorner<1, 2>().dot(out.head<2>() - vJ) / Hc(2, 2);
    return out.allFinite() ? out : x;
  }

  template <typename Problem>
  SolverSummary run_solver(Problem& problem, const Eigen::Vector3d& x0) const {
    const bool newton = options_.solver == OdometrySolverKind::kNewton ||
                        (options_.solver == OdometrySolverKind::kAuto && problem.dimension() == 3);
    return newton ? solve_newton(problem, x0, options_.newton)
                  : solve_gradient_ascent(problem, x0, options_.gradient_ascent);
  }

  // The motion state that carries the previous scan start to `start_us` (step 2, (A1), (A2)).
  struct Prediction {
    Eigen::Vector2d velocity;
    double yaw_rate;
  };
  Prediction predicted_motion(std::int64_t start_us) const {
    Prediction p{previous_.velocity, previous_.yaw_rate};
    const std::size_t n = history_.size();
    // [s] from the time the state stands for (3/8 into its scan) to the middle of the interval.
    double lead = 0.5e-6 * static_cast<double>(start_us - previous_.start_us) -
                  0.375e-6 * static_cast<double>(previous_.scan_duration_us);
    if (options_.prediction_smoothing && n >= 2) {  // (A2)
      p.yaw_rate = 0.5 * (history_[n - 2].yaw_rate + history_[n - 1].yaw_rate);
      if (n >= 3) {
        // the mean stands half an interval before the last state
        const double mean_lead = lead + 0.5e-6 * static_cast<double>(history_[n - 1].start_us -
                                                                     history_[n - 2].start_us);
        p.yaw_rate += mean_lead * yaw_acceleration(history_[n - 1].yaw_rate,
                                                   history_[n - 1].start_us, history_[n - 3]);
      }
    }
    if (options_.acceleration_compensation && n >= 3) {  // (A1)
      const double dt = 1e-6 * static_cast<double>(history_.back().start_us - history_.front().start_us);
      if (dt > 0) {
        Eigen::Vector2d acc = (history_.back().velocity - history_.front().velocity) / dt;
        if (acc.norm() > options_.max_acceleration_mps2)
          acc *= options_.max_acceleration_mps2 / acc.norm();
        p.velocity += lead * acc;
      }
    }
    return p;
  }

  // alpha of (A2)/(A3): the yaw acceleration from an older state to (w, start_us), less the
  // scans' noise.
  double yaw_acceleration(double w, std::int64_t start_us, const HistoryEntry& older) const {
    const double dt = 1e-6 * static_cast<double>(start_us - older.start_us);
    if (!(dt > 0)) return 0.0;
    const double a = (w - older.yaw_rate) / dt;
    return std::copysign(std::max(std::abs(a) - options_.yaw_acceleration_noise, 0.0), a);
  }

  // T(x; t_a -> t_b): (G4) with the gyro signal, (G6) or (G5) without.
  SE2<double> motion(const Eigen::Vector2d& v, double w, const GyroSignal* signal,
                     std::int64_t t_a, std::int64_t t_b) const {
    if (t_b <= t_a) return t_b == t_a ? SE2<double>() : motion(v, w, signal, t_b, t_a).inverse();
    if (signal && t_a >= signal->begin_us() && t_b <= signal->end_us())
      return relative_pose_with_gyro<double>(*signal, t_a, t_b, v);
    if (options_.constant_twist) return relative_pose_constant_twist<double>(v, w, t_a, t_b);
    return relative_pose_without_gyro<double>(v, w, t_a, t_b);
  }

  MotionModel no_gyro_model() const {
    return options_.constant_twist ? MotionModel::kConstantTwist : MotionModel::kWithoutGyro;
  }

  template <typename ImageScalar>
  const ScanImage<Scalar>& cast_scan(const ScanImage<ImageScalar>& scan) {
    if constexpr (std::is_same_v<ImageScalar, Scalar>) {
      return scan;
    } else {
      converted_ = scan.template cast<Scalar>();
      return converted_;
    }
  }

  static std::vector<GyroSample> samples_in(const std::vector<GyroSample>& all, std::int64_t a,
                                            std::int64_t b) {
    auto lo = std::lower_bound(all.begin(), all.end(), a,
                               [](const GyroSample& s, std::int64_t t) { return s.time_us < t; });
    auto hi = std::upper_bound(lo, all.end(), b,
                               [](std::int64_t t, const GyroSample& s) { return t < s.time_us; });
    return std::vector<GyroSample>(lo, hi);
  }

  // |mean of the last bias_min_run velocities| (step 6).
  double stationary_speed(const Eigen::Vector2d& v) {
    recent_velocity_.push_back(v);
    const std::size_t window = static_cast<std::size_t>(std::max(1, options_.bias_min_run));
    while (recent_velocity_.size() > window) recent_velocity_.erase(recent_velocity_.begin());
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& r : recent_velocity_) mean += r;
    return (mean / static_cast<double>(recent_velocity_.size())).norm();
  }

  static Vector2 to_v(const Eigen::Vector3d& x) {
    return Vector2(static_cast<Scalar>(x[0]), static_cast<Scalar>(x[1]));
  }
  double velocity_change(const Eigen::Vector3d& x) const {
    return (x.head<2>() - previous_.velocity).norm();
  }
  static double ms(std::chrono::steady_clock::duration d) {
    return std::chrono::duration<double, std::milli>(d).count();
  }
  static std::string fmt(double value) {
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%.3f", value);
    return buffer;
  }
  static std::string fmt_precise(double value) {
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%.6f", value);
    return buffer;
  }
  static void add_message(OdometryFrame& frame, const std::string& text) {
    frame.message += (frame.message.empty() ? "" : "; ") + text;
  }

  SensorParameters sensor_;
  DirectRadarOdometryOptions options_;
  PreprocessOptions preprocess_options_;
  DopplerOptions doppler_options_;
  SmoothedScan<Scalar> map_;
  GyroBiasEstimator bias_;
  ScanImage<Scalar> converted_;  // the scan in Scalar when it comes in another type
  PreprocessedScan<Scalar> pre_;
  PreprocessedScan<Scalar> pre_doppler_;  // (D8) over the widened window
  CorrelationObjective<Scalar> objective_;
  Previous previous_;
  std::vector<Eigen::Vector2d> recent_velocity_;  // step 6
  std::vector<HistoryEntry> history_;  // the last three solved scans, for (A1)-(A3)
  StoredScan stored_;                  // (R0)
  Keyframe keyframe_;                  // (B5)
  bool first_motion_known_ = false;    // the first scan's velocity was measured, with gyro
  int settling_frames_ = 0;            // (R0): scans left whose motion comes from the pair
  MotionSearch<Scalar> search_;
  ScanPairAligner<Scalar> aligner_;
  ScanPairAligner<Scalar> corrector_;
  ScanPairAligner<Scalar> settler_;   // (R0) the settling scans' alignment
  double pair_prediction_weight_;  // (R1), the sensor default resolved
  int direction_ = 0;                  // sign of the last clearly non-zero v_x, for kReversal
  SE2<double> T_map_first_report_;
  int frame_index_ = 0;
};

}  // namespace drtr
