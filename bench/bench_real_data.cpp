// DRO on real scans, one thread: decoding the real files (the Oxford CTS350-X pair, the Boreas-RT
// RAS6 frame, a RADIATE scan), the start on the real Oxford pair (motion recovery included), and
// steady-state frames of drives made of a real scan moved by a known motion.
//
// A real drive longer than two scans is not in the repository, so the steady-state drives are the
// real scan taken as a snapshot of a static world seen from the origin and re-sampled as a radar
// moving through it would have seen it: azimuth n of scan k, at time t = t0 + k T + (t_n - t_0),
// looks from the pose P(t) = exp(t * xi) of a constant twist xi along the row's own azimuth, and
// its bin m (measured range r_m) holds the original image at the world point
//   P(t) * (r (cos a_n, sin a_n)),   r = r_m - s_n beta (cos a_n, sin a_n) . v   (the Doppler shift
// of section 2 on alternating-chirp rows, s_n = +1 up, -1 down), bilinear in (azimuth, range).
// The radiometry, the clutter and the returns' structure are the real frame's; what is not real
// is the parallax a moving radar sees (occlusions do not change). The counters report the mean
// per-frame stage times after the first three frames (decode excluded), the first three frames'
// mean (the start: Doppler or recovery), the worst frame, and the worst frame-to-frame error
// against the known motion.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "drtr/core/se2.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/io/oxford_sequence.hpp"
#include "drtr/io/polar_png.hpp"
#include "drtr/io/radiate_sequence.hpp"
#include "drtr/odometry/direct_radar_odometry.hpp"

