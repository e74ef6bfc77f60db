#include "bake/horizon_algorithm.hpp"

#include "common/error.hpp"

namespace hbake {

const HorizonAlgorithm& horizon_algorithm(Algorithm a) {
  switch (a) {
    case Algorithm::march:
      return march_algorithm();
    case Algorithm::sweep:
      return sweep_algorithm();
    case Algorithm::exact:
      return exact_algorithm();
  }
  throw Error(ErrorCode::internal, "unknown horizon algorithm");
}

}  // namespace hbake
