#include "cl/devices.hpp"

#include <CL/opencl.hpp>

#include <algorithm>
#include <cctype>
#include <map>
#include <mutex>

#include "cl/cl_error.hpp"
#include "cl/fault_injection.hpp"
#include "cl/program_cache.hpp"
#include "common/error.hpp"

namespace hbake::cl {

struct Buffer::Impl {
  ::cl::Buffer buffer;
  std::shared_ptr<std::atomic<std::int64_t>> live;  // the bytes it counts against, if any
  std::int64_t bytes = 0;
  ~Impl() {
    if (live) *live -= bytes;
  }
};
struct Kernel::Impl {
  ::cl::Kernel kernel;
  std::size_t max_group = 1, multiple = 1;
};
struct Event::Impl {
  ::cl::Event event;
};

namespace {

// A short, stable name for a platform: the ids must survive daemon restarts.
std::string platform_slug(const std::string& name, std::size_t index) {
  std::string lower;
  for (char c : name)
    lower.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  if (lower.find("portable computing language") != std::string::npos) return "pocl";
  for (const char* known : {"nvidia", "amd", "intel", "apple", "rusticl", "clover", "arm"})
    if (lower.find(known) != std::string::npos) return known;
  return "cl" + std::to_string(index);
}

std::string kind_name(cl_device_type type) {
  if (type & CL_DEVICE_TYPE_GPU) return "gpu";
  if (type & CL_DEVICE_TYPE_CPU) return "cpu";
  if (type & CL_DEVICE_TYPE_ACCELERATOR) return "accelerator";
  return "other";
}

struct Found {
  DeviceInfo info;
  ::cl::Device device;
};

std::vector<Found> enumerate() {
  std::vector<::cl::Platform> platforms;
  try {
    ::cl::Platform::get(&platforms);
  } catch (const ::cl::Error& e) {
    if (e.err() == -1001 /* CL_PLATFORM_NOT_FOUND_KHR */) return {};
    throw_device_error(e, "listing OpenCL platforms");
  }
  std::vector<Found> found;
  for (std::size_t p = 0; p < platforms.size(); ++p) {
    std::vector<::cl::Device> devices;
    try {
      platforms[p].getDevices(CL_DEVICE_TYPE_ALL, &devices);
    } catch (const ::cl::Error& e) {
      if (e.err() == CL_DEVICE_NOT_FOUND) continue;
      throw_device_error(e, "listing devices");
    }
    const std::string platform_name = platforms[p].getInfo<CL_PLATFORM_NAME>();
    for (std::size_t d = 0; d < devices.size(); ++d) {
      DeviceInfo info;
      info.id = platform_slug(platform_name, p) + ":" + std::to_string(d);
      info.name = devices[d].getInfo<CL_DEVICE_NAME>();
      info.platform = platform_name;
      info.vendor = devices[d].getInfo<CL_DEVICE_VENDOR>();
      info.version = devices[d].getInfo<CL_DEVICE_VERSION>();
      info.driver_version = devices[d].getInfo<CL_DRIVER_VERSION>();
      info.kind = kind_name(devices[d].getInfo<CL_DEVICE_TYPE>());
      info.compute_units = devices[d].getInfo<CL_DEVICE_MAX_COMPUTE_UNITS>();
      info.global_memory_bytes = devices[d].getInfo<CL_DEVICE_GLOBAL_MEM_SIZE>();
      info.max_allocation_bytes = devices[d].getInfo<CL_DEVICE_MAX_MEM_ALLOC_SIZE>();
      info.preferred_float_width =
          static_cast<int>(devices[d].getInfo<CL_DEVICE_PREFERRED_VECTOR_WIDTH_FLOAT>());
      found.push_back({std::move(info), devices[d]});
    }
  }
  return found;
}

}  // namespace

std::vector<DeviceInfo> list_devices() {
  std::vector<DeviceInfo> out;
  for (auto& f : enumerate()) out.push_back(std::move(f.info));
  return out;
}

struct Device::Impl {
  DeviceInfo info;
  ::cl::Device device;
  ::cl::Context context;
  ::cl::CommandQueue queue;
  std::mutex programs_mutex;
  std::map<std::string, ::cl::Program> programs;  // keyed by options + '\0' + source
};

Device Device::open(const std::string& selector) {
  const auto found = enumerate();
  const Found* pick = nullptr;
  if (selector == "any") {
    for (const auto& f : found)
      if (f.info.kind == "gpu") {
        pick = &f;
        break;
      }
    if (!pick && !found.empty()) pick = &found.front();
  } else {
    for (const auto& f : found)
      if (f.info.id == selector || f.info.kind == selector) {
        pick = &f;
        break;
      }
  }
  if (!pick) {
    std::string known;
    for (const auto& f : found) known += (known.empty() ? "" : ", ") + f.info.id;
    throw Error(ErrorCode::no_device, "no OpenCL device matches '" + selector +
                                          "' (found: " + (known.empty() ? "none" : known) + ")");
  }
  Device d;
  d.impl_ = std::make_shared<Impl>();
  d.impl_->info = pick->info;
  d.impl_->device = pick->device;
  try {
    d.impl_->context = ::cl::Context(pick->device);
    d.impl_->queue = ::cl::CommandQueue(d.impl_->context, pick->device);
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "opening " + pick->info.id);
  }
  return d;
}

