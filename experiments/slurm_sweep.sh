#!/bin/bash
# A `jaxarray sweep` over several processes (jax.distributed): under SLURM, or N processes on this machine.
#
#   sbatch experiments/slurm_sweep.sh OUT [jaxarray sweep options...]
#       one JAX process per SLURM task (`srun jaxarray sweep --distributed`): JAX reads the coordinator,
#       the process count and each process's id from SLURM; OUT must be on a file system process 0's node
#       writes (only process 0 reads and writes it). Change the #SBATCH lines below or override them on
#       the command line (sbatch --nodes=4 ...).
#   LAUNCHER=local NPROC=2 experiments/slurm_sweep.sh OUT [options...]
#       the same sweep as NPROC local processes (--coordinator 127.0.0.1:PORT --num-processes NPROC
#       --process-id i), e.g. to try a setup before submitting it; a free PORT is picked unless given.
#
# Environment: LAUNCHER (slurm | local; default: slurm inside a SLURM job, else local), NPROC (local: number
# of processes, default 2), PORT (local: coordinator port), GRACE (local: seconds the others may take to stop
# after one failed, default 30), JAXARRAY (the command, default `jaxarray`;
# e.g. "python -m jaxarray.cli"), VENV (a virtual environment to activate first), JAX_COMPILATION_CACHE_DIR
# (reuse compiled programs; user guide §5), XLA_FLAGS (CPU devices per process, e.g.
# --xla_force_host_platform_device_count=8; pays for rigid panels only).
# The sweep is started with --resume, so resubmitting the same command continues an interrupted sweep.
# Exit code: that of process 0 (the others agree with it), else the first failing one; 2 for bad usage.
#
#SBATCH --job-name=jaxarray-sweep
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=1          # one JAX process per node on CPU nodes; on GPU nodes one per GPU (=4 below)
##SBATCH --gpus-per-node=4           # GPU nodes: enable this line (JAX gives each task its own GPU)
#SBATCH --time=04:00:00
set -euo pipefail

if [[ ${1:-} == -h || ${1:-} == --help ]]; then
    sed -n '2,/^#SBATCH/{/^#SBATCH/d;s/^# \{0,1\}//;p}' "$0"
    exit 0
fi
if [[ $# -lt 1 || $1 == -* ]]; then
    echo "usage: $0 OUT [jaxarray sweep options...]   (LAUNCHER=local NPROC=N for local processes)" >&2
    exit 2
fi
out=$1
shift
if [[ -n ${VENV:-} ]]; then . "$VENV/bin/activate"; fi
read -r -a cmd <<< "${JAXARRAY:-jaxarray}"
launcher=${LAUNCHER:-$([[ -n ${SLURM_JOB_ID:-} ]] && echo slurm || echo local)}

case $launcher in
slurm)
    exec srun --kill-on-bad-exit=1 "${cmd[@]}" sweep --distributed --resume --out "$out" "$@"
    ;;
local)
    nproc=${NPROC:-2}
    if ! [[ $nproc =~ ^[1-9][0-9]*$ ]]; then
        echo "error: NPROC = '$nproc' must be an integer >= 1" >&2
        exit 2
    fi
    port=${PORT:-$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')}
    pids=()
    cleanup() {  # SIGTERM, then SIGKILL: a process waiting in a collective may not react to SIGTERM
        local p
        for p in "${pids[@]}"; do [[ -n $p ]] && kill "$p" 2>/dev/null; done
        sleep 2
        for p in "${pids[@]}"; do [[ -n $p ]] && kill -9 "$p" 2>/dev/null; done
        return 0
    }
    trap cleanup EXIT
    trap 'cleanup; exit 130' INT TERM
    for ((i = 0; i < nproc; i++)); do
        "${cmd[@]}" sweep --coordinator "127.0.0.1:$port" --num-processes "$nproc" --process-id "$i" \
            --resume --out "$out" "$@" &
        pids+=($!)
    done
    # Wait for all; once one has failed, give the others GRACE seconds (they normally stop by themselves
    # with the same error) before ending them, instead of JAX's heartbeat timeout of 100 s.
    codes=() failed_at=
    while :; do
        alive=0
        for i in "${!pids[@]}"; do
            p=${pids[$i]}
            [[ -z $p ]] && continue
            if kill -0 "$p" 2>/dev/null; then alive=1; continue; fi
            wait "$p" && codes[i]=0 || codes[i]=$?
            pids[i]=
            if ((codes[i] != 0)) && [[ -z $failed_at ]]; then failed_at=$SECONDS; fi
        done
        ((alive)) || break
        if [[ -n $failed_at ]] && ((SECONDS - failed_at > ${GRACE:-30})); then cleanup; fi
        sleep 0.2
    done
    trap - EXIT
    rc=${codes[0]}
    for c in "${codes[@]}"; do
        if ((rc == 0 && c != 0)); then rc=$c; fi
    done
    exit "$rc"
    ;;
*)
    echo "error: LAUNCHER = '$launcher' must be slurm or local" >&2
    exit 2
    ;;
esac
