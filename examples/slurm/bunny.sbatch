#!/bin/bash
# The paper's bunny (bunny:70k, k = 3, 2.5 M unknowns; examples/bunny.toml) on a cluster:
# rank 0 assembles, drives the time loop and writes every file; all ranks share MUMPS's
# factorization and solves. Submit from the repository root:
#
#   sbatch examples/slurm/bunny.sbatch
#
# Outside Slurm the same script runs on one machine with mpirun (NP ranks, default 2),
# e.g. a short check: T_END=2e-5 MESH=bunny:5k ORDER=2 bash examples/slurm/bunny.sbatch
#
# Sizes (estimated in docs/results/mpi.md): at 16 ranks about 4 GiB of factors per rank,
# and rank 0, which also holds the mesh and the assembled matrix, about 16 GiB; about 42 s a
# step. Hence 8G per core below (rank 0 shares its node with 7 ranks of 4 GiB).
#SBATCH --job-name=fds-bunny
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=8
#SBATCH --cpus-per-task=1
#SBATCH --mem-per-cpu=8G
#SBATCH --time=48:00:00
#SBATCH --output=%x-%j.out
# SIGTERM 5 minutes before the time limit: rank 0 ends its step (about 42 s) and writes
# its checkpoint before Slurm's SIGKILL; resume it in the next job.
#SBATCH --signal=TERM@300
set -euo pipefail

# Site-specific module names: the MPI the binary was built against and MUMPS's runtime
# (BLAS, ScaLAPACK). On Debian-like nodes without modules the system packages suffice.
if command -v module >/dev/null 2>&1; then
  module load openmpi mumps openblas 2>/dev/null || true
fi
# One thread per rank: MPI ranks, not BLAS threads, use the cores.
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1

BIN=${BIN:-target/release/fds-gpu-mpi} # cargo build --release --features mpi --bin fds-gpu-mpi
JOB=${SLURM_JOB_ID:-local-$$}
OUT=${OUT:-runs/bunny-$JOB}
ARGS=(run --config examples/bunny.toml --out "$OUT")
[ -n "${T_END:-}" ] && ARGS+=(--t-end "$T_END")
[ -n "${MESH:-}" ] && ARGS+=(--mesh "$MESH")
[ -n "${ORDER:-}" ] && ARGS+=(--order "$ORDER")

if [ -n "${SLURM_JOB_ID:-}" ]; then
  srun "$BIN" "${ARGS[@]}"
else
  # shellcheck disable=SC2086 # MPIRUN_FLAGS: e.g. --allow-run-as-root
  mpirun --oversubscribe ${MPIRUN_FLAGS:-} -np "${NP:-2}" "$BIN" "${ARGS[@]}"
fi
# An interrupted or failed run leaves its last checkpoint in $OUT: resume it (one rank
# is enough to read it) with   srun $BIN resume $OUT
