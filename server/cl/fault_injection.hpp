// A hook for the faults a farm meets on a device, so that the service's handling of them (the
// attempt re-queued for another device, a device that keeps failing quarantined) runs in tests on
// a device that never fails by itself. Set in the environment of the process:
//
//   HBAKE_INJECT_DEVICE_ERROR=ID[:N]
//
// Kernel launches on device ID ("pocl:0") of at least 16384 work-items fail as a real
// clEnqueueNDRangeKernel would, with CL_OUT_OF_RESOURCES: all of them, or the first N. (A
// daemon's warm-up bake of an 8 x 8 map launches fewer items, so the device still comes up.)
// Unset, nothing changes and nothing is checked beyond one comparison.
#pragma once

#include <cstddef>
#include <string>

namespace hbake::cl {

// True when this launch on `device_id` of `work_items` is to fail.
bool injected_launch_failure(const std::string& device_id, std::size_t work_items);

}  // namespace hbake::cl
