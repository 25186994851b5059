// drtr/localization/repeat_localizer.hpp: repeat (ALGORITHMS.md section 4) as a thin pipeline: DRO
// on every live frame, then DRL against the submap of the vertex nearest along the taught path.
//
// Per live frame k (map frame = the teach map's, T_map_k the live radar in it):
//   1. DRO: F_k = odometry.process(scan);
//   2. predict: T_map_pred = T_map_(k-1) F_k.T_prev_curr (the first frame: the pose of the initial
//      vertex, by default the first; a rough start is enough);
//   2b. where DRO cannot know the motion: on a frame it failed on (it extrapolates), the frame
//      after (its relative motion then holds its own extrapolation error) and the first frame
//      after a gap in the scans (a radar outage: more than 1.5 scan periods), the caller's
//      motion prior replaces F_k.T_prev_curr when there is one (wheel odometry, the commands);
//   3. vertex: the one nearest to T_map_pred along the path from the last one (topometric_map.hpp);
//      farther than off_path_m from the taught path (the polyline of the vertices around it): the
//      frame is off the path (dead-reckoned, flagged, no localization attempted; a map of one
//      vertex has no path: there DRL's voxel count alone decides);
//   4. DRL from T_init = T_map_vertex^-1 T_map_pred on the live image of DRO's smoothed scan
//      (live_image.hpp, direct_localizer.hpp); until the first success, from T_init turned by each
//      of acquisition_headings_deg, keeping the best match (a rough start);
//   5. accept when DRL converged, well conditioned, with enough voxels, and (once localized) the
//      correction |T_init^-1 T*| is within max_jump_m + jump_growth d and max_jump_deg +
//      jump_growth_deg d, d the distance dead-reckoned since the last accepted frame:
//      T_map_k = T_map_vertex T*; otherwise
//      dead-reckon T_map_k = T_map_pred and say why. Localization re-acquires on the next frame
//      that passes;
//   6. or, after the odometry went wrong (a radar outage: DRO cannot see the motion in the gap),
//      when reacquire_frames (3) frames in a row were rejected as jumps but agree with each other
//      through the odometry: then the prediction is what is wrong, and the third is accepted.
// Dead-reckoned frames carry the last covariance grown by the odometry noise of the frames since
// (topometric_map.hpp E-ACC).
#pragma once

#include <chrono>
#include <cmath>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/localization/direct_localizer.hpp"
#include "drtr/localization/live_image.hpp"
#include "drtr/map/topometric_map.hpp"
#include "drtr/odometry/direct_radar_odometry.hpp"

namespace drtr {

struct RepeatOptions {
  DirectRadarOdometryOptions odometry;
  LiveImageOptions live_image;
  DirectLocalizerOptions localizer;
  NearestVertexQuery vertex_query;  ///< window 15 m along the path, heading weight 2 m/rad
  int initial_vertex = 0;           ///< where the repeat starts (roughly)
  double off_path_m = 10.0;         ///< [m] no vertex nearer: off the taught path
  double max_jump_m = 0.3;          ///< [m] step 5
  double max_jump_deg = 2.0;        ///< [deg] step 5
  double jump_growth = 0.05;        ///< [m/m] step 5: tolerance added per metre dead-reckoned
  double jump_growth_deg = 0.2;     ///< [deg/m] step 5: the same for the heading
  int reacquire_frames = 3;         ///< step 6 (0: never)
  OdometryNoise dead_reckoning_noise;  ///< covariance growth while dead-reckoning
  /// [deg] step 4 before the first localization: the rough start's heading is tried turned by
  /// each of these (DRL's basin is about 3 deg); the best match wins
  std::vector<double> acquisition_headings_deg = {0.0, 4.0, -4.0, 8.0, -8.0, 12.0, -12.0};
  void validate() const {
    live_image.validate();
    localizer.validate();
    dead_reckoning_noise.validate();
    ensure(!acquisition_headings_deg.empty(), ErrorCode::kInvalidArgument,
           "repeat options: at least one acquisition heading (0 for none)");
    ensure(initial_vertex >= 0 && std::isfinite(off_path_m) && off_path_m > 0 && std::isfinite(max_jump_m) &&
               max_jump_m > 0 && std::isfinite(max_jump_deg) && max_jump_deg > 0 &&
               std::isfinite(jump_growth) && jump_growth >= 0 && std::isfinite(jump_growth_deg) &&
               jump_growth_deg >= 0 && reacquire_frames >= 0,
           ErrorCode::kInvalidArgument,
           "repeat options: initial vertex >= 0, off-path distance, jump limits > 0, jump growth and "
           "reacquire_frames >= 0");
  }
};

/// Why a frame was dead-reckoned (bits).
enum RepeatFlag : unsigned {
  kRepeatLocalizerFailed = 1u << 0,  ///< DRL did not converge, too few voxels, ill-conditioned
  kRepeatJump = 1u << 1,             ///< DRL's answer disagrees with the odometry
  kRepeatOffPath = 1u << 2,          ///< no vertex within off_path_m
  kRepeatOdometryFailed = 1u << 3,   ///< DRO failed on the frame (its prediction is used)
};

struct RepeatTimings {
  double odometry_ms = 0, image_ms = 0, localize_ms = 0, total_ms = 0;
};

struct RepeatFrame {
  OdometryFrame odometry;
  int vertex = -1;               ///< the reference vertex (-1: off the path)
  std::int64_t ref_time_us = 0;  ///< its teach scan time
  bool localized = false;        ///< DRL accepted; false: dead-reckoned
  unsigned flags = 0;            ///< RepeatFlag bits
  std::string message;           ///< why, when not localized
  SE2<double> T_vertex_live;     ///< the estimate relative to the vertex
  SE2<double> T_map_live;        ///< the estimate in the teach map frame
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  ///< of T_vertex_live, tangent (x, y, theta)
  LocalizerSummary localizer;    ///< of the DRL solve (when attempted)
  RepeatTimings timings;
};

template <typename Scalar = float>
class RepeatLocalizer {
 public:
  /// Throws Error(kInconsistent) when the map was taught with another sensor, Error(kInvalidArgument)
  /// for an empty map, an initial vertex outside it or bad options.
  RepeatLocalizer(const TopometricMap& map, const SensorParameters& sensor, const RepeatOptions& options = {})
      : map_(map), options_(options), odometry_(sensor, options.odometry), localizer_(options.localizer),
        dead_reckoning_(options.dead_reckoning_noise) {
    options.validate();
    ensure(!map.empty(), ErrorCode::kInvalidArgument, "repeat: the map has no vertices");
    ensure(map.sensor() == sensor.name, ErrorCode::kInconsistent,
           "repeat: the map was taught with a " + map.sensor() + " radar, the live scans are " + sensor.name);
    ensure(options.initial_vertex < map.size(), ErrorCode::kInvalidArgument,
           "repeat: initial vertex " + std::to_string(options.initial_vertex) + " is not in the map (" +
               std::to_string(map.size()) + " vertices)");
  }