namespace {

const std::string kData = DRTR_DATA_DIR;
const std::string kRas6Frame = kData + "/navtech/boreas_rt_ras6_single_frame/test_frame.png";
const std::string kOxfordPair = kData + "/oxford/2019-01-10-14-36-48-pair";
const std::string kRadiate = kData + "/radiate/fog_6_0-first4";

// --- decoding -----------------------------------------------------------------------------------

/// One decode of a real scan per iteration, by `read` (the readers' own decoding, as a run uses it).
template <typename Read>
void decode_each_iteration(benchmark::State& state, Read read) {
  for (auto _ : state) {
    const drtr::ScanImagef scan = read();
    benchmark::DoNotOptimize(scan.intensity.data());
  }
}

void BM_Decode_Ras6Frame(benchmark::State& state) {
  decode_each_iteration(state, [] { return drtr::read_polar_png(kRas6Frame); });
}
BENCHMARK(BM_Decode_Ras6Frame)->Unit(benchmark::kMillisecond);

void BM_Decode_OxfordScan(benchmark::State& state) {
  const auto seq = drtr::OxfordSequence::open(kOxfordPair);
  decode_each_iteration(state, [&] { return seq->read_scan(0); });
}
BENCHMARK(BM_Decode_OxfordScan)->Unit(benchmark::kMillisecond);

void BM_Decode_RadiateScan(benchmark::State& state) {
  const auto seq = drtr::RadiateSequence::open(kRadiate);
  decode_each_iteration(state, [&] { return seq->read_scan(0); });
}
BENCHMARK(BM_Decode_RadiateScan)->Unit(benchmark::kMillisecond);

// --- a real scan moved by a known motion ----------------------------------------------------------

/// The pose at time t [s] of the constant twist (vx, vy, w) from the origin at t = 0.
drtr::SE2d pose_at(const Eigen::Vector3d& twist, double t) { return drtr::SE2d::exp(t * twist); }

/// Scan k of the drive made of `snapshot` (see the header): same rows, encoder counts and chirps,
/// times moved on by k periods, every bin re-sampled from the snapshot.
drtr::ScanImagef moved_scan(const drtr::ScanImagef& snapshot, const Eigen::Vector3d& twist, int k,
                            bool doppler) {
  const drtr::SensorParameters& s = snapshot.sensor;
  const int N = snapshot.azimuths(), M = snapshot.bins();
  const std::int64_t period_us = static_cast<std::int64_t>(std::llround(1e6 / s.rotation_hz));
  drtr::ScanImagef out = snapshot;
  const std::int64_t t0 = snapshot.time_us.front();
  for (int n = 0; n < N; ++n) out.time_us[n] = snapshot.time_us[n] + k * period_us;
  const double beta = doppler ? drtr::DopplerConstants::beta(s.doppler_kappa) : 0.0;
  const double a0 = snapshot.angle[0], da = 2.0 * M_PI / N;
  const auto sample = [&](double a, double r) -> float {  // bilinear in (azimuth row, bin), rows wrap
    double row = (a - a0) / da;
    row -= std::floor(row / N) * N;
    const double bin = s.bin_of_range(r);
    if (bin < 0 || bin > M - 1) return 0.0f;
    const int r0 = static_cast<int>(row) % N, b0 = static_cast<int>(bin);  // row may round to N
    const int r1 = (r0 + 1) % N, b1 = std::min(b0 + 1, M - 1);
    const double fr = row - r0, fb = bin - b0;
    const auto& I = snapshot.intensity;
    return static_cast<float>((1 - fr) * ((1 - fb) * I(r0, b0) + fb * I(r0, b1)) +
                              fr * ((1 - fb) * I(r1, b0) + fb * I(r1, b1)));
  };
  for (int n = 0; n < N; ++n) {
    const double t = 1e-6 * static_cast<double>(out.time_us[n] - t0);
    const drtr::SE2d P = pose_at(twist, t);
    const double a = snapshot.angle[n];
    const Eigen::Vector2d d(std::cos(a), std::sin(a));
    const double chirp = snapshot.up_chirp[n] ? 1.0 : -1.0;
    const double shift = chirp * beta * d.dot(twist.head<2>());
    for (int m = 0; m < M; ++m) {
      const double r = s.range_of_bin(m) - shift;
      const Eigen::Vector2d p = P * Eigen::Vector2d(r * d);
      out.intensity(n, m) = sample(std::atan2(p.y(), p.x()), p.norm());
    }
  }
  return out;
}

struct MovedDrive {
  std::vector<drtr::ScanImagef> scans;
  std::vector<drtr::GyroSample> gyro;
  Eigen::Vector3d twist;
};

MovedDrive moved_drive(const drtr::ScanImagef& snapshot, const Eigen::Vector3d& twist, int frames, bool doppler) {
  MovedDrive d;
  d.twist = twist;
  for (int k = 0; k < frames; ++k) d.scans.push_back(moved_scan(snapshot, twist, k, doppler));
  for (std::int64_t t = d.scans.front().time_us.front() - 50000; t <= d.scans.back().time_us.back() + 50000;
       t += 5000)
    d.gyro.push_back({t, twist[2]});
  return d;
}

/// Runs DRO over the drive once per iteration (a new odometry each time) and reports the stage
/// times and the accuracy as counters.
void run_drive(benchmark::State& state, const MovedDrive& drive, bool gyro) {
  const drtr::SensorParameters& sensor = drive.scans.front().sensor;
  const std::int64_t t0 = drive.scans.front().time_us.front();
  double pre = 0, solve = 0, map = 0, total = 0, start = 0, worst = 0, worst_t = 0, worst_yaw = 0;
  long steady = 0, starts = 0;
  for (auto _ : state) {
    drtr::DirectRadarOdometry<float> dro(sensor);
    drtr::SE2d previous_estimate, previous_truth;
    for (std::size_t k = 0; k < drive.scans.size(); ++k) {
      const drtr::OdometryFrame f = dro.process(drive.scans[k], gyro ? &drive.gyro : nullptr);
      const drtr::SE2d truth = pose_at(drive.twist, 1e-6 * static_cast<double>(f.time_us - t0));
      if (k > 0) {
        const drtr::SE2d e = (previous_truth.inverse() * truth).inverse() *
                             (previous_estimate.inverse() * f.T_first_curr);
        worst_t = std::max(worst_t, e.translation().norm());
        worst_yaw = std::max(worst_yaw, std::abs(e.angle()) * 180.0 / M_PI);
      }
      previous_estimate = f.T_first_curr;
      previous_truth = truth;
      if (k < 3) {
        start += f.timings.total_ms;
        ++starts;
      } else {
        pre += f.timings.preprocess_ms;
        solve += f.timings.solve_ms;
        map += f.timings.map_update_ms;
        total += f.timings.total_ms;
        worst = std::max(worst, f.timings.total_ms);
        ++steady;
      }
    }
  }
  state.counters["frame_ms"] = total / steady;
  state.counters["preprocess_ms"] = pre / steady;
  state.counters["solve_ms"] = solve / steady;
  state.counters["map_update_ms"] = map / steady;
  state.counters["max_frame_ms"] = worst;
  state.counters["first3_ms"] = start / starts;
  state.counters["worst_err_cm"] = 100 * worst_t;
  state.counters["worst_yaw_deg"] = worst_yaw;
}

// The real RAS6 frame driving at 8 m/s and turning at 0.1 rad/s (chirps alternating: the Doppler
// term and the first scan's Doppler velocity), with and without the gyro.
void BM_Dro_Ras6Moved(benchmark::State& state) {
  static const MovedDrive drive =
      moved_drive(drtr::read_polar_png(kRas6Frame), Eigen::Vector3d(8.0, 0.0, 0.1), 24, true);
  run_drive(state, drive, state.range(0) != 0);
}
BENCHMARK(BM_Dro_Ras6Moved)->ArgName("gyro")->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->Iterations(1);

// The real Oxford scan driving at 8 m/s and turning at 0.1 rad/s: no Doppler, no gyro (as the
// dataset), so the start is the motion recovery.
void BM_Dro_OxfordMoved(benchmark::State& state) {
  static const MovedDrive drive = [] {
    const auto seq = drtr::OxfordSequence::open(kOxfordPair);
    return moved_drive(seq->read_scan(0), Eigen::Vector3d(8.0, 0.0, 0.1), 24, false);
  }();
  run_drive(state, drive, false);
}
BENCHMARK(BM_Dro_OxfordMoved)->Unit(benchmark::kMillisecond)->Iterations(1);

// The real Oxford pair as recorded: the first scan (velocity assumed) and the second (motion
// recovery: the global search and the pair alignment), the whole start.
void BM_Dro_OxfordPairStart(benchmark::State& state) {
  const auto seq = drtr::OxfordSequence::open(kOxfordPair);
  const drtr::ScanImagef a = seq->read_scan(0), b = seq->read_scan(1);
  double first = 0, second = 0;
  for (auto _ : state) {
    drtr::DirectRadarOdometry<float> dro(seq->sensor());
    first += dro.process(a).timings.total_ms;
    second += dro.process(b).timings.total_ms;
  }
  state.counters["first_ms"] = first / static_cast<double>(state.iterations());
  state.counters["second_ms"] = second / static_cast<double>(state.iterations());
}
BENCHMARK(BM_Dro_OxfordPairStart)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
