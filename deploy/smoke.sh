#!/usr/bin/env bash
# deploy/smoke.sh [--json OUT] [--offline]: run deploy/compose.yaml for real on this machine.
#
#  1. installs what is missing (docker.io, docker-compose, debootstrap; apt-get, as root);
#  2. starts dockerd when no engine answers, and at the end stops that one (no other) and
#     undoes what it changed on the host (iptables chains and rules, the FORWARD policy,
#     net.ipv4.ip_forward, the docker0 link);
#  3. builds the images with `compose build`: on python:3.11-slim when it is here or can
#     be pulled, otherwise registry-free (deploy/offline-image.sh: debootstrap base and a
#     wheelhouse built with this machine's pip); --offline skips the pull attempt;
#  4. `compose up`, waits for the bridge's verdict, checks that every service is healthy;
#  5. fault check: kills the decider's process mid-episode (a crash: `docker kill` would
#     count as a manual stop, which Docker's restart policy leaves alone), requires the
#     FSM to publish a fail-safe BehaviorState within its decision_timeout (+ two heartbeat
#     periods and 0.5 s of scheduling slack), `restart: unless-stopped` to bring the decider
#     back healthy, and the next episode to succeed;
#  6. `compose down -v`, then writes OUT:
#     {"success", "verdict", "healthy", "seconds", "fault", "images", "timings", ...}.
# Exit 0 on success. Containers, networks and volumes of the project giveway-smoke and a
# dockerd it started are gone afterwards; the images stay (the next run builds from cache).
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/.." && pwd)
JSON_OUT="" OFFLINE=0
while [ $# -gt 0 ]; do
    case "$1" in
    --json) JSON_OUT=$(realpath -m "$2"); shift 2 ;;
    --offline) OFFLINE=1; shift ;;
    -h | --help) sed -n '2,21p' "$0"; exit 0 ;;
    *) echo "smoke.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
cd "$ROOT"

# One run at a time on a machine (checkouts side by side, CI jobs): they would share the
# project, its subnet and the dockerd one of them started.
exec 9>"${GIVEWAY_SMOKE_LOCK:-/tmp/giveway-smoke.lock}"
if ! flock -n 9; then
    echo "[smoke] another smoke run holds the lock; waiting (up to 30 min)" >&2
    flock -w 1800 9 || { echo "smoke.sh: still locked after 30 min" >&2; exit 1; }
fi

PROJECT=${GIVEWAY_SMOKE_PROJECT:-giveway-smoke}
FILE=deploy/compose.yaml
RUNTIME_IMAGE=giveway:0.1.0
SIM_IMAGE=giveway-sim:0.1.0
OFFLINE_BASE=giveway-base:bookworm
KILL_AFTER_S=${GIVEWAY_SMOKE_KILL_AFTER:-2}  # [s] after the fault episode's first FSM state
WORK=$(mktemp -d /tmp/giveway-smoke.XXXXXX)
START=$(date +%s.%N)
DOCKERD_PID="" UP=0 PROBE="" COMPOSE_VERSION="" BUILD_PATH=""
declare -a PROBLEMS=() COMPOSE=()
declare -A T=()  # step -> seconds

now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }
say() { printf '[smoke %s] %s\n' "$(date +%T)" "$*" >&2; }
problem() { PROBLEMS+=("$*"); say "PROBLEM: $*"; }
compose() { "${COMPOSE[@]}" -p "$PROJECT" -f "$FILE" "$@"; }
container() {  # the container id of a compose service (stopped ones too)
    docker ps -aq --filter "label=com.docker.compose.project=$PROJECT" \
        --filter "label=com.docker.compose.service=$1" | sed -n 1p
}
epoch() { date -d "$1" +%s.%N; }  # RFC 3339 (docker's timestamps) -> seconds
# Pipelines read their input to the end: with pipefail, a reader that stops early (head,
# grep -q) fails the writer with SIGPIPE.
logs_have() {  # logs_have PATTERN DOCKER-LOGS-ARGS...: whether those logs hold PATTERN
    local pattern=$1
    shift
    [ "$(docker logs "$@" 2>&1 | grep -c -- "$pattern")" -gt 0 ]
}

