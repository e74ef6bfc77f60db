# NVIDIA workers: docker compose -f compose.yaml -f compose.gpu.yaml up -d --build
# Needs the NVIDIA driver and the NVIDIA container toolkit on the Docker host. Each worker gets
# one GPU by id (`count: 1` on both would give both the same first GPU).
services:
  worker-1:
    image: hbake:nvidia
    build:
      target: nvidia
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              device_ids: ["0"]
              capabilities: [gpu]
  worker-2:
    image: hbake:nvidia
    build:
      target: nvidia
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              device_ids: ["1"]
              capabilities: [gpu]
