#!/usr/bin/env python3
"""Consistency checks of the deploy kit that no generic linter makes (run by deploy/validate.sh).

Standard library and PyYAML (Debian: python3-yaml) only. Checks, across the systemd unit, the
Dockerfile, the Compose files and the Kubernetes manifests:
  - every hbaked flag they pass exists (`hbaked serve --help` when the binary is there, else the
    list below);
  - the stop timeout of each daemon (TimeoutStopSec, stop_grace_period,
    terminationGracePeriodSeconds) exceeds its --drain-seconds;
  - roles api/worker have a PostgreSQL store, a non-loopback listen has --auth token, the port
    file is not on the shared data dir;
  - references resolve: COPY sources, build targets, secrets, ConfigMap/Secret keys, $(VARS),
    probe ports, Service/PDB/NetworkPolicy selectors, the KEDA target and authentication, the
    PVC, the kustomization's file list;
  - the runtime image installs the package of every library hbaked links (when the binary and
    dpkg are there) and the build stage installs only packages deploy/install-deps.sh names;
  - docs/deploy.md's metrics table is what /metrics exports; the unit reloads TLS on SIGHUP.
Prints one line per failed check and exits 1 if any failed.
"""
import glob
import os
import re
import shlex
import shutil
import subprocess
import sys

import yaml

DEPLOY = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(DEPLOY)
HBAKED = os.environ.get("HBAKED", os.path.join(ROOT, "build/release/server/hbaked"))
# `hbaked serve --help` of the version this kit was written for (used without a binary).
KNOWN_FLAGS = set(
    "--listen --data-dir --store --heartbeat-seconds --lease-seconds --max-attempts --role "
    "--port-file --devices --max-queue --max-upload-mb --max-pixels --threads --max-streams "
    "--drain-seconds --header-timeout --idle-timeout --min-body-rate --min-send-rate "
    "--max-connections-per-ip --max-requests-per-token --auth --tenant-max-queued "
    "--tenant-rate --max-uploads-in-flight-mb --tls-cert --tls-key --retain-hours "
    "--log-format --log-level --notify-allow --notify-secret-file --notify-attempts "
    "--notify-timeout-seconds".split())
DEFAULT_DRAIN = 10

failures = []
checked = 0


def check(ok, what):
    global checked
    checked += 1
    if not ok:
        failures.append(what)
    return ok


def rel(path):
    return os.path.relpath(path, ROOT)


def serve_flags():
    if os.access(HBAKED, os.X_OK):
        out = subprocess.run([HBAKED, "serve", "--help"], capture_output=True, text=True,
                             timeout=20).stdout
        flags = set(re.findall(r"^\s+(?:-h,)?(--[a-z][a-z-]*)", out, re.M))
        if flags:
            return flags, "hbaked serve --help"
    return KNOWN_FLAGS, "the built-in list"


FLAGS, FLAGS_FROM = serve_flags()


def parse_args(args):
    """['--a=b', '--c', 'd', ...] -> {'--a': 'b', '--c': 'd'}; unknown flags are failures."""
    out, i = {}, 0
    while i < len(args):
        a = str(args[i])
        if a.startswith("--"):
            name, eq, value = a.partition("=")
            if not eq:
                value = str(args[i + 1]) if i + 1 < len(args) else ""
                i += 1
            out[name] = value
        i += 1
    return out


