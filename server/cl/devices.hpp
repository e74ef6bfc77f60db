// The OpenCL runtime behind a small RAII facade: this folder is the only code that includes
// CL/opencl.hpp, so the engine above it sees devices, buffers, kernels and events only.
//
// Error contract: every OpenCL failure throws hbake::Error(device) naming the call and the
// status (e.g. "clEnqueueNDRangeKernel: CL_OUT_OF_RESOURCES"); a failed build carries the build
// log; no matching device throws Error(no_device).
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "cl/device_info.hpp"

namespace hbake::cl {

// Every device on every platform, in platform order. Empty (not an error) when the ICD loader
// finds no platform.
std::vector<DeviceInfo> list_devices();

class Device;

class Buffer {
 public:
  Buffer() = default;
  std::size_t bytes() const { return bytes_; }

 private:
  friend class Device;
  friend class Kernel;
  struct Impl;
  std::shared_ptr<Impl> impl_;
  std::size_t bytes_ = 0;
};

class Kernel {
 public:
  bool valid() const { return impl_ != nullptr; }
  unsigned num_args() const;  // CL_KERNEL_NUM_ARGS
  std::string name() const;   // CL_KERNEL_FUNCTION_NAME
  // On its device: the largest work-group it can run (CL_KERNEL_WORK_GROUP_SIZE) and the
  // work-group size multiple that fills the SIMD (CL_KERNEL_PREFERRED_WORK_GROUP_SIZE_MULTIPLE:
  // a warp or wavefront on GPUs).
  std::size_t max_group_size() const;
  std::size_t group_multiple() const;
  void set_arg(unsigned index, const Buffer& buffer);
  // Plain values and the POD parameter structs of kernels/shared/hbake_params.h.
  template <class T>
  requires std::is_trivially_copyable_v<T>
  void set_arg(unsigned index, const T& value) { set_arg_bytes(index, sizeof(T), &value); }

 private:
  friend class Device;
  void set_arg_bytes(unsigned index, std::size_t size, const void* data);
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

class Event {
 public:
  void wait() const;

 private:
  friend class Device;
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

class Device {
 public:
  // selector: "any" (first GPU, else the first device), "cpu", "gpu", or a DeviceInfo::id.
  static Device open(const std::string& selector);

  const DeviceInfo& info() const;

  // live: a counter the buffer adds its bytes to while it exists (its last copy gone, the
  // device memory is released and the bytes subtracted), so a bake can track what it holds.
  Buffer create_buffer(std::size_t bytes,
                       std::shared_ptr<std::atomic<std::int64_t>> live = nullptr);
  void write(Buffer& buffer, const void* data, std::size_t bytes);
  void read(const Buffer& buffer, void* data, std::size_t bytes);
  // The first `bytes` of `from` into `to`, on the device (enqueued in order with the kernels).
  void copy(const Buffer& from, Buffer& to, std::size_t bytes);

  // Builds `source` with `options` (plus -cl-std=CL1.2) once per device, through the on-disk
  // binary cache (program_cache.hpp), and returns a fresh kernel object for `kernel_name`.
  Kernel kernel(const std::string& source, const std::string& options,
                const std::string& kernel_name);

  // Enqueues a 2-D range with a work-group size ({0, 0}: left to the runtime) and flushes it
  // (bake/work_groups.hpp chooses the sizes per device). Kernels whose
  // work-items each run long (the sweep: one line bundle each) use {1, 1} so that a runtime
  // which packs a small range into one work-group still spreads it over every core.
  Event launch(Kernel& kernel, std::array<std::size_t, 2> global_size,
               std::array<std::size_t, 2> local_size);
  void finish();

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

}  // namespace hbake::cl
