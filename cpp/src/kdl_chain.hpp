// Private: the KDL chain behind a RobotModel (kept out of the public headers).
#pragma once

#include <kdl/chain.hpp>
#include <vector>

#include "hp6glue/robot_model.hpp"

namespace hp6glue {

struct RobotModel::Kdl {
  KDL::Chain chain;  // one segment per chain joint (fixed ones included), base to tip
};

}  // namespace hp6glue
