// Tests of the simulator's worlds, routes, vehicle and gyro: sim/world_generator.hpp,
// sim/route.hpp, sim/terrain_attitude.hpp, sim/vehicle_model.hpp, sim/gyro_model.hpp.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numeric>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/sim/gyro_model.hpp"
#include "drtr/sim/route.hpp"
#include "drtr/sim/terrain_attitude.hpp"
#include "drtr/sim/vehicle_model.hpp"
#include "drtr/sim/world.hpp"
#include "drtr/sim/world_generator.hpp"

namespace {

using drtr::SE2d;
using drtr::sim::GyroModelOptions;
using drtr::sim::make_path;
using drtr::sim::make_route_trajectory;
using drtr::sim::make_world;
using drtr::sim::MotionState;
using drtr::sim::Path;
using drtr::sim::RouteTrajectory;
using drtr::sim::RouteVariant;
using drtr::sim::Scatterer;
using drtr::sim::SpeedProfileOptions;
using drtr::sim::Terrain;
using drtr::sim::VehicleCommand;
using drtr::sim::VehicleModel;
using drtr::sim::VehicleModelOptions;
using drtr::sim::Wall;
using drtr::sim::World;
using drtr::sim::WorldKind;
using drtr::sim::WorldOptions;

constexpr double kPi = 3.14159265358979323846;
const WorldKind kKinds[] = {WorldKind::kStructured, WorldKind::kCorridor, WorldKind::kOffroad};

double wrap(double a) { return std::remainder(a, 2.0 * kPi); }

double point_segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                              const Eigen::Vector2d& b) {
  const Eigen::Vector2d e = b - a;
  const double u = std::clamp((p - a).dot(e) / e.squaredNorm(), 0.0, 1.0);
  return (a + u * e - p).norm();
}

void expect_same_world(const World& a, const World& b) {
  EXPECT_EQ(a.kind, b.kind);
  EXPECT_EQ(a.seed, b.seed);
  ASSERT_EQ(a.walls.size(), b.walls.size());
  for (std::size_t i = 0; i < a.walls.size(); ++i) {
    EXPECT_EQ(a.walls[i].a, b.walls[i].a);
    EXPECT_EQ(a.walls[i].b, b.walls[i].b);
    EXPECT_EQ(a.walls[i].reflectivity, b.walls[i].reflectivity);
    EXPECT_EQ(a.walls[i].specular, b.walls[i].specular);
  }
  ASSERT_EQ(a.scatterers.size(), b.scatterers.size());
  for (std::size_t i = 0; i < a.scatterers.size(); ++i) {
    EXPECT_EQ(a.scatterers[i].position, b.scatterers[i].position);
    EXPECT_EQ(a.scatterers[i].rcs, b.scatterers[i].rcs);
    EXPECT_EQ(a.scatterers[i].radius, b.scatterers[i].radius);
    EXPECT_EQ(a.scatterers[i].transmission, b.scatterers[i].transmission);
  }
  ASSERT_EQ(a.terrain.waves.size(), b.terrain.waves.size());
  for (std::size_t i = 0; i < a.terrain.waves.size(); ++i) {
    EXPECT_EQ(a.terrain.waves[i].wavevector, b.terrain.waves[i].wavevector);
    EXPECT_EQ(a.terrain.waves[i].amplitude, b.terrain.waves[i].amplitude);
    EXPECT_EQ(a.terrain.waves[i].phase, b.terrain.waves[i].phase);
  }
  ASSERT_EQ(a.route.size(), b.route.size());
  for (std::size_t i = 0; i < a.route.size(); ++i) EXPECT_EQ(a.route[i], b.route[i]);
  EXPECT_EQ(a.min_corner, b.min_corner);
  EXPECT_EQ(a.max_corner, b.max_corner);
}

// ---------------------------------------------------------------------------------------------
// Worlds

TEST(SimWorld, KindFromString) {
  EXPECT_EQ(drtr::sim::world_kind_from_string("structured"), WorldKind::kStructured);
  EXPECT_EQ(drtr::sim::world_kind_from_string("corridor"), WorldKind::kCorridor);
  EXPECT_EQ(drtr::sim::world_kind_from_string("offroad"), WorldKind::kOffroad);
  try {
    drtr::sim::world_kind_from_string("forest");
    FAIL() << "no exception";
  } catch (const drtr::Error& e) {
    EXPECT_EQ(e.code(), drtr::ErrorCode::kInvalidArgument);
    const std::string what = e.what();
    EXPECT_NE(what.find("forest"), std::string::npos);
    for (const char* k : {"structured", "corridor", "offroad"})
      EXPECT_NE(what.find(k), std::string::npos) << what;
  }
}

TEST(SimWorld, SameSeedSameWorld) {
  for (const WorldKind kind : kKinds) {
    SCOPED_TRACE(drtr::sim::to_string(kind));
    const World a = make_world(kind, 7), b = make_world(kind, 7);
    expect_same_world(a, b);
    EXPECT_EQ(drtr::sim::world_checksum(a), drtr::sim::world_checksum(b));
  }
}

TEST(SimWorld, DifferentSeedsDiffer) {
  for (const WorldKind kind : kKinds) {
    SCOPED_TRACE(drtr::sim::to_string(kind));
    const World a = make_world(kind, 1), b = make_world(kind, 2);
    EXPECT_NE(drtr::sim::world_checksum(a), drtr::sim::world_checksum(b));
    // Not only a different checksum: the objects themselves differ.
    const bool walls_differ = a.walls.size() != b.walls.size() || a.walls[0].a != b.walls[0].a ||
                              a.walls.back().b != b.walls.back().b;
    const bool scatterers_differ = a.scatterers.size() != b.scatterers.size() ||
                                   a.scatterers[0].position != b.scatterers[0].position;
    EXPECT_TRUE(walls_differ || scatterers_differ);
    EXPECT_NE(a.terrain.waves[0].phase, b.terrain.waves[0].phase);
  }
}