def check_daemon(where, args, stop_seconds, data_dir=None):
    """The rules every hbaked serve command line here must follow."""
    opts = parse_args(args)
    for flag in opts:
        check(flag in FLAGS, f"{where}: unknown hbaked serve flag {flag} (per {FLAGS_FROM})")
    role = opts.get("--role", "all")
    store = opts.get("--store", "sqlite")
    if role in ("api", "worker"):
        check(store.startswith(("postgresql://", "postgres://", "$")),
              f"{where}: --role {role} needs --store postgresql://...")
        check("--port-file" in opts, f"{where}: a daemon of a farm needs its own --port-file")
    listen = opts.get("--listen", "127.0.0.1:8080")
    host = listen.rsplit(":", 1)[0]
    if host not in ("127.0.0.1", "localhost", "[::1]", "::1") and "$" not in host:
        check(opts.get("--auth") == "token", f"{where}: --listen {listen} needs --auth token")
    dd = opts.get("--data-dir", data_dir)
    pf = opts.get("--port-file")
    if dd and pf and "$" not in dd:
        check(not pf.startswith(dd.rstrip("/") + "/"),
              f"{where}: --port-file {pf} is on the shared data dir {dd}")
    drain = opts.get("--drain-seconds", str(DEFAULT_DRAIN))
    if stop_seconds is not None and drain.isdigit():
        check(stop_seconds > int(drain),
              f"{where}: stop timeout {stop_seconds}s must exceed --drain-seconds {drain}")
    return opts


def seconds(text):
    """'30s', '1m30s', '90', 90 -> seconds."""
    if isinstance(text, (int, float)):
        return float(text)
    total, rest = 0.0, str(text).strip()
    for value, unit in re.findall(r"([\d.]+)(h|ms|m|s|us)?", rest):
        total += float(value) * {"h": 3600, "m": 60, "s": 1, "ms": 1e-3, "us": 1e-6, "": 1}[unit]
    return total


# --- systemd --------------------------------------------------------------------------------

def systemd_checks():
    unit = os.path.join(DEPLOY, "systemd/hbaked.service")
    text = open(unit).read().replace("\\\n", " ")
    env, timeout, execstart = {}, None, None
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("Environment="):
            for word in shlex.split(line[len("Environment="):]):
                k, _, v = word.partition("=")
                env[k] = v
        elif line.startswith("TimeoutStopSec="):
            timeout = seconds(line.split("=", 1)[1])
        elif line.startswith("ExecStart="):
            execstart = line.split("=", 1)[1]
    if not check(execstart is not None, f"{rel(unit)}: no ExecStart="):
        return
    words = shlex.split(execstart)
    check(words[:2] == ["/usr/local/bin/hbaked", "serve"],
          f"{rel(unit)}: ExecStart is not /usr/local/bin/hbaked serve")
    expanded = []
    for w in words[2:]:
        if re.fullmatch(r"\$[A-Z_]+", w):           # $VAR: split into words
            expanded += env.get(w[1:], "").split()
        else:                                        # ${VAR} inside one word
            expanded.append(re.sub(r"\$\{([A-Z_]+)\}", lambda m: env.get(m.group(1), ""), w))
    check(timeout is not None, f"{rel(unit)}: no TimeoutStopSec=")
    check(re.search(r"^MemoryDenyWriteExecute=(yes|true|on|1)", text, re.M) is None,
          f"{rel(unit)}: MemoryDenyWriteExecute would break OpenCL JIT drivers")
    opts = check_daemon(rel(unit), expanded, timeout)
    check(opts.get("--port-file", "").startswith("/run/hbake/") and "RuntimeDirectory=hbake" in text,
          f"{rel(unit)}: --port-file should be in RuntimeDirectory=hbake (/run/hbake)")
    for name in ("StateDirectory=hbake", "ProtectSystem=strict", "NoNewPrivileges=yes",
                 "CapabilityBoundingSet=\n", "DevicePolicy=closed", "KillSignal=SIGTERM",
                 "Restart=on-failure", "EnvironmentFile=-/etc/hbake/hbaked.env"):
        check(name in text + "\n", f"{rel(unit)}: missing {name.strip()}")
    # The farm drop-in: the data dir it sets must be writable under ProtectSystem=strict.
    farm = os.path.join(DEPLOY, "systemd/farm.conf")
    ftext = open(farm).read()
    m = re.search(r"^Environment=HBAKE_DATA_DIR=(\S+)", ftext, re.M)
    if check(m is not None, f"{rel(farm)}: sets no HBAKE_DATA_DIR"):
        check(f"ReadWritePaths={m.group(1)}" in ftext,
              f"{rel(farm)}: ReadWritePaths= lacks the data dir {m.group(1)}")
        check(f"RequiresMountsFor={m.group(1)}" in ftext,
              f"{rel(farm)}: RequiresMountsFor= lacks the data dir {m.group(1)}")
    for cred in re.findall(r"%d/([\w.-]+)", ftext):
        check(re.search(rf"^LoadCredential={re.escape(cred)}:", ftext, re.M) is not None,
              f"{rel(farm)}: %d/{cred} has no LoadCredential={cred}:...")


