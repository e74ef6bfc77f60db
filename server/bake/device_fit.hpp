// Whether a bake fits a device, from the cost model's estimate and the device's limits, decided
// before any work: a map too large for a device is refused with both numbers at once instead of
// failing minutes later in clCreateBuffer (issue 27 item 5, issue 28 item 2).
#pragma once

#include <cstdint>
#include <string>

#include "bake/cost_model.hpp"
#include "cl/device_info.hpp"

namespace hbake {

// "" when `e` fits `device`; otherwise why not, naming what the bake needs and what the device
// has: its peak device memory against CL_DEVICE_GLOBAL_MEM_SIZE, its largest buffer against
// CL_DEVICE_MAX_MEM_ALLOC_SIZE. A limit the device reports as 0 (unknown) is not checked.
std::string device_fit_problem(const CostEstimate& e, const cl::DeviceInfo& device, int width,
                               int height);

// `bytes` for a person: "8.0 GiB", "512 MiB", "12 KiB".
std::string human_bytes(std::uint64_t bytes);

}  // namespace hbake
