// Internal to server/cl: OpenCL status names and the conversion of cl::Error into hbake::Error.
#pragma once

#include <CL/opencl.hpp>

#include <string>

namespace hbake::cl {

const char* status_name(cl_int status);

// "clBuildProgram: CL_BUILD_PROGRAM_FAILURE (while building horizon_march.cl on pocl:0)"
[[noreturn]] void throw_device_error(const ::cl::Error& error, const std::string& context);

}  // namespace hbake::cl