TEST(SimWorld, GoldenChecksum) {
  // Pinned: any change of the generators, or a platform whose arithmetic differs, changes these
  // numbers. Update them only for an intended change of the worlds (and say so in the commit).
  EXPECT_EQ(drtr::sim::world_checksum(make_world(WorldKind::kStructured, 1)),
            16192142947725070055ULL);
  EXPECT_EQ(drtr::sim::world_checksum(make_world(WorldKind::kCorridor, 1)),
            3579047313455076043ULL);
  EXPECT_EQ(drtr::sim::world_checksum(make_world(WorldKind::kOffroad, 1)),
            5984132164309313467ULL);
}

TEST(SimWorld, ChecksumSeesEveryKindOfField) {
  const World base = make_world(WorldKind::kStructured, 3);
  const std::uint64_t h = drtr::sim::world_checksum(base);
  World w = base;
  w.walls[5].specular = !w.walls[5].specular;
  EXPECT_NE(drtr::sim::world_checksum(w), h);
  w = base;
  w.scatterers[3].transmission += 1e-5;
  EXPECT_NE(drtr::sim::world_checksum(w), h);
  w = base;
  w.terrain.waves[0].amplitude += 1e-5;
  EXPECT_NE(drtr::sim::world_checksum(w), h);
  w = base;
  w.route[1].x() += 1e-5;
  EXPECT_NE(drtr::sim::world_checksum(w), h);
}

TEST(SimWorld, BoundingBoxHoldsEverything) {
  for (const WorldKind kind : kKinds) {
    const World w = make_world(kind, 4);
    const auto inside = [&w](const Eigen::Vector2d& p) {
      return (p.array() >= w.min_corner.array() - 1e-12).all() &&
             (p.array() <= w.max_corner.array() + 1e-12).all();
    };
    for (const Wall& x : w.walls) EXPECT_TRUE(inside(x.a) && inside(x.b));
    for (const Scatterer& s : w.scatterers) EXPECT_TRUE(inside(s.position));
    for (const Eigen::Vector2d& p : w.route) EXPECT_TRUE(inside(p));
    EXPECT_GT((w.max_corner - w.min_corner).minCoeff(), 20.0);
  }
}

TEST(SimWorld, RouteKeepsClearOfEverything) {
  for (const WorldKind kind : kKinds)
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      SCOPED_TRACE(std::string(drtr::sim::to_string(kind)) + " seed " + std::to_string(seed));
      const World w = make_world(kind, seed);
      const Path path = make_path(w);
      EXPECT_GE(path.length(), 400.0);
      EXPECT_LE(path.length(), 600.0);
      double nearest = 1e9;
      for (const Scatterer& s : w.scatterers)
        nearest = std::min(nearest, path.distance_to(s.position) - s.radius);
      EXPECT_GE(nearest, 2.5);
      // Walls: brute force over every path sample (independent of the generator's search).
      double nearest_wall = 1e9;
      for (const Wall& x : w.walls)
        for (const auto& p : path.samples())
          nearest_wall = std::min(nearest_wall, point_segment_distance(p.position, x.a, x.b));
      EXPECT_GE(nearest_wall, 2.5);
      // ... and the route is not simply far from everything.
      EXPECT_LT(std::min(nearest, nearest_wall), 6.0);
    }
}

TEST(SimWorld, ClearanceOptionIsHonoured) {
  WorldOptions o;
  o.clearance = 4.0;
  const World w = make_world(WorldKind::kOffroad, 5, o);
  const Path path = make_path(w, o.path);
  for (const Scatterer& s : w.scatterers) ASSERT_GE(path.distance_to(s.position) - s.radius, 4.0);
}

TEST(SimWorld, StructuredHasBuildingsCarsPolesAndTurns) {
  const World w = make_world(WorldKind::kStructured, 1);
  ASSERT_EQ(w.walls.size() % 4, 0u);  // every object is a closed 4-wall rectangle
  int cars = 0, buildings = 0, specular = 0;
  for (std::size_t i = 0; i < w.walls.size(); i += 4) {
    const double l0 = (w.walls[i].b - w.walls[i].a).norm();
    const double l1 = (w.walls[i + 1].b - w.walls[i + 1].a).norm();
    EXPECT_LT((w.walls[i + 3].b - w.walls[i].a).norm(), 1e-9);  // closed
    const double lo = std::min(l0, l1), hi = std::max(l0, l1);
    if (hi >= 4.2 && hi <= 4.9 && lo >= 1.7 && lo <= 1.9)
      ++cars;
    else if (lo >= 4.0)
      ++buildings;
  }
  for (const Wall& x : w.walls) specular += x.specular ? 1 : 0;
  int poles = 0, trees = 0;
  for (const Scatterer& s : w.scatterers) {
    if (s.transmission == 0.0 && s.radius >= 0.1 && s.radius <= 0.3) ++poles;
    if (s.transmission >= 0.5 && s.transmission <= 0.9) ++trees;
  }
  EXPECT_GE(buildings, 30);
  EXPECT_GE(cars, 20);
  EXPECT_GE(specular, 20);
  EXPECT_LT(specular, static_cast<int>(w.walls.size()) / 2);
  EXPECT_GE(poles, 30);
  EXPECT_GE(trees, 3);
  double refl_min = 1e9, refl_max = 0;
  for (const Wall& x : w.walls) {
    refl_min = std::min(refl_min, x.reflectivity);
    refl_max = std::max(refl_max, x.reflectivity);
  }
  EXPECT_GT(refl_max / refl_min, 3.0);  // varied materials
  // At least two turns of ~90 deg along the route.
  const Path path = make_path(w);
  int turns = 0;
  for (double s = 0; s + 30 < path.length(); s += 30) {
    if (std::abs(wrap(path.heading_at(s + 30) - path.heading_at(s))) > 1.2) {
      ++turns;
      s += 30;
    }
  }
  EXPECT_GE(turns, 2);
  // Gaps between buildings: rays across the street from the route partly hit a facade within
  // 40 m and partly pass through gaps.
  int hits = 0, rays = 0;
  for (double s = 20; s < path.length() - 20; s += 3) {
    const drtr::sim::PathSample p = path.at(s);
    for (const double side : {-1.0, 1.0}) {
      ++rays;
      if (drtr::sim::cast_ray(w.walls, p.position, side * Path::right_normal_of(p.heading), 40.0))
        ++hits;
    }
  }
  EXPECT_GT(hits, rays / 2);
  EXPECT_LT(hits, rays * 19 / 20);
}