# --- Dockerfile -----------------------------------------------------------------------------

def dockerfile_instructions(path):
    """[(instruction, rest)] with continuation lines joined and comments dropped."""
    out, buf = [], ""
    for line in open(path):
        s = line.rstrip("\n")
        if not buf and (s.strip().startswith("#") or not s.strip()):
            continue
        if s.strip().startswith("#"):
            continue
        if s.endswith("\\"):
            buf += s[:-1] + " "
            continue
        buf += s
        word, _, rest = buf.strip().partition(" ")
        out.append((word.upper(), rest.strip()))
        buf = ""
    return out


def apt_packages(run_line):
    m = re.search(r"apt-get install\s+(.*?)(?:&&|$)", run_line)
    if not m:
        return []
    return [w for w in m.group(1).split() if not w.startswith("-")]


def install_deps_packages():
    text = open(os.path.join(DEPLOY, "install-deps.sh")).read()
    m = re.search(r"packages=\((.*?)\n\)", text, re.S)
    words = []
    for line in m.group(1).splitlines():
        words += line.split("#", 1)[0].split()
    return set(words)


def dockerignored(src):
    """Whether Dockerfile.dockerignore excludes src (its patterns: no '!' exceptions used)."""
    import fnmatch
    ignore = os.path.join(DEPLOY, "docker/Dockerfile.dockerignore")
    pats = [l.strip() for l in open(ignore) if l.strip() and not l.startswith("#")]
    parts = src.rstrip("/").split("/")
    prefixes = ["/".join(parts[:i]) for i in range(1, len(parts) + 1)]
    return any(fnmatch.fnmatchcase(p, pat.replace("**/", "")) or fnmatch.fnmatchcase(p, pat)
               for pat in pats if not pat.startswith("!") for p in prefixes)