  const TopometricMap& map() const { return map_; }
  const DirectRadarOdometry<Scalar>& odometry() const { return odometry_; }

  /// Steps 1-5 for one live scan.
  /// `motion_prior`: optional T_prev_curr from another source (wheel odometry, the executed
  /// commands), used instead of DRO's where DRO cannot know the motion (step 2).
  RepeatFrame process(const ScanImage<Scalar>& scan, const std::vector<GyroSample>* gyro = nullptr,
                      const SE2<double>* motion_prior = nullptr) {
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    RepeatFrame out;
    out.odometry = odometry_.process(scan, gyro);  // 1.
    const auto t1 = clock::now();
    const OdometryFrame& f = out.odometry;
    const bool first = frames_++ == 0;
    const double period_us = 1e6 * scan.sensor.scan_period();
    const bool gap = !first && static_cast<double>(f.time_us - last_time_us_) > 1.5 * period_us;
    const bool use_prior = motion_prior != nullptr && (f.failed() || previous_failed_ || gap);  // 2b.
    const SE2<double> motion = use_prior ? *motion_prior : f.T_prev_curr;
    last_time_us_ = f.time_us;
    previous_failed_ = f.failed();
    const SE2<double> T_pred =  // 2.
        first ? map_.vertex(options_.initial_vertex).T_map_vertex : T_map_live_ * motion;
    if (!first) {
      dead_reckoning_.add(motion);
      dead_reckoned_m_ += motion.translation().norm();
    }
    const int hint = vertex_ >= 0 ? vertex_ : options_.initial_vertex;
    const int vertex = map_.nearest_vertex_along_path(T_pred, hint, options_.vertex_query);  // 3.
    const MapVertex& v = map_.vertex(vertex);
    const SE2<double> T_init = v.T_map_vertex.inverse() * T_pred;
    bool accepted = false;
    const double off = map_.size() > 1 ? map_.distance_to_path(T_pred.translation(), vertex) : 0.0;
    if (off > options_.off_path_m) {
      out.flags |= kRepeatOffPath;
      out.message = "off the taught path by " + std::to_string(off) + " m";
    } else if (f.failed()) {
      out.flags |= kRepeatOdometryFailed;
      out.message = "odometry failed: " + f.message;
    } else {
      out.vertex = vertex;
      if (vertex != submap_vertex_) {
        localizer_.set_submap(v.submap);
        submap_vertex_ = vertex;
      }
      image_.build(odometry_.smoothed_scan(), odometry_.T_map_first() * f.T_first_curr, options_.live_image);
      const auto t2 = clock::now();
      out.timings.image_ms = ms(t1, t2);
      const SE2<double> T_loc = acquired_ ? localizer_.localize(image_, T_init, out.localizer)  // 4.
                                          : acquire(T_init, out.localizer);
      out.timings.localize_ms = ms(t2, clock::now());
      const SE2<double> correction = T_init.inverse() * T_loc;  // 5.
      const double tol_m = options_.max_jump_m + options_.jump_growth * dead_reckoned_m_;
      const double tol_rad = (options_.max_jump_deg + options_.jump_growth_deg * dead_reckoned_m_) * M_PI / 180;
      if (!out.localizer.converged()) {
        out.flags |= kRepeatLocalizerFailed;
        out.message = std::string("localization failed: ") + to_string(out.localizer.status);
      } else if (acquired_ && (correction.translation().norm() > tol_m || std::abs(correction.angle()) > tol_rad) &&
                 !reacquired(v.T_map_vertex * T_loc, motion)) {
        out.flags |= kRepeatJump;
        out.message = "localization disagrees with the odometry by " +
                      std::to_string(correction.translation().norm()) + " m, " +
                      std::to_string(std::abs(correction.angle()) * 180 / M_PI) + " deg";
      } else {
        accepted = true;
        out.T_vertex_live = T_loc;
        out.covariance = out.localizer.covariance;
      }
    }
    if (!(out.flags & kRepeatJump)) jump_run_ = 0;
    if (accepted) {
      T_map_live_ = v.T_map_vertex * out.T_vertex_live;
      acquired_ = true;
      dead_reckoned_m_ = 0;
      dead_reckoning_.reset();
      last_covariance_ = out.covariance;
      vertex_ = vertex;
    } else {
      T_map_live_ = T_pred;
      out.T_vertex_live = T_init;
      // the last covariance moved along with the dead-reckoned motion (E-ACC)
      const Eigen::Matrix3d A = dead_reckoning_.T_vertex_current().inverse().adjoint();
      out.covariance = A * last_covariance_ * A.transpose() + dead_reckoning_.covariance();
      if (!(out.flags & kRepeatOffPath)) vertex_ = vertex;
    }
    out.localized = accepted;
    if (out.flags & kRepeatOffPath) out.vertex = -1;
    else out.vertex = vertex, out.ref_time_us = v.time_us;
    out.T_map_live = T_map_live_;
    out.timings.odometry_ms = ms(t0, t1);
    out.timings.total_ms = ms(t0, clock::now());
    return out;
  }