TEST(SimWorld, CorridorIsLongParallelWallsWithLittleElse) {
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    SCOPED_TRACE(seed);
    const World w = make_world(WorldKind::kCorridor, seed);
    const Path path = make_path(w);
    const double approach = WorldOptions{}.corridor_approach_length;
    // Inside: rays to both sides hit walls whose separation is constant and in [8, 12] m, for
    // several hundred metres.
    std::vector<double> widths;
    for (double s = approach + 10.0; s < path.length() - 5.0; s += 5.0) {
      const drtr::sim::PathSample p = path.at(s);
      const Eigen::Vector2d n = Path::right_normal_of(p.heading);
      const auto right = drtr::sim::cast_ray(w.walls, p.position, n, 20.0);
      const auto left = drtr::sim::cast_ray(w.walls, p.position, -n, 20.0);
      ASSERT_TRUE(right && left) << "s = " << s;
      widths.push_back(right->range + left->range);
      EXPECT_NEAR(right->range, left->range, 0.1);  // driving on the centre line
      EXPECT_GT(right->incidence_cos, 0.999);        // walls parallel to the route
    }
    ASSERT_GE(widths.size(), 80u);  // >= 400 m of corridor
    const double mean = std::accumulate(widths.begin(), widths.end(), 0.0) / widths.size();
    EXPECT_GE(mean, 8.0);
    EXPECT_LE(mean, 12.0);
    for (const double x : widths) EXPECT_NEAR(x, mean, 0.02);
    // Little else: few scatterers within the corridor, more around the start.
    int inside = 0, open_area = 0;
    for (const Scatterer& s : w.scatterers) {
      const double sn = path.nearest_arclength(s.position);
      if (sn > approach + 5.0 && path.distance_to(s.position) < 10.0) ++inside;
      if (sn < approach) ++open_area;
    }
    EXPECT_LE(inside, static_cast<int>(path.length() / 50.0));
    EXPECT_GE(open_area, 3);
    int open_area_walls = 0;  // the corridor's walls start at its entrance, x = 0
    for (const Wall& x : w.walls)
      if (x.a.x() < -1.0 && x.b.x() < -1.0) ++open_area_walls;
    EXPECT_GE(open_area_walls, 4);  // a building or a car in the open area
  }
}

TEST(SimWorld, OffroadIsFoliageTreesAndUnevenTerrain) {
  const World w = make_world(WorldKind::kOffroad, 1);
  int weak = 0, trees = 0;
  for (const Scatterer& s : w.scatterers) {
    if (s.rcs < 0.05 && s.transmission >= 0.9 && s.transmission <= 0.97) ++weak;
    if (s.radius >= 0.2 && s.radius <= 0.5 && std::abs(s.transmission - 0.3) <= 0.06 &&
        s.rcs >= 0.5)
      ++trees;
  }
  EXPECT_GE(weak, 2000);
  EXPECT_GE(weak, static_cast<int>(0.9 * w.scatterers.size()));
  EXPECT_GE(trees, 5);
  EXPECT_LE(trees, 200);
  EXPECT_LE(w.walls.size(), 8u);  // one small shed at most
  ASSERT_GE(w.terrain.waves.size(), 2u);
  for (const auto& wave : w.terrain.waves) {
    EXPECT_GE(wave.amplitude, 0.2);
    EXPECT_LE(wave.amplitude, 1.0);
    const double lambda = 2 * kPi / wave.wavevector.norm();
    EXPECT_GE(lambda, 15.0);
    EXPECT_LE(lambda, 60.0);
  }
  // Pitch and roll along the drive reach a few degrees.
  const RouteTrajectory traj = make_route_trajectory(w, 0, SpeedProfileOptions::ras3_offroad());
  double max_tilt = 0, sum2 = 0;
  int n = 0;
  for (std::int64_t t = traj.start_us(); t <= traj.end_us(); t += 500000) {
    const MotionState s = traj.state_at(t);
    max_tilt = std::max({max_tilt, std::abs(s.pitch), std::abs(s.roll)});
    sum2 += s.pitch * s.pitch + s.roll * s.roll;
    ++n;
  }
  EXPECT_GT(max_tilt, 2.0 * kPi / 180);
  EXPECT_LT(max_tilt, 12.0 * kPi / 180);
  EXPECT_GT(std::sqrt(sum2 / (2 * n)), 0.7 * kPi / 180);
  // A winding trail: the heading changes by tens of degrees, both ways.
  const Path& path = traj.path();
  double left = 0, right = 0;
  for (const auto& p : path.samples()) {
    left = std::min(left, p.heading - path.samples()[0].heading);
    right = std::max(right, p.heading - path.samples()[0].heading);
  }
  EXPECT_GT(right - left, 1.0);
}