def dockerfile_checks():
    path = os.path.join(DEPLOY, "docker/Dockerfile")
    ins = dockerfile_instructions(path)
    stages, stage, runtime_pkgs, build_pkgs = [], None, {}, []
    for word, rest in ins:
        if word == "FROM":
            parts = rest.split()
            stage = parts[2] if len(parts) >= 3 and parts[1].upper() == "AS" else None
            check(stage is not None, f"{rel(path)}: FROM {rest} has no stage name")
            check(stage not in stages, f"{rel(path)}: stage {stage} defined twice")
            base = parts[0]
            check(base in stages or base.startswith("debian:12"),
                  f"{rel(path)}: stage {stage} is not on debian:12 or an earlier stage")
            stages.append(stage)
            runtime_pkgs[stage] = []
        elif word == "COPY":
            args = [a for a in rest.split() if not a.startswith("--")]
            if "--from=" in rest:
                frm = re.search(r"--from=(\S+)", rest).group(1)
                check(frm in stages, f"{rel(path)}: COPY --from={frm}: no such earlier stage")
                continue
            for src in args[:-1]:
                check(os.path.exists(os.path.join(ROOT, src)),
                      f"{rel(path)}: COPY source {src} does not exist in the repository")
                check(not dockerignored(src),
                      f"{rel(path)}: COPY source {src} is excluded by Dockerfile.dockerignore")
        elif word == "RUN" and "apt-get install" in rest:
            if stage == "build":
                build_pkgs += apt_packages(rest)
            else:
                runtime_pkgs[stage] += apt_packages(rest)
        elif word == "USER":
            check(re.fullmatch(r"\d+(:\d+)?", rest) is not None,
                  f"{rel(path)}: USER {rest} is not numeric")
    for want in ("build", "base", "nvidia", "pocl"):
        check(want in stages, f"{rel(path)}: no stage {want}")
    check(stages and stages[-1] == "pocl", f"{rel(path)}: the default (last) stage is not pocl")
    last_user = [rest for word, rest in ins if word == "USER"]
    check(last_user and not last_user[-1].startswith("0"),
          f"{rel(path)}: the final stage runs as root")
    for word in ("HEALTHCHECK", "VOLUME", "EXPOSE", "ENTRYPOINT"):
        check(any(w == word for w, _ in ins), f"{rel(path)}: no {word}")
    check("/livez" in open(path).read(), f"{rel(path)}: HEALTHCHECK does not probe /livez")
    nv = open(path).read()
    check('"libnvidia-opencl.so.1" > /etc/OpenCL/vendors/nvidia.icd' in nv,
          f"{rel(path)}: the nvidia stage does not register libnvidia-opencl.so.1")
    check("pocl-opencl-icd" in runtime_pkgs.get("pocl", []),
          f"{rel(path)}: the pocl stage does not install pocl-opencl-icd")
    check("pocl-opencl-icd" not in runtime_pkgs.get("base", []) + runtime_pkgs.get("nvidia", []),
          f"{rel(path)}: PoCL in the base/nvidia image (GPU workers would also bake on the CPU)")
    deps = install_deps_packages()
    for p in build_pkgs:
        check(p in deps, f"{rel(path)}: build package {p} is not in deploy/install-deps.sh")
    # Every library hbaked links comes from a package the runtime installs (or from the base).
    if os.access(HBAKED, os.X_OK) and shutil.which("dpkg") and shutil.which("readelf"):
        needed = re.findall(r"\(NEEDED\).*\[(.+)\]",
                            subprocess.run(["readelf", "-d", HBAKED], capture_output=True,
                                           text=True).stdout)
        in_slim = {"libc6", "libgcc-s1", "libstdc++6", "zlib1g"}
        have = set(runtime_pkgs.get("base", [])) | in_slim
        for lib in needed:
            found = subprocess.run(["dpkg", "-S", f"*/{lib}"], capture_output=True, text=True)
            pkgs = {line.split(":", 1)[0] for line in found.stdout.splitlines() if ":" in line}
            pkgs = {p for p in pkgs if not p.endswith("-dev")}
            check(not pkgs or pkgs & have,
                  f"{rel(path)}: hbaked links {lib} ({', '.join(sorted(pkgs))}), not installed "
                  "in the base stage")
    return stages


# --- Compose --------------------------------------------------------------------------------

def compose_checks(stages):
    path = os.path.join(DEPLOY, "compose/compose.yaml")
    doc = yaml.safe_load(open(path))
    services, secrets = doc.get("services", {}), doc.get("secrets", {})
    gpu = yaml.safe_load(open(os.path.join(DEPLOY, "compose/compose.gpu.yaml")))
    check(set(gpu.get("services", {})) <= set(services),
          "compose.gpu.yaml: overrides a service compose.yaml lacks")
    for name, svc in list(services.items()) + [("gpu:" + n, s) for n, s in gpu["services"].items()]:
        target = (svc.get("build") or {}).get("target")
        if target:
            check(target in stages, f"compose: {name} builds target {target}, not in the Dockerfile")
    roles = {}
    for name, svc in services.items():
        where = f"{rel(path)}: {name}"
        for s in svc.get("secrets", []):
            s = s if isinstance(s, str) else s.get("source")
            check(s in secrets, f"{where}: secret {s} is not defined")
        for dep, cond in (svc.get("depends_on") or {}).items():
            check(dep in services, f"{where}: depends on unknown service {dep}")
            if cond.get("condition") == "service_healthy":
                check("healthcheck" in services.get(dep, {}),
                      f"{where}: waits for {dep} healthy, but {dep} has no healthcheck")
        if "hbake" not in str(svc.get("image", "")):
            continue
        cmd = svc.get("command") or []
        grace = seconds(svc.get("stop_grace_period", "10s"))
        opts = check_daemon(where, cmd, grace)
        roles[name] = opts.get("--role", "all")
        check("healthcheck" in svc, f"{where}: no healthcheck")
        port = opts.get("--listen", "127.0.0.1:8080").rsplit(":", 1)[1]
        test = " ".join(map(str, svc.get("healthcheck", {}).get("test", [])))
        check(f":{port}/" in test, f"{where}: healthcheck does not probe the --listen port {port}")
        scheme = "https" if "--tls-cert" in opts else "http"
        check(f"{scheme}://" in test, f"{where}: healthcheck should use {scheme}://")
        env = svc.get("environment") or {}
        if "PGPASSWORD_FILE" in env:
            sname = os.path.basename(env["PGPASSWORD_FILE"])
            check(sname in [s if isinstance(s, str) else s.get("source")
                            for s in svc.get("secrets", [])],
                  f"{where}: PGPASSWORD_FILE names secret {sname}, not given to the service")
        store = opts.get("--store", "")
        check(not re.match(r"postgres(ql)?://[^/@]*:[^/@]*@", store),
              f"{where}: the --store URL carries a password")
        check("hbake-data:/var/lib/hbake" in svc.get("volumes", []),
              f"{where}: does not mount the shared data volume")
    check(list(roles.values()).count("api") == 1, "compose: not exactly one api service")
    check(list(roles.values()).count("worker") == 2, "compose: not exactly two worker services")
    pg = services.get("postgres", {})
    check(str(pg.get("image", "")).startswith("postgres:15"), "compose: postgres is not 15")
    api = [s for n, s in services.items() if roles.get(n) == "api"]
    if api:
        check(any("8443" in str(p) for p in api[0].get("ports", [])),
              "compose: the api does not publish 8443")


