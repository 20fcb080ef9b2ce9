// Umbrella header of the slflc control core (header-only, C++17, standard library only).
#pragma once

#include "slflc/attitude.hpp"
#include "slflc/axis.hpp"
#include "slflc/controller.hpp"
#include "slflc/dob_flc_axis.hpp"
#include "slflc/flc_axis.hpp"
#include "slflc/flc_i_axis.hpp"
#include "slflc/indi_axis.hpp"
#include "slflc/l1_axis.hpp"
#include "slflc/laws.hpp"
#include "slflc/pid_equivalent_axis.hpp"
#include "slflc/position_controller.hpp"
#include "slflc/slflc_axis.hpp"
#include "slflc/stability.hpp"
