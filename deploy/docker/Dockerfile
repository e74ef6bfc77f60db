# hbake images (docs/deploy.md, "Containers"). Build from the repository root:
#
#   docker build -f deploy/docker/Dockerfile -t hbake:pocl .                  # PoCL (CPU), default
#   docker build -f deploy/docker/Dockerfile --target nvidia -t hbake:nvidia .   # NVIDIA GPUs
#
# Targets: build (compiler, sources, the Release build), base (runtime libraries, hbaked and
# hbake, no OpenCL driver), nvidia (base + NVIDIA's ICD registration; the driver library comes
# from the NVIDIA container toolkit at run time), pocl (base + PoCL; the last stage, so the
# default). deploy/docker/Dockerfile.dockerignore keeps build/ and .git out of the context.
#
# The entry point (deploy/docker/hbaked-entrypoint.sh) runs `hbaked serve` with the arguments
# after the image name, or another hbaked command when the first argument names one:
#   docker run --rm -v hbake-data:/var/lib/hbake hbake:pocl token list --data-dir /var/lib/hbake

# --- build -------------------------------------------------------------------------------------
FROM debian:12 AS build
ARG DEBIAN_FRONTEND=noninteractive
# The build packages of deploy/install-deps.sh, without what the tests, benchmarks and studio
# tools need. Versions are Debian 12's (not pinned: the release pins them).
# hadolint ignore=DL3008
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      build-essential cmake pkg-config \
      ocl-icd-opencl-dev opencl-clhpp-headers opencl-c-headers \
      libopenimageio-dev libcpp-httplib-dev nlohmann-json3-dev libcli11-dev \
      libsqlite3-dev libssl-dev libpq-dev \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
# Only what the build reads (kernels are embedded at build time, so is docs/openapi.json).
COPY CMakeLists.txt CMakePresets.json ./
COPY cmake/ cmake/
COPY kernels/ kernels/
COPY server/ server/
COPY client/ client/
COPY docs/openapi.json docs/openapi.json
RUN cmake --preset release -DHBAKE_BUILD_TESTS=OFF -DHBAKE_BUILD_BENCH=OFF \
 && cmake --build --preset release --target hbaked hbake --parallel "$(nproc)" \
 && strip build/release/server/hbaked build/release/client/hbake

# --- base: runtime only ------------------------------------------------------------------------
FROM debian:12-slim AS base
ARG DEBIAN_FRONTEND=noninteractive
# What hbaked and hbake link (readelf -d: libOpenCL, OpenImageIO, cpp-httplib, SQLite, libpq,
# OpenSSL), curl for HEALTHCHECK, CA certificates for libpq's sslmode=verify-full.
# hadolint ignore=DL3008
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      ocl-icd-libopencl1 libopenimageio2.4 libcpp-httplib0.11 libsqlite3-0 libpq5 libssl3 \
      ca-certificates curl \
 && rm -rf /var/lib/apt/lists/*
# uid/gid 10001: the same on every machine and image that shares a data dir
# (deploy/systemd/hbake.sysusers.conf, the Kubernetes securityContext).
RUN groupadd --system --gid 10001 hbake \
 && useradd --system --uid 10001 --gid hbake --home-dir /var/lib/hbake --no-create-home \
      --shell /usr/sbin/nologin hbake \
 && install -d -o hbake -g hbake -m 0750 /var/lib/hbake /var/cache/hbake /run/hbake
COPY --from=build /src/build/release/server/hbaked /src/build/release/client/hbake /usr/local/bin/
COPY deploy/docker/hbaked-entrypoint.sh /usr/local/bin/hbaked-entrypoint
RUN chmod 0755 /usr/local/bin/hbaked-entrypoint
# Kernel binary caches (hbaked's, PoCL's, NVIDIA's) in one writable, exec-allowed directory:
# PoCL dlopen()s the kernels it compiles from there, so it must not be a noexec tmpfs.
ENV HOME=/var/lib/hbake \
    HBAKE_CACHE_DIR=/var/cache/hbake/kernels \
    POCL_CACHE_DIR=/var/cache/hbake/pocl \
    CUDA_CACHE_PATH=/var/cache/hbake/nvidia \
    HBAKE_HEALTH_URL=http://127.0.0.1:8080/livez
USER 10001:10001
WORKDIR /var/lib/hbake
VOLUME ["/var/lib/hbake"]
EXPOSE 8080
# /livez: the process answers. Set HBAKE_HEALTH_URL when --listen is another port or https
# (-k: a loopback probe of this container's own certificate).
HEALTHCHECK --interval=15s --timeout=3s --start-period=30s --retries=3 \
  CMD ["/bin/sh", "-c", "curl -fsSk -o /dev/null \"$HBAKE_HEALTH_URL\" || exit 1"]
ENTRYPOINT ["/usr/local/bin/hbaked-entrypoint"]
# A non-loopback --listen needs --auth token (tokens: `hbaked token create`, on the data dir).
# The port file stays in the container: each daemon of a shared data dir needs its own.
CMD ["--listen", "0.0.0.0:8080", "--data-dir", "/var/lib/hbake", "--auth", "token", \
     "--port-file", "/run/hbake/hbaked.port"]

# --- nvidia: NVIDIA GPUs through the NVIDIA container toolkit ----------------------------------
# Run with the toolkit (docker run --gpus all; Kubernetes: nvidia.com/gpu). The toolkit mounts
# libnvidia-opencl.so.1 and the /dev/nvidia* nodes when NVIDIA_DRIVER_CAPABILITIES has
# "compute"; this ICD file makes ocl-icd load it. No PoCL here, so --devices all is the GPUs
# only and a GPU worker does not also take jobs on its CPU.
FROM base AS nvidia
USER 0:0
RUN install -d /etc/OpenCL/vendors \
 && echo "libnvidia-opencl.so.1" > /etc/OpenCL/vendors/nvidia.icd
ENV NVIDIA_VISIBLE_DEVICES=all \
    NVIDIA_DRIVER_CAPABILITIES=compute,utility
USER 10001:10001

# --- pocl: OpenCL on the CPU (the default target) ----------------------------------------------
FROM base AS pocl
USER 0:0
# hadolint ignore=DL3008
RUN apt-get update \
 && apt-get install -y --no-install-recommends pocl-opencl-icd \
 && rm -rf /var/lib/apt/lists/*
USER 10001:10001