# --- Kubernetes -----------------------------------------------------------------------------

def matches(selector, labels):
    return all(labels.get(k) == v for k, v in (selector or {}).items())


def k8s_checks():
    kdir = os.path.join(DEPLOY, "k8s")
    objs = []
    for f in sorted(glob.glob(os.path.join(kdir, "*.yaml"))):
        for d in yaml.safe_load_all(open(f)):
            if d:
                objs.append((os.path.basename(f), d))
    by_kind = {}
    for f, d in objs:
        by_kind.setdefault(d["kind"], []).append((f, d))
        if d["kind"] not in ("Namespace", "Kustomization"):
            check(d["metadata"].get("namespace") == "hbake",
                  f"k8s/{f}: {d['kind']} {d['metadata']['name']} is not in namespace hbake")
    kust = by_kind.get("Kustomization", [(None, {"resources": []})])[0][1]
    files = {os.path.basename(f) for f in glob.glob(os.path.join(kdir, "*.yaml"))} - {
        "kustomization.yaml"}
    check(set(kust["resources"]) == files,
          f"k8s/kustomization.yaml: resources {sorted(kust['resources'])} != files {sorted(files)}")
    secrets = {d["metadata"]["name"]: set((d.get("stringData") or {}) | (d.get("data") or {}))
               for _, d in by_kind.get("Secret", [])}
    cms = {d["metadata"]["name"]: set(d.get("data") or {}) for _, d in by_kind.get("ConfigMap", [])}
    pvcs = {d["metadata"]["name"]: d for _, d in by_kind.get("PersistentVolumeClaim", [])}
    for name, pvc in pvcs.items():
        check("ReadWriteMany" in pvc["spec"]["accessModes"], f"k8s: PVC {name} is not ReadWriteMany")
    for name, keys in secrets.items():
        for _, d in by_kind["Secret"]:
            if d["metadata"]["name"] == name:
                for k, v in (d.get("stringData") or {}).items():
                    check("CHANGE-ME" in v, f"k8s: Secret {name}/{k} is not marked as a placeholder")
    deployments = {d["metadata"]["name"]: (f, d) for f, d in by_kind.get("Deployment", [])}
    roles = {}
    for name, (f, d) in deployments.items():
        where = f"k8s/{f}: {name}"
        spec = d["spec"]
        tpl = spec["template"]
        labels = tpl["metadata"]["labels"]
        check(matches(spec["selector"]["matchLabels"], labels),
              f"{where}: selector does not match the pod labels")
        pod = tpl["spec"]
        grace = pod.get("terminationGracePeriodSeconds", 30)
        sc = pod.get("securityContext", {})
        check(sc.get("runAsNonRoot") is True and sc.get("runAsUser") == 10001,
              f"{where}: pod does not run as uid 10001 (non-root)")
        vols = {v["name"]: v for v in pod.get("volumes", [])}
        for c in pod["containers"]:
            env = {e["name"]: e for e in c.get("env", [])}
            for e in env.values():
                ref = e.get("valueFrom", {})
                if "secretKeyRef" in ref:
                    r = ref["secretKeyRef"]
                    check(r["key"] in secrets.get(r["name"], set()),
                          f"{where}: env {e['name']}: Secret {r['name']} has no key {r['key']}")
                if "configMapKeyRef" in ref:
                    r = ref["configMapKeyRef"]
                    check(r["key"] in cms.get(r["name"], set()),
                          f"{where}: env {e['name']}: ConfigMap {r['name']} has no key {r['key']}")
            args = c.get("args", [])
            for a in args:
                for var in re.findall(r"\$\(([A-Z_]+)\)", a):
                    check(var in env, f"{where}: $({var}) in args is not in env")
            opts = check_daemon(where, args, grace, data_dir="/var/lib/hbake")
            roles[name] = opts.get("--role", "all")
            check("PGPASSWORD" in env, f"{where}: no PGPASSWORD from the Secret")
            ports = {p.get("name"): p["containerPort"] for p in c.get("ports", [])}
            listen_port = int(opts.get("--listen", "127.0.0.1:8080").rsplit(":", 1)[1])
            check(listen_port in ports.values(), f"{where}: --listen port {listen_port} not declared")
            for probe, path in (("readinessProbe", "/readyz"), ("livenessProbe", "/livez")):
                p = c.get(probe)
                if not check(p is not None, f"{where}: no {probe}"):
                    continue
                g = p["httpGet"]
                check(g["path"] == path, f"{where}: {probe} is not on {path}")
                port = ports.get(g["port"], g["port"])
                check(port == listen_port, f"{where}: {probe} port {g['port']} != --listen")
                check((g.get("scheme", "HTTP") == "HTTPS") == ("--tls-cert" in opts),
                      f"{where}: {probe} scheme does not match TLS on the daemon")
            csc = c.get("securityContext", {})
            check(csc.get("readOnlyRootFilesystem") is True and
                  csc.get("allowPrivilegeEscalation") is False,
                  f"{where}: container is not read-only / no-privilege-escalation")
            mounts = {m["mountPath"]: m["name"] for m in c.get("volumeMounts", [])}
            for m in c.get("volumeMounts", []):
                check(m["name"] in vols, f"{where}: mount {m['mountPath']} names no volume")
            dd = mounts.get(opts.get("--data-dir"))
            check(dd and "persistentVolumeClaim" in vols.get(dd, {}) and
                  vols[dd]["persistentVolumeClaim"]["claimName"] in pvcs,
                  f"{where}: --data-dir is not the shared PVC")
            pf_dir = os.path.dirname(opts.get("--port-file", ""))
            check(pf_dir in mounts, f"{where}: --port-file dir {pf_dir} is not a writable mount")
            check("/var/cache/hbake" in mounts, f"{where}: no writable kernel cache mount")
            if roles[name] == "worker":
                lim = c.get("resources", {}).get("limits", {})
                check(str(lim.get("nvidia.com/gpu")) == "1", f"{where}: no nvidia.com/gpu: 1 limit")
    check(sorted(roles.values()) == ["api", "worker"], f"k8s: roles {roles} are not one api, one worker")
    pods = {roles[n]: d["spec"]["template"]["metadata"]["labels"] for n, (f, d) in deployments.items()}
    for f, svc in by_kind.get("Service", []):
        sel = svc["spec"]["selector"]
        check(matches(sel, pods.get("api", {})) and not matches(sel, pods.get("worker", {})),
              f"k8s/{f}: Service {svc['metadata']['name']} does not select the api pods only")
        api_c = [d for n, (ff, d) in deployments.items() if roles[n] == "api"][0]
        names = {p.get("name") for c in api_c["spec"]["template"]["spec"]["containers"]
                 for p in c.get("ports", [])}
        for p in svc["spec"]["ports"]:
            check(p["targetPort"] in names or isinstance(p["targetPort"], int),
                  f"k8s/{f}: targetPort {p['targetPort']} is no container port name")
    for f, pdb in by_kind.get("PodDisruptionBudget", []):
        sel = pdb["spec"]["selector"]["matchLabels"]
        check(matches(sel, pods.get("worker", {})) and not matches(sel, pods.get("api", {})),
              f"k8s/{f}: PDB does not select the workers only")
    np_roles = set()
    for f, np in by_kind.get("NetworkPolicy", []):
        sel = np["spec"]["podSelector"]["matchLabels"]
        hit = [r for r, l in pods.items() if matches(sel, l)]
        check(len(hit) == 1, f"k8s/{f}: NetworkPolicy {np['metadata']['name']} selects {hit}")
        np_roles.update(hit)
        egress_ports = {p["port"] for e in np["spec"].get("egress", []) for p in e.get("ports", [])}
        check(egress_ports == {5432, 53},
              f"k8s/{f}: {np['metadata']['name']} egress ports {egress_ports} != PostgreSQL + DNS")
    check(np_roles == {"api", "worker"}, f"k8s: NetworkPolicies cover {np_roles}")
    tas = {d["metadata"]["name"]: d for _, d in by_kind.get("TriggerAuthentication", [])}
    for name, ta in tas.items():
        for ref in ta["spec"].get("secretTargetRef", []):
            check(ref["key"] in secrets.get(ref["name"], set()),
                  f"k8s: TriggerAuthentication {name}: Secret {ref['name']} has no key {ref['key']}")
    for f, so in by_kind.get("ScaledObject", []):
        target = so["spec"]["scaleTargetRef"]["name"]
        check(roles.get(target) == "worker", f"k8s/{f}: ScaledObject targets {target}, not the workers")
        for t in so["spec"]["triggers"]:
            check(t["type"] == "postgresql", f"k8s/{f}: trigger {t['type']} is not postgresql")
            check(t.get("authenticationRef", {}).get("name") in tas,
                  f"k8s/{f}: authenticationRef names no TriggerAuthentication")
            check(re.search(r"FROM jobs WHERE state IN \('queued', ?'running'\)",
                            t["metadata"].get("query", "")) is not None,
                  f"k8s/{f}: the query does not count queued and running jobs")
            check("targetQueryValue" in t["metadata"], f"k8s/{f}: no targetQueryValue")


