#!/usr/bin/env bash
# A one-node SLURM cluster on this machine, for `make test-cluster`:
#   local_slurm.sh install   Debian's slurm-wlm and munge, if missing (apt-get, as root or through sudo)
#   local_slurm.sh start     munged, slurmctld and slurmd on localhost, every file under $DIR
#   local_slurm.sh env       the variables a client needs (SLURM_CONF), to eval
#   local_slurm.sh stop      the three daemons
# DIR defaults to build/slurm. The daemons run as the calling user (root here: slurmd must be
# root to start jobs as their owner). Nothing under /etc is changed.
set -euo pipefail
cd "$(dirname "$0")/../.."
DIR=${SLURM_DIR:-$PWD/build/slurm}
CTLDPORT=${SLURM_CTLD_PORT:-6917}
DPORT=${SLURM_D_PORT:-6918}
CONF=$DIR/slurm.conf

die() { echo "local_slurm: $*" >&2; exit 1; }

install() {
  local missing=()
  for p in slurm-wlm munge; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "local_slurm: installing ${missing[*]}"
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}"
  fi
}

running() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

start() {
  command -v slurmctld >/dev/null || die "slurmctld not found: run '$0 install' first"
  mkdir -p "$DIR"/{munge,state,spool}
  chmod 700 "$DIR/munge"
  # munge: its own key and socket under DIR (the Debian key is root's, 0600 munge)
  if [ ! -f "$DIR/munge/munge.key" ]; then
    dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1024 count=1 status=none
    chmod 400 "$DIR/munge/munge.key"
  fi
  if ! running "$DIR/munge/munged.pid"; then
    munged --force --key-file="$DIR/munge/munge.key" --socket="$DIR/munge/munge.socket" \
           --pid-file="$DIR/munge/munged.pid" --log-file="$DIR/munge/munged.log" \
           --seed-file="$DIR/munge/munged.seed" \
      || die "munged did not start: $(tail -n 5 "$DIR/munge/munged.log" 2>/dev/null)"
  fi
  local host cpus mem
  host=$(hostname -s)
  cpus=$(nproc)
  mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 * 9 / 10 ))
  sed -e "s|@DIR@|$DIR|g" -e "s|@HOST@|$host|g" -e "s|@CPUS@|$cpus|g" -e "s|@MEM@|$mem|g" \
      -e "s|@USER@|$(id -un)|g" -e "s|@CTLDPORT@|$CTLDPORT|g" -e "s|@DPORT@|$DPORT|g" \
      workflow/cluster/slurm.conf.in > "$CONF.tmp" && mv "$CONF.tmp" "$CONF"
  # slurm looks for cgroup.conf and plugstack.conf beside slurm.conf
  : > "$DIR/plugstack.conf"
  export SLURM_CONF=$CONF
  running "$DIR/slurmctld.pid" || slurmctld -f "$CONF" || die "slurmctld did not start: $(tail -n 5 "$DIR/slurmctld.log")"
  running "$DIR/slurmd.pid" || slurmd -f "$CONF" || die "slurmd did not start: $(tail -n 5 "$DIR/slurmd.log")"
  for _ in $(seq 1 60); do
    if sinfo -h -o "%T" 2>/dev/null | grep -qE "^(idle|mixed|allocated)"; then
      echo "local_slurm: up ($host, $cpus CPUs, ${mem} MB; SLURM_CONF=$CONF)"
      return 0
    fi
    sleep 1
  done
  die "the node did not come up within 60 s: $(sinfo 2>&1 | tail -n 3); slurmd.log: $(tail -n 5 "$DIR/slurmd.log")"
}

stop() {
  for f in "$DIR/slurmd.pid" "$DIR/slurmctld.pid" "$DIR/munge/munged.pid"; do
    if running "$f"; then kill "$(cat "$f")"; fi
  done
  echo "local_slurm: stopped"
}

case "${1:-}" in
  install) install ;;
  start) start ;;
  stop) stop ;;
  env) echo "export SLURM_CONF=$CONF" ;;
  *) die "usage: $0 install|start|stop|env" ;;
esac
