/* Preloaded in front of Oclgrind's runtime by scripts/oclgrind-kernels.sh: clReleaseMemObject
 * does nothing, so no buffer id is ever reused within a run. Oclgrind 21.10's --uninitialized
 * keeps the shadow memory of a released buffer at its old size when a new, larger buffer gets the
 * same id: every value past the old size then reads as uninitialized although every element was
 * written (reduced: a 20-int buffer written and released, then a 256-float buffer filled by a
 * kernel gives 1,000 false reports from element 20 on; docs/numerics.md, Oclgrind). A tiny bake
 * leaks a few KiB per buffer; nothing else changes. */
#define CL_TARGET_OPENCL_VERSION 120
#include <CL/cl.h>

cl_int clReleaseMemObject(cl_mem memobj) {
  (void)memobj;
  return CL_SUCCESS;
}