TEST(SimWorld, OptionsChangeTheWorld) {
  WorldOptions dense;
  dense.density = 2.0;
  EXPECT_GT(make_world(WorldKind::kOffroad, 1, dense).scatterers.size(),
            1.6 * make_world(WorldKind::kOffroad, 1).scatterers.size());
  WorldOptions longer;
  longer.route_length = 1000;
  EXPECT_GT(make_path(make_world(WorldKind::kCorridor, 1, longer)).length(), 950.0);
  WorldOptions flat;
  flat.terrain_scale = 0;
  for (const auto& wave : make_world(WorldKind::kOffroad, 1, flat).terrain.waves)
    EXPECT_EQ(wave.amplitude, 0.0);
  WorldOptions bad;
  bad.route_length = 10;
  EXPECT_THROW(make_world(WorldKind::kStructured, 1, bad), drtr::Error);
}

// ---------------------------------------------------------------------------------------------
// Path

TEST(SimPath, HeadingAndCurvatureMatchFiniteDifferences) {
  const World w = make_world(WorldKind::kStructured, 2);
  const Path path = make_path(w);
  const double d = 1e-3;
  double max_kappa = 0;
  for (double s = d; s < path.length() - d; s += 0.37) {
    const drtr::sim::PathSample p = path.at(s);
    const Eigen::Vector2d dp = (path.point_at(s + d) - path.point_at(s - d)) / (2 * d);
    EXPECT_NEAR(dp.x(), std::cos(p.heading), 1e-6) << s;
    EXPECT_NEAR(dp.y(), std::sin(p.heading), 1e-6) << s;
    EXPECT_NEAR((path.heading_at(s + d) - path.heading_at(s - d)) / (2 * d), p.curvature, 1e-6);
    max_kappa = std::max(max_kappa, std::abs(p.curvature));
  }
  EXPECT_LE(max_kappa, 1.0 / 10.0 + 1e-9);  // never tighter than the turn radius
  EXPECT_GT(max_kappa, 0.05);
  // Curvature is continuous (ramps, no steps).
  for (std::size_t i = 1; i < path.samples().size(); ++i)
    ASSERT_LT(std::abs(path.samples()[i].curvature - path.samples()[i - 1].curvature), 0.005);
}

TEST(SimPath, CornerTurnsByTheWaypointAngleAndRejoinsTheLine) {
  // A right turn (heading +x to +y in W: clockwise from above).
  const Path path({{0, 0}, {50, 0}, {50, 50}});
  EXPECT_NEAR(path.heading_at(0), 0.0, 1e-12);
  EXPECT_NEAR(path.heading_at(path.length()), kPi / 2, 1e-4);
  EXPECT_GT(path.curvature_at(50 - 10 + 7.85), 0.09);  // mid-arc, positive: a right turn
  EXPECT_NEAR(path.point_at(path.length()).x(), 50.0, 1e-4);  // back on the second leg
  EXPECT_NEAR(path.point_at(path.length()).y(), 50.0, 1e-4);
  // Radius-10 arc with spiral transitions: a little shorter than the plain rounded corner
  // (2 * 40 + 10 * pi / 2), much shorter than the polyline (100).
  EXPECT_LT(path.length(), 80 + 5 * kPi);
  EXPECT_GT(path.length(), 80 + 5 * kPi - 0.3);
  EXPECT_NEAR(path.point_at(20).y(), 0.0, 1e-12);  // straight part untouched
}

TEST(SimPath, NearestArclengthFindsTheFoot) {
  const World w = make_world(WorldKind::kOffroad, 3);
  const Path path = make_path(w);
  for (double s = 1; s < path.length() - 1; s += 7.3) {
    for (const double d : {-2.0, -0.3, 0.0, 0.7, 2.0}) {
      const Eigen::Vector2d q = path.point_at(s) + d * path.normal_at(s);
      EXPECT_NEAR(path.nearest_arclength(q), s, 2e-4) << s << " " << d;
      EXPECT_NEAR(path.distance_to(q), std::abs(d), 1e-6);
    }
  }
}

TEST(SimPath, RejectsBadWaypoints) {
  EXPECT_THROW(Path({{0, 0}}), drtr::Error);
  EXPECT_THROW(Path({{0, 0}, {0, 0}, {1, 0}}), drtr::Error);
  EXPECT_THROW(Path({{0, 0}, {10, 0}, {0, 0.01}}), drtr::Error);  // U-turn
}

// ---------------------------------------------------------------------------------------------
// Speed profile and trajectory

