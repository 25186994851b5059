// drtr/sim/terrain_attitude.hpp: pitch and roll of a vehicle standing on the terrain.
//
// The vehicle's body axes follow the ground: x forward along the heading, y to the right, both
// tangent to the surface h(x, y) (height up, World::terrain). With the height gradient g [m/m]
// in W and, for heading theta in W, the forward direction f = (cos theta, sin theta) and the right
// direction r = (-sin theta, cos theta):
//   pitch = atan(g . f)                     nose-up positive (ground rising ahead);
//   roll  = atan(-(g . r) cos(pitch))       right-side-down positive (ground falling to the
//                                           right), from asking that the rolled y axis, after
//                                           the pitch, lie in the tangent plane.
// The radar sits on this attitude; its yaw about its own z axis is the planar heading.
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "drtr/sim/world.hpp"

namespace drtr::sim {

struct TerrainAttitude {
  double pitch = 0;          ///< [rad] nose-up positive
  double roll = 0;           ///< [rad] right-side-down positive
  double ground_height = 0;  ///< [m] terrain height (up) at the position
};

/// Attitude on `terrain` at position p [m, W] with heading theta [rad, W].
inline TerrainAttitude terrain_attitude(const Terrain& terrain, const Eigen::Vector2d& p,
                                        double theta) {
  TerrainAttitude a;
  if (terrain.waves.empty()) return a;
  const Eigen::Vector2d g = terrain.gradient(p);
  const double c = std::cos(theta), s = std::sin(theta);
  const double along = g.x() * c + g.y() * s;    // g . f
  const double across = -g.x() * s + g.y() * c;  // g . r
  a.pitch = std::atan(along);
  a.roll = std::atan(-across * std::cos(a.pitch));
  a.ground_height = terrain.height(p);
  return a;
}

}  // namespace drtr::sim