const DeviceInfo& Device::info() const {
  return impl_->info;
}

Buffer Device::create_buffer(std::size_t bytes, std::shared_ptr<std::atomic<std::int64_t>> live) {
  Buffer b;
  b.impl_ = std::make_shared<Buffer::Impl>();
  b.bytes_ = std::max<std::size_t>(bytes, 4);
  try {
    b.impl_->buffer = ::cl::Buffer(impl_->context, CL_MEM_READ_WRITE, b.bytes_);
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "allocating " + std::to_string(bytes) + " bytes on " + impl_->info.id);
  }
  if (live) {
    b.impl_->bytes = static_cast<std::int64_t>(b.bytes_);
    *live += b.impl_->bytes;
    b.impl_->live = std::move(live);
  }
  return b;
}

void Device::write(Buffer& buffer, const void* data, std::size_t bytes) {
  try {
    impl_->queue.enqueueWriteBuffer(buffer.impl_->buffer, CL_TRUE, 0, bytes, data);
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "writing a buffer");
  }
}

void Device::read(const Buffer& buffer, void* data, std::size_t bytes) {
  try {
    impl_->queue.enqueueReadBuffer(buffer.impl_->buffer, CL_TRUE, 0, bytes, data);
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "reading a buffer");
  }
}

void Device::copy(const Buffer& from, Buffer& to, std::size_t bytes) {
  if (bytes > from.bytes_ || bytes > to.bytes_)
    throw Error(ErrorCode::internal, "device copy larger than its buffers");
  try {
    impl_->queue.enqueueCopyBuffer(from.impl_->buffer, to.impl_->buffer, 0, 0, bytes);
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "copying a buffer");
  }
}

Kernel Device::kernel(const std::string& source, const std::string& options,
                      const std::string& kernel_name) {
  ::cl::Program program;
  {
    std::lock_guard lock(impl_->programs_mutex);
    const std::string key = options + '\0' + source;
    auto it = impl_->programs.find(key);
    if (it == impl_->programs.end())
      it = impl_->programs
               .emplace(key,
                        build_program(impl_->context, impl_->device, impl_->info, source, options))
               .first;
    program = it->second;
  }
  Kernel k;
  k.impl_ = std::make_shared<Kernel::Impl>();
  try {
    k.impl_->kernel = ::cl::Kernel(program, kernel_name.c_str());
    k.impl_->max_group = std::max<std::size_t>(
        1, k.impl_->kernel.getWorkGroupInfo<CL_KERNEL_WORK_GROUP_SIZE>(impl_->device));
    k.impl_->multiple = std::max<std::size_t>(
        1, k.impl_->kernel.getWorkGroupInfo<CL_KERNEL_PREFERRED_WORK_GROUP_SIZE_MULTIPLE>(
               impl_->device));
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "creating kernel " + kernel_name);
  }
  return k;
}

std::size_t Kernel::max_group_size() const {
  return impl_->max_group;
}

std::size_t Kernel::group_multiple() const {
  return impl_->multiple;
}

unsigned Kernel::num_args() const {
  try {
    return impl_->kernel.getInfo<CL_KERNEL_NUM_ARGS>();
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "clGetKernelInfo(CL_KERNEL_NUM_ARGS)");
  }
}

std::string Kernel::name() const {
  try {
    std::string n = impl_->kernel.getInfo<CL_KERNEL_FUNCTION_NAME>();
    while (!n.empty() && n.back() == '\0') n.pop_back();
    return n;
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "clGetKernelInfo(CL_KERNEL_FUNCTION_NAME)");
  }
}

void Kernel::set_arg(unsigned index, const Buffer& buffer) {
  try {
    impl_->kernel.setArg(index, buffer.impl_->buffer);
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "setting buffer argument " + std::to_string(index));
  }
}

void Kernel::set_arg_bytes(unsigned index, std::size_t size, const void* data) {
  try {
    impl_->kernel.setArg(index, size, data);
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "setting argument " + std::to_string(index));
  }
}

Event Device::launch(Kernel& kernel, std::array<std::size_t, 2> global_size,
                     std::array<std::size_t, 2> local_size) {
  Event ev;
  ev.impl_ = std::make_shared<Event::Impl>();
  try {
    const ::cl::NDRange local =
        local_size[0] == 0 ? ::cl::NullRange : ::cl::NDRange(local_size[0], local_size[1]);
    if (injected_launch_failure(impl_->info.id, global_size[0] * global_size[1]))
      throw ::cl::Error(CL_OUT_OF_RESOURCES, "clEnqueueNDRangeKernel");
    impl_->queue.enqueueNDRangeKernel(kernel.impl_->kernel, ::cl::NullRange,
                                      ::cl::NDRange(global_size[0], global_size[1]), local, nullptr,
                                      &ev.impl_->event);
    impl_->queue.flush();
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "launching a kernel");
  }
  return ev;
}

void Event::wait() const {
  try {
    impl_->event.wait();
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "waiting for a kernel");
  }
}

void Device::finish() {
  try {
    impl_->queue.finish();
  } catch (const ::cl::Error& e) {
    throw_device_error(e, "finishing the queue");
  }
}

}  // namespace hbake::cl