TEST(SimRoute, StationaryStartThenBoundedMotionThenStop) {
  const World w = make_world(WorldKind::kStructured, 1);
  const SpeedProfileOptions opt;
  const std::int64_t t0 = 1'600'000'000'000'000;
  const RouteTrajectory traj = make_route_trajectory(w, t0, opt);
  EXPECT_EQ(traj.start_us(), t0);
  EXPECT_EQ(traj.drive_start_us(), t0 + 3'000'000);
  const MotionState first = traj.state_at(t0);
  for (std::int64_t t = t0; t <= t0 + 3'000'000; t += 100'000) {
    const MotionState s = traj.state_at(t);
    EXPECT_EQ(s.time_us, t);
    EXPECT_TRUE(s.T_world_radar.isApprox(first.T_world_radar, 1e-12));
    EXPECT_EQ(s.velocity_radar.norm(), 0.0);
    EXPECT_EQ(s.yaw_rate, 0.0);
  }
  EXPECT_GT(traj.state_at(t0 + 4'000'000).velocity_radar.x(), 0.3);
  // Bounds, sampled every 10 ms.
  double v_max = 0, prev_v = 0, a_max = 0, a_min = 0, lat_max = 0;
  const std::int64_t dt = 10'000;
  for (std::int64_t t = t0; t <= traj.end_us(); t += dt) {
    const MotionState s = traj.state_at(t);
    const double v = s.velocity_radar.x();
    v_max = std::max(v_max, v);
    if (t > t0) {
      const double a = (v - prev_v) / 1e-2;
      a_max = std::max(a_max, a);
      a_min = std::min(a_min, a);
    }
    lat_max = std::max(lat_max, std::abs(v * s.yaw_rate));
    prev_v = v;
  }
  EXPECT_LE(v_max, opt.max_speed + 1e-9);
  EXPECT_GT(v_max, 0.9 * opt.max_speed);  // straight blocks are long enough to reach it
  EXPECT_LE(a_max, opt.max_accel + 1e-6);
  EXPECT_GT(a_max, 0.9 * opt.max_accel);
  EXPECT_GE(a_min, -opt.max_decel - 1e-6);
  EXPECT_LE(lat_max, opt.max_lateral_accel * 1.01);
  EXPECT_GT(lat_max, 0.8 * opt.max_lateral_accel);  // the corners bind
  // Stops at the end of the path and stays there.
  const MotionState last = traj.state_at(traj.end_us());
  EXPECT_EQ(last.velocity_radar.norm(), 0.0);
  EXPECT_LT((last.T_world_radar.translation() - traj.path().point_at(traj.path().length())).norm(),
            1e-9);
  EXPECT_EQ(traj.end_us() - traj.drive_end_us(), 1'000'000);
  const MotionState after = traj.state_at(traj.end_us() + 60'000'000);
  EXPECT_TRUE(after.T_world_radar.isApprox(last.T_world_radar, 1e-12));
  EXPECT_TRUE(traj.state_at(t0 - 5'000'000).T_world_radar.isApprox(first.T_world_radar, 1e-12));
  // The duration is about right: length / mean speed, with the speed limit between.
  EXPECT_GT(traj.duration(), traj.path().length() / opt.max_speed + 4.0);
  EXPECT_LT(traj.duration(), traj.path().length() / 3.0);
}