# A dockerd started here changes the host: iptables chains and rules, the FORWARD policy,
# net.ipv4.ip_forward, the docker0 link. What it changed is put back after it stops.
HOST_BEFORE=""
host_snapshot() {
    local t
    HOST_BEFORE="forward=$(sysctl -n net.ipv4.ip_forward 2>/dev/null)"
    HOST_BEFORE+=" docker0=$(ip link show docker0 >/dev/null 2>&1 && echo 1 || echo 0)"
    if command -v iptables >/dev/null; then
        HOST_BEFORE+=" policy=$(iptables -S FORWARD 2>/dev/null | awk '$1 == "-P" { print $3 }')"
        for t in filter nat; do
            HOST_BEFORE+=" $t=$(iptables -t "$t" -S 2>/dev/null | grep -c '^-N DOCKER' || true)"
        done
    fi
}
host_restore() {
    local t rule chain
    declare -A was
    for kv in $HOST_BEFORE; do was[${kv%%=*}]=${kv#*=}; done
    if command -v iptables >/dev/null; then
        for t in filter nat; do
            [ "${was[$t]:-1}" = 0 ] || continue
            iptables -t "$t" -S 2>/dev/null | grep -E '^-A .*(DOCKER|docker0)' | sed 's/^-A /-D /' \
                | while read -r rule; do
                    # shellcheck disable=SC2086
                    iptables -t "$t" $rule
                done
            for chain in $(iptables -t "$t" -S 2>/dev/null | awk '$1 == "-N" && $2 ~ /^DOCKER/ { print $2 }'); do
                iptables -t "$t" -F "$chain" && iptables -t "$t" -X "$chain"
            done
        done
        [ -z "${was[policy]:-}" ] || iptables -P FORWARD "${was[policy]}"
    fi
    [ -z "${was[forward]:-}" ] || sysctl -qw net.ipv4.ip_forward="${was[forward]}"
    [ "${was[docker0]:-1}" = 1 ] || ip link delete docker0 2>/dev/null || true
}

# -- teardown: runs on every exit ------------------------------------------------------
finish() {
    local rc=$? t
    set +e
    t=$(now)
    [ -n "$PROBE" ] && docker rm -f "$PROBE" >/dev/null 2>&1
    if [ "$UP" -eq 1 ]; then
        for svc in $(compose config --services 2>/dev/null); do
            id=$(container "$svc")
            [ -n "$id" ] && docker logs -t "$id" >"$WORK/log-$svc.txt" 2>&1
        done
        compose down -v --remove-orphans --timeout 10 >"$WORK/down.log" 2>&1 \
            || problem "compose down failed: $(tail -3 "$WORK/down.log")"
    fi
    left=()
    if docker info >/dev/null 2>&1; then
        label="label=com.docker.compose.project=$PROJECT"
        for c in $(docker ps -aq --filter "$label") $(docker ps -aq --filter "label=giveway.smoke=$PROJECT"); do
            left+=("container $c")
        done
        for n in $(docker network ls -q --filter "$label"); do left+=("network $n"); done
        for v in $(docker volume ls -q --filter "$label"); do left+=("volume $v"); done
    fi
    T[teardown]=$(since "$t")
    if [ -n "$DOCKERD_PID" ]; then
        kill -TERM "$DOCKERD_PID" 2>/dev/null
        for _ in $(seq 60); do kill -0 "$DOCKERD_PID" 2>/dev/null || break; sleep 0.5; done
        if kill -0 "$DOCKERD_PID" 2>/dev/null; then
            kill -KILL "$DOCKERD_PID"; left+=("dockerd $DOCKERD_PID (killed)")
        fi
        wait "$DOCKERD_PID" 2>/dev/null
        host_restore
    fi
    [ ${#left[@]} -eq 0 ] || problem "left behind: ${left[*]}"
    [ "$rc" -eq 0 ] || [ ${#PROBLEMS[@]} -gt 0 ] || problem "smoke.sh stopped early (exit $rc)"
    report "$(printf '%s\n' "${PROBLEMS[@]}")" "$(printf '%s\n' "${left[@]}")"
    local ok=$?
    if [ "$ok" -ne 0 ]; then
        say "logs of the failed run: $WORK"
    else
        rm -rf "$WORK"
    fi
    exit "$ok"
}

report() {  # the JSON report; exit status 0 when every check passed
    local timings="" k
    for k in "${!T[@]}"; do timings+="$k=${T[$k]}"$'\n'; done
    PROBLEMS_TEXT=$1 LEFT_TEXT=$2 TIMINGS=$timings WORK=$WORK START=$START JSON_OUT=$JSON_OUT \
    COMPOSE_VERSION=$COMPOSE_VERSION BUILD_PATH=${BUILD_PATH:-} BASE=${GIVEWAY_BASE_IMAGE:-} \
    python3 - <<'PY'
import json, os, sys, time
from pathlib import Path

work = Path(os.environ["WORK"])
def load(name, default):
    p = work / name
    return json.loads(p.read_text()) if p.is_file() else default
problems = [l for l in os.environ["PROBLEMS_TEXT"].splitlines() if l]
first = load("episode-1.json", {})
fault = load("fault.json", {})
images = load("images.json", {})
report = {
    "success": not problems,
    "verdict": first.get("verdict", {}),
    "healthy": load("healthy.json", []),
    "seconds": round(time.time() - float(os.environ["START"]), 1),
    "fault": fault,
    "episodes": [load(f"episode-{k}.json", None) for k in (1, 2, 3)],
    "images": images,
    "timings": dict(
        (k, float(v)) for k, v in (l.split("=") for l in os.environ["TIMINGS"].splitlines() if l)
    ),
    "build": {"path": os.environ["BUILD_PATH"], "base": os.environ["BASE"]},
    "compose": os.environ["COMPOSE_VERSION"],
    "problems": problems,
    "left_behind": [l for l in os.environ["LEFT_TEXT"].splitlines() if l],
}
text = json.dumps(report, indent=2)
if os.environ["JSON_OUT"]:
    Path(os.environ["JSON_OUT"]).write_text(text + "\n")
print(text)
sys.exit(0 if report["success"] else 1)
PY
}
trap finish EXIT

# -- 1. tools -------------------------------------------------------------------------
apt_install() {
    [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null \
        || { echo "smoke.sh: $* missing; install them (apt-get as root)" >&2; exit 1; }
    say "apt-get install $*"
    apt-get update -q >"$WORK/apt.log" 2>&1 \
        && DEBIAN_FRONTEND=noninteractive apt-get install -y -q -o DPkg::Lock::Timeout=300 "$@" \
            >>"$WORK/apt.log" 2>&1 \
        || { tail -20 "$WORK/apt.log" >&2; exit 1; }
}
t=$(now)
missing=()
{ command -v dockerd >/dev/null && command -v docker >/dev/null; } || missing+=(docker.io)
if ! docker compose version >/dev/null 2>&1 && ! command -v docker-compose >/dev/null; then
    missing+=(docker-compose)
fi
[ ${#missing[@]} -eq 0 ] || apt_install "${missing[@]}"
if docker compose version >/dev/null 2>&1; then COMPOSE=(docker compose); else COMPOSE=(docker-compose); fi
COMPOSE_VERSION=$("${COMPOSE[@]}" version 2>/dev/null | sed -n 1p)
T[install]=$(since "$t")

# -- 2. engine --------------------------------------------------------------------------
t=$(now)
if ! docker info >/dev/null 2>&1; then
    [ "$(id -u)" -eq 0 ] || { problem "no Docker engine answers and starting dockerd needs root"; exit 1; }
    say "starting dockerd"
    host_snapshot
    dockerd 9>&- >"$WORK/dockerd.log" 2>&1 &
    DOCKERD_PID=$!
    for _ in $(seq 120); do docker info >/dev/null 2>&1 && break; sleep 0.5; done
    docker info >/dev/null 2>&1 || { problem "dockerd did not come up: $(tail -3 "$WORK/dockerd.log")"; exit 1; }
fi
T[dockerd]=$(since "$t")
if [ -n "$(docker ps -aq --filter "label=com.docker.compose.project=$PROJECT")" ]; then
    problem "project $PROJECT exists (an earlier run?): ${COMPOSE[*]} -p $PROJECT -f $FILE down -v"
    exit 1
fi

# -- 3. images --------------------------------------------------------------------------
t=$(now)
if [ -n "${GIVEWAY_BASE_IMAGE:-}" ]; then
    BUILD_PATH=given
elif docker image inspect python:3.11-slim >/dev/null 2>&1 \
    || { [ "$OFFLINE" -eq 0 ] && say "docker pull python:3.11-slim" \
         && timeout 120 docker pull -q python:3.11-slim >/dev/null 2>&1; }; then
    BUILD_PATH=registry GIVEWAY_BASE_IMAGE=python:3.11-slim
else
    BUILD_PATH=registry-free GIVEWAY_BASE_IMAGE=$OFFLINE_BASE
    say "no base image from a registry: registry-free build"
    if ! docker image inspect "$OFFLINE_BASE" >/dev/null 2>&1 && ! command -v debootstrap >/dev/null; then
        apt_install debootstrap
    fi
    GIVEWAY_BASE_IMAGE=$OFFLINE_BASE bash deploy/offline-image.sh --no-images \
        || { problem "deploy/offline-image.sh failed"; exit 1; }
fi
export GIVEWAY_BASE_IMAGE
T[base_and_wheels]=$(since "$t")
t=$(now)
# One service per target: the others use the same two images (compose v1 would build,
# and send the build context, once per service).
build_services=$(awk '/^  [a-z][a-z0-9-]*:$/ { svc = $1; sub(":", "", svc) }
    /^      target: / { if (!seen[$2]++) print svc }' "$FILE")
say "compose build ${build_services//$'\n'/ } (BASE=$GIVEWAY_BASE_IMAGE, $COMPOSE_VERSION)"
# shellcheck disable=SC2086
compose build $build_services >"$WORK/build.log" 2>&1 \
    || { tail -30 "$WORK/build.log" >&2; problem "compose build failed"; exit 1; }
T[build]=$(since "$t")
rt=$(docker image inspect -f '{{.Size}}' "$RUNTIME_IMAGE") sim=$(docker image inspect -f '{{.Size}}' "$SIM_IMAGE")
printf '{"%s": %s, "%s": %s, "runtime_smaller_than_sim": %s}\n' "$RUNTIME_IMAGE" "$rt" "$SIM_IMAGE" "$sim" \
    "$(awk -v r="$rt" -v s="$sim" 'BEGIN { printf "%.3f", 1 - r / s }')" >"$WORK/images.json"
say "images: $RUNTIME_IMAGE $((rt / 1000000)) MB, $SIM_IMAGE $((sim / 1000000)) MB"

# -- 4. up, first episode, health ------------------------------------------------------
wait_exit() {  # wait_exit CONTAINER TIMEOUT -> its exit code
    timeout "$2" docker wait "$1" 2>/dev/null || echo timeout
}
episode() {  # episode K CONTAINER FROM: the bridge's verdict.json and VERDICT line -> episode-K.json
    local k=$1 id=$2 from=$3 code
    code=$(wait_exit "$id" 900)
    docker cp "$id:/var/lib/giveway/scenario/verdict.json" "$WORK/verdict-$k.json" 2>/dev/null || true
    docker logs --since "$from" "$id" 2>&1 | grep '^VERDICT' | tail -1 >"$WORK/verdict-$k.txt" || true
    K=$k CODE=$code SECONDS_=$(since "$from_epoch") WORK=$WORK python3 - <<'PY'
import json, os
from pathlib import Path
w, k = Path(os.environ["WORK"]), os.environ["K"]
v = w / f"verdict-{k}.json"
data = json.loads(v.read_text()) if v.is_file() else {}
line = (w / f"verdict-{k}.txt").read_text().strip()
fresh = bool(line)  # a VERDICT line since this run started: the file is this run's
out = {
    "episode": int(k),
    "success": bool(fresh and data.get("success")),
    "verdict": data.get("verdict", {}) if fresh else {},
    "line": line.splitlines()[0] if line else "",
    "bridge_exit": os.environ["CODE"],
    "seconds": float(os.environ["SECONDS_"]),
}
(w / f"episode-{k}.json").write_text(json.dumps(out))
PY
}

t=$(now) from_epoch=$t
from=$(date -u +%Y-%m-%dT%H:%M:%S.%NZ)
UP=1
say "compose up"
compose up -d >"$WORK/up.log" 2>&1 || { tail -20 "$WORK/up.log" >&2; problem "compose up failed"; exit 1; }
T[up_returned]=$(since "$t")
bridge=$(container bridge)
[ -n "$bridge" ] || { problem "no bridge container"; exit 1; }
episode 1 "$bridge" "$from"
T[up_to_verdict]=$(since "$t")
say "episode 1: $(cut -c1-100 "$WORK/verdict-1.txt")"
grep -q '"success": true' "$WORK/episode-1.json" || problem "episode 1 did not succeed"

healthy=() long=()
for svc in $(compose config --services); do
    id=$(container "$svc")
    has=$(docker inspect -f '{{if .State.Health}}yes{{end}}' "$id")
    [ -n "$has" ] || continue  # the one-shot jobs (scenario, bridge) have no health check
    long+=("$svc")
    state=$(docker inspect -f '{{.State.Health.Status}}' "$id")
    if [ "$state" = healthy ]; then healthy+=("$svc"); else problem "$svc is $state"; fi
done
printf '%s\n' "${healthy[@]}" | python3 -c 'import json,sys; print(json.dumps(sys.stdin.read().split()))' >"$WORK/healthy.json"
[ ${#long[@]} -ge 7 ] || problem "expected 7 long-running services with health checks, found ${#long[@]}: ${long[*]}"
say "healthy: ${healthy[*]}"

# -- 5. fault: the decider crashes mid-episode -----------------------------------------
fsm=$(container fsm) decider=$(container decider)
fsm_yaml=services/fsm/fsm.yaml
timeout_s=$(sed -n 's/^decision_timeout: *\([0-9.]*\).*/\1/p' "$fsm_yaml")
rate=$(sed -n 's/^heartbeat_rate: *\([0-9.]*\).*/\1/p' "$fsm_yaml")
limit=$(awk -v d="$timeout_s" -v r="$rate" 'BEGIN { printf "%.2f", d + 2 / r + 0.5 }')
network=$(docker inspect -f '{{range $k, $v := .NetworkSettings.Networks}}{{$k}}{{end}}' "$fsm")
endpoint=$(docker inspect -f '{{range .Config.Env}}{{println .}}{{end}}' "$fsm" | sed -n 's/^GIVEWAY_ZENOH_CONNECT=//p')
# A listener on the FSM's router: every BehaviorState, with docker's arrival time.
PROBE=$(docker run -d --name "$PROJECT-probe" --network "$network" --label "giveway.smoke=$PROJECT" \
    -e GIVEWAY_VEHICLE=ego -e GIVEWAY_ZENOH_MODE=client -e GIVEWAY_ZENOH_CONNECT="$endpoint" \
    "$RUNTIME_IMAGE" echo)
for _ in $(seq 60); do logs_have 'behavior/state' "$PROBE" && break; sleep 0.5; done
restarts0=$(docker inspect -f '{{.RestartCount}}' "$decider")

from=$(date -u +%Y-%m-%dT%H:%M:%S.%NZ) from_epoch=$(now)
docker start "$bridge" >/dev/null
for _ in $(seq 600); do logs_have '  FSM ' --since "$from" "$bridge" && break; sleep 0.2; done
sleep "$KILL_AFTER_S"
pid=$(docker inspect -f '{{.State.Pid}}' "$decider")
kill_at=$(now)
kill_iso=$(date -u -d "@$kill_at" +%Y-%m-%dT%H:%M:%S.%NZ)
kill -KILL "$pid"
say "killed the decider's process ($pid) mid-episode"
failsafe_at="" reason=""
for _ in $(seq 100); do
    line=$(docker logs -t --since "$kill_iso" "$PROBE" 2>&1 | grep 'behavior/state' \
        | grep 'fail-safe: stale decision' | sed -n 1p || true)
    if [ -n "$line" ]; then
        failsafe_at=$(epoch "${line%% *}")
        reason=$(sed -n 's/.*reason=\(fail-safe: [^;]*\).*/\1/p' <<<"$line")
        break
    fi
    sleep 0.2
done
back_at="" healthy_at=""
for _ in $(seq 240); do
    read -r running count health < <(docker inspect -f '{{.State.Running}} {{.RestartCount}} {{if .State.Health}}{{.State.Health.Status}}{{end}}' "$decider")
    if [ "$running" = true ] && [ "$count" -gt "$restarts0" ]; then
        [ -n "$back_at" ] || back_at=$(epoch "$(docker inspect -f '{{.State.StartedAt}}' "$decider")")
        if [ "$health" = healthy ]; then healthy_at=$(now); break; fi
    fi
    sleep 0.5
done
episode 2 "$bridge" "$from"
say "episode 2 (decider killed): $(cut -c1-100 "$WORK/verdict-2.txt")"

from=$(date -u +%Y-%m-%dT%H:%M:%S.%NZ) from_epoch=$(now)
docker start "$bridge" >/dev/null
episode 3 "$bridge" "$from"
say "episode 3 (after the restart): $(cut -c1-100 "$WORK/verdict-3.txt")"
docker rm -f "$PROBE" >/dev/null && PROBE=""

KILL_AT=$kill_at FAILSAFE_AT=$failsafe_at BACK_AT=$back_at HEALTHY_AT=$healthy_at LIMIT=$limit \
REASON=$reason TIMEOUT_S=$timeout_s WORK=$WORK python3 - <<'PY'
import json, os
from pathlib import Path
w = Path(os.environ["WORK"])
k = float(os.environ["KILL_AT"])
def after(name):
    v = os.environ[name]
    return round(float(v) - k, 2) if v else None
ep2 = json.loads((w / "episode-2.json").read_text())
ep3 = json.loads((w / "episode-3.json").read_text())
fault = {
    "killed": "decider (SIGKILL to its process, mid-episode)",
    "fail_safe_after_s": after("FAILSAFE_AT"),
    "fail_safe_limit_s": float(os.environ["LIMIT"]),
    "decision_timeout_s": float(os.environ["TIMEOUT_S"]),
    "fsm_reason": os.environ["REASON"],
    "restarted_after_s": after("BACK_AT"),
    "healthy_after_s": after("HEALTHY_AT"),
    "episode_with_fault": {"success": ep2["success"], "line": ep2["line"]},
    "next_episode_success": ep3["success"],
}
(w / "fault.json").write_text(json.dumps(fault))
PY
grep -q '"fail_safe_after_s": null' "$WORK/fault.json" && problem "no fail-safe BehaviorState after the decider was killed"
[ -n "$failsafe_at" ] && awk -v a="$failsafe_at" -v k="$kill_at" -v l="$limit" 'BEGIN { exit !(a - k > l) }' \
    && problem "the FSM failed safe $(awk -v a="$failsafe_at" -v k="$kill_at" 'BEGIN { printf "%.2f", a - k }') s after the kill (limit $limit s)"
[ -n "$back_at" ] || problem "the decider was not restarted"
[ -n "$healthy_at" ] || problem "the restarted decider did not become healthy"
grep -q '"success": true' "$WORK/episode-3.json" || problem "the episode after the restart did not succeed"
say "fault: $(cat "$WORK/fault.json")"
exit 0