def docs_checks():
    """docs/deploy.md's metrics table lists exactly what /metrics exports (service/metrics.cpp),
    and the systemd unit reloads the certificate the way the docs say (SIGHUP)."""
    source = open(os.path.join(ROOT, "server/service/metrics.cpp")).read()
    exported = set(re.findall(r"# TYPE (hbake_[a-z_]+)", source))
    docs = open(os.path.join(ROOT, "docs/deploy.md")).read()
    section = docs.split("## Metrics", 1)[-1].split("\n## ", 1)[0]
    listed = set(re.findall(r"^\| `(hbake_[a-z_]+)`", section, re.M))
    check(exported and exported == listed,
          f"docs/deploy.md Metrics: lists {sorted(listed - exported)} that /metrics does not "
          f"export, misses {sorted(exported - listed)}")
    unit = open(os.path.join(DEPLOY, "systemd/hbaked.service")).read()
    check(re.search(r"^ExecReload=/bin/kill -HUP \$MAINPID$", unit, re.M) is not None,
          "deploy/systemd/hbaked.service: no ExecReload sending SIGHUP (docs/deploy.md, TLS)")


def main():
    systemd_checks()
    docs_checks()
    stages = dockerfile_checks()
    compose_checks(stages)
    k8s_checks()
    for f in failures:
        print("FAIL", f)
    print(f"validate.py: {checked - len(failures)} of {checked} checks passed"
          f" (hbaked flags from {FLAGS_FROM})")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
