// drtr/core/gyro_sample.hpp: one gyroscope sample reduced to what planar odometry needs.
#pragma once

#include <cstdint>

namespace drtr {

struct GyroSample {
  std::int64_t time_us = 0;  ///< [us, UTC]
  double yaw_rate = 0.0;     ///< [rad/s] about the radar z axis (down): positive turning right
};

}  // namespace drtr