TEST(SimRoute, Ras3OffroadPresetDrivesSlowly) {
  const World w = make_world(WorldKind::kOffroad, 2);
  const SpeedProfileOptions opt = SpeedProfileOptions::ras3_offroad();
  EXPECT_GE(opt.max_speed, 1.0);
  EXPECT_LE(opt.max_speed, 2.0);
  const RouteTrajectory traj = make_route_trajectory(w, 0, opt);
  double v_max = 0;
  for (std::int64_t t = 0; t <= traj.end_us(); t += 100'000)
    v_max = std::max(v_max, traj.state_at(t).velocity_radar.x());
  EXPECT_LE(v_max, opt.max_speed + 1e-9);
  EXPECT_GT(v_max, 0.9 * opt.max_speed);
}

// Signed distance of a displaced drive from the nominal path: positive to the right.
double signed_offset(const Path& path, const Eigen::Vector2d& q) {
  const double s = path.nearest_arclength(q);
  return (q - path.point_at(s)).dot(path.normal_at(s));
}

TEST(SimRoute, LateralOffsetIsMeasuredByTheNearestDistance) {
  const World w = make_world(WorldKind::kStructured, 1);
  for (const double offset : {1.0, -0.5}) {
    SCOPED_TRACE(offset);
    RouteVariant v;
    v.lateral_offset_m = offset;
    const RouteTrajectory traj = make_route_trajectory(w, 0, {}, v);
    for (std::int64_t t = traj.drive_start_us(); t <= traj.drive_end_us(); t += 250'000) {
      const MotionState s = traj.state_at(t);
      EXPECT_NEAR(signed_offset(traj.path(), s.T_world_radar.translation()), offset, 0.01);
    }
  }
  // Positive = to the right = the radar's +y: at the start, the offset drive is displaced along
  // the radar y axis of the teach pose.
  RouteVariant v;
  v.lateral_offset_m = 1.0;
  const MotionState teach = make_route_trajectory(w, 0).state_at(0);
  const MotionState repeat = make_route_trajectory(w, 0, {}, v).state_at(0);
  const Eigen::Vector2d in_teach = teach.T_world_radar.inverse() * repeat.T_world_radar.translation();
  EXPECT_NEAR(in_teach.x(), 0.0, 1e-9);
  EXPECT_NEAR(in_teach.y(), 1.0, 1e-9);
}

TEST(SimRoute, OscillationReachesItsAmplitudeAtItsPeriod) {
  const World w = make_world(WorldKind::kCorridor, 1);
  RouteVariant v;
  v.oscillation_amplitude_m = 0.5;
  v.oscillation_period_m = 20.0;
  const RouteTrajectory traj = make_route_trajectory(w, 0, {}, v);
  double lo = 1e9, hi = -1e9;
  std::vector<double> crossings;
  double prev = 0, prev_s = 0;
  bool first = true;
  for (std::int64_t t = traj.drive_start_us(); t <= traj.drive_end_us(); t += 20'000) {
    const Eigen::Vector2d q = traj.state_at(t).T_world_radar.translation();
    const double o = signed_offset(traj.path(), q);
    const double s = traj.arclength_at(t);
    lo = std::min(lo, o);
    hi = std::max(hi, o);
    if (!first && prev < 0 && o >= 0) crossings.push_back(prev_s + (s - prev_s) * prev / (prev - o));
    prev = o;
    prev_s = s;
    first = false;
  }
  EXPECT_NEAR(hi, 0.5, 0.01);
  EXPECT_NEAR(lo, -0.5, 0.01);
  ASSERT_GE(crossings.size(), 10u);
  for (std::size_t i = 1; i < crossings.size(); ++i)
    EXPECT_NEAR(crossings[i] - crossings[i - 1], 20.0, 0.1);
}

TEST(SimRoute, VelocityAndYawRateMatchFiniteDifferencesOfThePose) {
  const World w = make_world(WorldKind::kStructured, 3);
  RouteVariant offset, wiggle, both;
  offset.lateral_offset_m = 1.5;
  wiggle.oscillation_amplitude_m = 0.8;
  wiggle.oscillation_period_m = 25;
  both.lateral_offset_m = -1.0;
  both.oscillation_amplitude_m = 0.4;
  for (const RouteVariant& v : {RouteVariant{}, offset, wiggle, both}) {
    SCOPED_TRACE(v.lateral_offset_m + 10 * v.oscillation_amplitude_m);
    const RouteTrajectory traj = make_route_trajectory(w, 0, {}, v);
    const drtr::sim::MotionFunction f = traj.motion_function();
    const std::int64_t dt = 1000;  // 1 ms
    double max_yaw = 0;
    for (std::int64_t t = traj.drive_start_us() + 5000; t < traj.drive_end_us() - 5000;
         t += 97'001) {
      const MotionState a = f(t - dt), b = f(t + dt), s = f(t);
      // Central differences of the pose against the mean of the reported rates over the same
      // 2 ms (trapezoid on 20 sub-intervals), which also holds across the small yaw-rate steps
      // of an offset + oscillation drive (see route.hpp).
      Eigen::Vector2d mean_vel_world = Eigen::Vector2d::Zero();
      double mean_yaw = 0;
      for (int k = 0; k <= 20; ++k) {
        const MotionState m = f(t - dt + k * dt / 10);
        const double weight = (k == 0 || k == 20) ? 0.5 / 20 : 1.0 / 20;
        mean_vel_world += weight * (m.T_world_radar.rotation_matrix() * m.velocity_radar);
        mean_yaw += weight * m.yaw_rate;
      }
      const Eigen::Vector2d vel_world =
          (b.T_world_radar.translation() - a.T_world_radar.translation()) / (2e-6 * dt);
      const Eigen::Matrix2d Rt = s.T_world_radar.rotation_matrix().transpose();
      const Eigen::Vector2d vel_radar = Rt * vel_world, mean_vel_radar = Rt * mean_vel_world;
      EXPECT_NEAR(vel_radar.x(), mean_vel_radar.x(), 1e-4) << t;
      EXPECT_NEAR(vel_radar.y(), mean_vel_radar.y(), 1e-4) << t;
      EXPECT_NEAR(vel_radar.x(), s.velocity_radar.x(), 2e-3) << t;  // and the rate at t itself
      EXPECT_NEAR(vel_radar.y(), s.velocity_radar.y(), 2e-3) << t;
      EXPECT_EQ(s.velocity_radar.y(), 0.0);  // no side slip on the route
      const double yaw = wrap(b.T_world_radar.angle() - a.T_world_radar.angle()) / (2e-6 * dt);
      EXPECT_NEAR(yaw, mean_yaw, 1e-4) << t;
      EXPECT_NEAR(yaw, s.yaw_rate, 5e-3) << t;
      max_yaw = std::max(max_yaw, std::abs(s.yaw_rate));
      // motion_function and state_at agree.
      EXPECT_TRUE(traj.state_at(t).T_world_radar.isApprox(s.T_world_radar, 0));
    }
    EXPECT_GT(max_yaw, 0.1);  // the test saw turns
  }
}

TEST(SimRoute, TooLargeOffsetIsRejected) {
  const Path path({{0, 0}, {50, 0}, {50, 50}});
  RouteVariant v;
  v.lateral_offset_m = 9.0;  // inside of a 10 m radius right turn
  EXPECT_THROW(RouteTrajectory(path, Terrain{}, 0, {}, v), drtr::Error);
  v.lateral_offset_m = -9.0;  // outside is fine
  EXPECT_NO_THROW(RouteTrajectory(path, Terrain{}, 0, {}, v));
}

TEST(SimTerrain, PitchAndRollSigns) {
  Terrain t;  // h = 0.1 sin(k x) near x = 0 rises 0.1 m/m to the east
  Terrain::Wave wave;
  wave.wavevector = Eigen::Vector2d(1e-3, 0);
  wave.amplitude = 100;
  t.waves.push_back(wave);
  const Eigen::Vector2d p(0, 0);
  auto a = drtr::sim::terrain_attitude(t, p, 0.0);  // facing east: uphill
  EXPECT_NEAR(a.pitch, std::atan(0.1), 1e-6);
  EXPECT_NEAR(a.roll, 0.0, 1e-9);
  a = drtr::sim::terrain_attitude(t, p, kPi);  // facing west: downhill
  EXPECT_NEAR(a.pitch, -std::atan(0.1), 1e-6);
  a = drtr::sim::terrain_attitude(t, p, kPi / 2);  // facing south (+y in W): west is on the right
  EXPECT_NEAR(a.pitch, 0.0, 1e-9);
  EXPECT_NEAR(a.roll, std::atan(0.1), 1e-6);  // ground falls to the right: right side down
  EXPECT_NEAR(a.ground_height, 0.0, 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Vehicle model

TEST(SimVehicle, DrivesStraight) {
  const SE2d start = SE2d::from_xytheta(3, -4, 0.7);
  VehicleModel car(start, 1000);
  for (int k = 0; k < 100; ++k) car.step({2.0, 0.0}, 0.1);
  EXPECT_EQ(car.time_us(), 1000 + 10'000'000);
  const MotionState s = car.state();
  EXPECT_NEAR((s.T_world_radar.translation() - (start.translation() + 20.0 * Path::tangent_of(0.7))).norm(),
              0.0, 1e-9);
  EXPECT_NEAR(s.T_world_radar.angle(), 0.7, 1e-12);
  EXPECT_EQ(s.velocity_radar, Eigen::Vector2d(2.0, 0.0));
  EXPECT_EQ(s.yaw_rate, 0.0);
}

TEST(SimVehicle, FirstOrderLagOnAYawRateStep) {
  VehicleModelOptions o;
  o.yaw_rate_time_constant = 0.3;
  VehicleModel car(SE2d(), 0, {}, o);
  const double w = 0.5, tau = 0.3;
  for (int k = 0; k < 20; ++k) car.step({1.0, w}, 0.1);
  for (std::int64_t t = 0; t <= 2'000'000; t += 50'000) {
    const double ts = 1e-6 * t;
    const MotionState s = car.state_at(t);
    EXPECT_NEAR(s.yaw_rate, w * (1 - std::exp(-ts / tau)), 1e-9) << t;
    EXPECT_NEAR(s.T_world_radar.angle(), w * (ts - tau * (1 - std::exp(-ts / tau))), 1e-7) << t;
  }
  // 63 % after one time constant.
  EXPECT_NEAR(car.state_at(300'000).yaw_rate / w, 1 - std::exp(-1.0), 1e-9);
}

TEST(SimVehicle, DiscreteBlendOfAlgorithmsSection5) {
  VehicleModelOptions o;
  o.yaw_rate_lag = drtr::sim::YawRateLag::kDiscreteBlend;
  VehicleModel car(SE2d(), 0, {}, o);
  car.step({1.0, 0.5}, 0.1);
  EXPECT_NEAR(car.state().yaw_rate, 0.6 * 0.5, 1e-12);  // 0.4 * 0 + 0.6 * 0.5
  car.step({1.0, 0.5}, 0.1);
  EXPECT_NEAR(car.state().yaw_rate, 0.5, 1e-12);
  car.step({1.0, -0.5}, 0.1);
  EXPECT_NEAR(car.state().yaw_rate, 0.4 * 0.5 - 0.6 * 0.5, 1e-12);
  EXPECT_NEAR(car.state().T_world_radar.angle(), 0.1 * (0.3 + 0.5 - 0.1), 1e-9);
}

TEST(SimVehicle, HistoryInterpolationFollowsTheCircle) {
  VehicleModelOptions o;
  o.yaw_rate_lag = drtr::sim::YawRateLag::kDiscreteBlend;
  o.blend_previous = 0.0;  // constant yaw rate from the first step: an exact circle
  VehicleModel car(SE2d(), 0, {}, o);
  const drtr::sim::MotionFunction f = car.motion_function();  // taken before driving
  const double v = 3.0, w = 0.2, r = v / w;
  for (int k = 0; k < 50; ++k) car.step({v, w}, 0.1);
  // Centre of a right turn starting at the origin heading +x: (0, r) in W.
  for (std::int64_t t = 1; t <= 5'000'000; t += 1'237) {
    const MotionState s = f(t);
    const double ts = 1e-6 * t;
    EXPECT_NEAR((s.T_world_radar.translation() - Eigen::Vector2d(0, r)).norm(), r, 1e-6) << t;
    EXPECT_NEAR(s.T_world_radar.angle(), w * ts, 1e-9);
    EXPECT_NEAR(s.velocity_radar.x(), v, 1e-12);
    EXPECT_NEAR(s.yaw_rate, w, 1e-12);
  }
  // Beyond the driven interval: the latest (or first) state.
  EXPECT_TRUE(f(9'000'000).T_world_radar.isApprox(car.state().T_world_radar, 1e-12));
  EXPECT_TRUE(f(-5).T_world_radar.isApprox(SE2d(), 1e-12));
  // The function survives moving the model.
  VehicleModel moved = std::move(car);
  moved.step({v, w}, 0.1);
  EXPECT_EQ(f(5'100'000).T_world_radar.angle(), moved.state().T_world_radar.angle());
}

TEST(SimVehicle, InterpolatedVelocityMatchesFiniteDifferences) {
  VehicleModelOptions o;
  o.slip_gain = 0.05;
  o.speed_time_constant = 0.5;
  VehicleModel car(SE2d::from_xytheta(1, 2, -0.3), 0, {}, o);
  for (int k = 0; k < 40; ++k) car.step({1.0 + 0.1 * k, 0.4 * std::sin(0.3 * k)}, 0.1);
  const drtr::sim::MotionFunction f = car.motion_function();
  const std::int64_t dt = 500;
  for (std::int64_t t = 10'000; t < 3'990'000; t += 13'331) {
    const MotionState a = f(t - dt), b = f(t + dt), s = f(t);
    const Eigen::Vector2d vel = s.T_world_radar.rotation_matrix().transpose() *
                                (b.T_world_radar.translation() - a.T_world_radar.translation()) /
                                (2e-6 * dt);
    EXPECT_NEAR(vel.x(), s.velocity_radar.x(), 5e-3) << t;
    EXPECT_NEAR(vel.y(), s.velocity_radar.y(), 5e-3) << t;
    EXPECT_NEAR(wrap(b.T_world_radar.angle() - a.T_world_radar.angle()) / (2e-6 * dt), s.yaw_rate,
                5e-3);
  }
}

TEST(SimVehicle, SlipLimitsAndNoise) {
  VehicleModelOptions o;
  o.slip_gain = 0.1;
  o.max_speed = 5;
  o.max_yaw_rate = 0.5;
  VehicleModel car(SE2d(), 0, {}, o);
  for (int k = 0; k < 30; ++k) car.step({100.0, 3.0}, 0.1);  // clamped
  const MotionState s = car.state();
  EXPECT_EQ(s.velocity_radar.x(), 5.0);
  EXPECT_NEAR(s.yaw_rate, 0.5, 1e-4);
  EXPECT_NEAR(s.velocity_radar.y(), -0.1 * 5.0 * s.yaw_rate, 1e-12);  // outward: left in a right turn
  EXPECT_LT(s.velocity_radar.y(), 0.0);

  VehicleModelOptions noisy;
  noisy.speed_noise_std = 0.1;
  noisy.yaw_rate_noise_std = 0.02;
  noisy.seed = 42;
  VehicleModel a(SE2d(), 0, {}, noisy), b(SE2d(), 0, {}, noisy);
  noisy.seed = 43;
  VehicleModel c(SE2d(), 0, {}, noisy);
  double sum = 0, sum2 = 0;
  const int n = 4000;
  for (int k = 0; k < n; ++k) {
    a.step({2.0, 0.0}, 0.05);
    b.step({2.0, 0.0}, 0.05);
    c.step({2.0, 0.0}, 0.05);
    const double e = a.last_command().speed - 2.0;
    sum += e;
    sum2 += e * e;
  }
  EXPECT_EQ(a.state().T_world_radar.translation(), b.state().T_world_radar.translation());
  EXPECT_NE(a.state().T_world_radar.translation(), c.state().T_world_radar.translation());
  EXPECT_NEAR(sum / n, 0.0, 4 * 0.1 / std::sqrt(n));
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.1, 0.01);
}

TEST(SimVehicle, TerrainGivesPitchAndRoll) {
  const World w = make_world(WorldKind::kOffroad, 1);
  VehicleModel car(SE2d(0.3, w.route.front()), 0, w.terrain);
  car.step({1.0, 0.1}, 1.0);
  const MotionState s = car.state();
  const auto a = drtr::sim::terrain_attitude(w.terrain, s.T_world_radar.translation(),
                                             s.T_world_radar.angle());
  EXPECT_EQ(s.pitch, a.pitch);
  EXPECT_EQ(s.roll, a.roll);
  EXPECT_EQ(s.ground_height, a.ground_height);
  EXPECT_NE(s.pitch, 0.0);
}

// ---------------------------------------------------------------------------------------------
// Gyro

TEST(SimGyro, RateBiasAndNoise) {
  const auto still = [](std::int64_t t) {
    MotionState s;
    s.time_us = t;
    return s;
  };
  GyroModelOptions o;
  o.seed = 9;
  const std::int64_t t0 = 1'000'000'000, t1 = t0 + 100'000'000;  // 100 s
  const auto g = drtr::sim::simulate_gyro(still, t0, t1, o);
  ASSERT_EQ(g.size(), 20001u);
  for (std::size_t k = 0; k < g.size(); ++k) ASSERT_EQ(g[k].time_us, t0 + 5000 * static_cast<std::int64_t>(k));
  double sum = 0, sum2 = 0;
  for (const auto& s : g) sum += s.yaw_rate;
  const double mean = sum / g.size();
  for (const auto& s : g) sum2 += (s.yaw_rate - mean) * (s.yaw_rate - mean);
  const double sd = std::sqrt(sum2 / (g.size() - 1));
  EXPECT_NEAR(o.noise_std(), 1e-4 * std::sqrt(200.0), 1e-15);
  EXPECT_NEAR(mean, 0.002, 4 * o.noise_std() / std::sqrt(g.size()));
  EXPECT_NEAR(sd, o.noise_std(), 0.03 * o.noise_std());
  // Same seed, same samples; another seed, others.
  const auto again = drtr::sim::simulate_gyro(still, t0, t1, o);
  for (std::size_t k = 0; k < g.size(); k += 997) EXPECT_EQ(g[k].yaw_rate, again[k].yaw_rate);
  o.seed = 10;
  EXPECT_NE(drtr::sim::simulate_gyro(still, t0, t1, o)[5].yaw_rate, g[5].yaw_rate);
  // 100 Hz.
  o.rate_hz = 100;
  EXPECT_EQ(drtr::sim::simulate_gyro(still, t0, t0 + 1'000'000, o).size(), 101u);
  o.rate_hz = 0;
  EXPECT_THROW(drtr::sim::simulate_gyro(still, t0, t1, o), drtr::Error);
}

TEST(SimGyro, MeasuresTheTrueYawRateOfADrive) {
  const World w = make_world(WorldKind::kStructured, 1);
  const RouteTrajectory traj = make_route_trajectory(w, 0);
  GyroModelOptions o;
  o.bias = -0.003;
  const auto g = drtr::sim::simulate_gyro(traj.motion_function(), traj.start_us(), traj.end_us(), o);
  double sum = 0, heading = 0;
  for (std::size_t k = 0; k < g.size(); ++k) {
    sum += g[k].yaw_rate - traj.state_at(g[k].time_us).yaw_rate;
    if (k > 0)  // integrate the bias-corrected rate: positive = clockwise from above
      heading += 0.5 * (g[k].yaw_rate + g[k - 1].yaw_rate - 2 * o.bias) * 1e-6 *
                 static_cast<double>(g[k].time_us - g[k - 1].time_us);
  }
  EXPECT_NEAR(sum / g.size(), o.bias, 4 * o.noise_std() / std::sqrt(g.size()));
  const double truth = traj.state_at(traj.end_us()).T_world_radar.angle() -
                       traj.state_at(traj.start_us()).T_world_radar.angle();
  EXPECT_NEAR(wrap(heading - truth), 0.0, 0.01);
}

}  // namespace