 private:
  // 6. a solution rejected as a jump: true once it is the reacquire_frames-th in a row whose
  // solutions agree with each other through the odometry (within max_jump_m / max_jump_deg)
  bool reacquired(const SE2<double>& T_map_solution, const SE2<double>& T_prev_curr) {
    const SE2<double> d = jump_run_ > 0 ? (last_jump_solution_ * T_prev_curr).inverse() * T_map_solution : SE2<double>();
    const bool agrees = jump_run_ > 0 && d.translation().norm() <= options_.max_jump_m &&
                        std::abs(d.angle()) <= options_.max_jump_deg * M_PI / 180;
    jump_run_ = agrees ? jump_run_ + 1 : 1;
    last_jump_solution_ = T_map_solution;
    return options_.reacquire_frames > 0 && jump_run_ >= options_.reacquire_frames;
  }

  // 4. before the first localization: DRL from the prediction turned by each of the acquisition
  // headings; the converged solution that matches best (R5) wins.
  SE2<double> acquire(const SE2<double>& T_init, LocalizerSummary& best) {
    SE2<double> T_best = T_init;
    bool found = false;
    for (const double deg : options_.acquisition_headings_deg) {
      LocalizerSummary summary;
      const SE2<double> T = localizer_.localize(image_, T_init * SE2<double>(deg * M_PI / 180, Eigen::Vector2d::Zero()), summary);
      if (!found || (summary.converged() && (!best.converged() || summary.last.correlation > best.last.correlation))) {
        T_best = T;
        best = summary;
        found = true;
      }
    }
    return T_best;
  }

  static double ms(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
  }

  const TopometricMap& map_;
  RepeatOptions options_;
  DirectRadarOdometry<Scalar> odometry_;
  DirectLocalizer localizer_;
  LiveImage<Scalar> image_;
  EdgeAccumulator dead_reckoning_;
  SE2<double> T_map_live_;
  // Before the first localization: the rough start, 1 m and 3 deg (1 sigma).
  Eigen::Matrix3d last_covariance_ = Eigen::Vector3d(1.0, 1.0, std::pow(3.0 * M_PI / 180, 2)).asDiagonal();
  int frames_ = 0;
  int vertex_ = -1;
  int submap_vertex_ = -1;
  bool acquired_ = false;
  double dead_reckoned_m_ = 0;
  int jump_run_ = 0;  // step 6
  std::int64_t last_time_us_ = 0;
  bool previous_failed_ = false;
  SE2<double> last_jump_solution_;
};

}  // namespace drtr
