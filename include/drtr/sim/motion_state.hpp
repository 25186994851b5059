// drtr/sim/motion_state.hpp: the ground-truth state of the simulated radar at one instant.
//
// World frame W (the simulator's map): a plane frame with z DOWN like the radar frame, x east,
// y south, so that SE(2) angles in W grow clockwise seen from above exactly as radar azimuths do.
// ENU is reached by T_enu_W = diag(1, -1, -1) (a rotation by pi about x).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>

#include "drtr/core/se2.hpp"

namespace drtr::sim {

struct MotionState {
  std::int64_t time_us = 0;       ///< [us, UTC]
  SE2d T_world_radar;             ///< planar pose of the radar in W
  Eigen::Vector2d velocity_radar = Eigen::Vector2d::Zero();  ///< [m/s] radar velocity, radar frame
  double yaw_rate = 0;            ///< [rad/s] about the radar z axis (down): positive turning right
  double pitch = 0;               ///< [rad] nose-up positive, from terrain
  double roll = 0;                ///< [rad] right-side-down positive, from terrain
  double ground_height = 0;       ///< [m] terrain height (up) below the radar
};

/// Ground truth as a function of time: what the radar and gyro models sample.
using MotionFunction = std::function<MotionState(std::int64_t time_us)>;

}  // namespace drtr::sim
