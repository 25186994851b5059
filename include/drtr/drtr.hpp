// drtr/drtr.hpp: umbrella header, everything drtr offers.
#pragma once

#include "drtr/core/error.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/core/bilinear.hpp"
#include "drtr/core/cartesian_grid.hpp"

#include "drtr/io/atomic_file.hpp"
#include "drtr/io/polar_png.hpp"
#include "drtr/io/boreas_sequence.hpp"
#include "drtr/io/colossus_message.hpp"
#include "drtr/io/colossus_decoder.hpp"
#include "drtr/io/colossus_encoder.hpp"
#include "drtr/io/scan_assembler.hpp"
