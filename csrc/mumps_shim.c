/* A thin C shim over MUMPS's double-precision interface. By default it is compiled
 * against Debian's sequential MUMPS (libmumps-seq-dev, whose mpi.h is a dummy); with the
 * cargo feature `mpi` (FDS_MPI defined) against the MPI MUMPS (libmumps-dev, OpenMPI).
 * DMUMPS_STRUC_C has hundreds of fields whose layout changes between MUMPS versions;
 * compiling this file against the installed dmumps_c.h keeps the Rust side independent of
 * that layout (no hand-copied struct, no bindgen/libclang).
 *
 * MPI: every MUMPS call (JOB = -1, 1, 2, 3, -2) is collective over MPI_COMM_WORLD. Rank 0
 * (the MUMPS host, PAR = 1: it also works) runs the program and holds the matrix and the
 * right-hand sides (centralized input, ICNTL(18) = 0; ICNTL(20) = 0, ICNTL(21) = 0); before
 * each call it broadcasts one command {op, instance, argument} that the other ranks,
 * waiting in fds_mpi_serve, answer by making the same call on their twin instance. The
 * control parameters (ICNTL) and the data are significant on the host only; INFOG is
 * global, so every rank agrees on failure and stays in step. */
#include <stdlib.h>
#include <string.h>
#include "dmumps_c.h"
#ifdef FDS_MPI
#include <mpi.h>
#include <signal.h>
#endif

#define USE_COMM_WORLD -987654
#define ICNTL(i) icntl[(i) - 1]
#define INFOG(i) infog[(i) - 1]

typedef struct {
  DMUMPS_STRUC_C id;
  int key; /* the instance's number, the same on every rank (MPI builds) */
} fds_mumps;

static void quiet(DMUMPS_STRUC_C *id) {
  id->ICNTL(1) = -1; /* error stream */
  id->ICNTL(2) = -1; /* diagnostics */
  id->ICNTL(3) = -1; /* global info */
  id->ICNTL(4) = 0;
}

static int comm_fortran(void) {
#ifdef FDS_MPI
  return (int)MPI_Comm_c2f(MPI_COMM_WORLD);
#else
  return USE_COMM_WORLD;
#endif
}

enum { OP_EXIT = 0, OP_ANALYSE = 1, OP_FACTOR = 2, OP_SOLVE = 3, OP_FREE = 4 };

#ifdef FDS_MPI
static int mpi_on = 0;
static int next_key = 0;

/* Rank 0: tells the other ranks which collective call comes next. */
static void command(int op, int key, int arg) {
  if (!mpi_on) return;
  int c[3] = {op, key, arg};
  MPI_Bcast(c, 3, MPI_INT, 0, MPI_COMM_WORLD);
}
#else
static void command(int op, int key, int arg) {
  (void)op;
  (void)key;
  (void)arg;
}
#endif

/* JOB = -1 then, when that succeeded, JOB = 1 (the analysis); the same on every rank, the
 * pattern given on the host only (the other ranks pass 0 and NULL). */
static void init_and_analyse(fds_mumps *m, int ordering, int n, long long nnz, int *irn,
                             int *jcn, int *perm_in) {
  m->id.job = -1;
  m->id.par = 1;
  m->id.sym = 0;
  m->id.comm_fortran = comm_fortran();
  dmumps_c(&m->id);
  if (m->id.INFOG(1) < 0) return;
  quiet(&m->id);
  m->id.ICNTL(7) = ordering;
  /* No maximum-transversal permutation at analysis: the values change every step and
   * are not known yet; pivoting during factorization handles the zero diagonal of the
   * (K) and pressure rows. */
  m->id.ICNTL(6) = 0;
  m->id.n = n;
  m->id.nnz = nnz;
  m->id.irn = irn;
  m->id.jcn = jcn;
  /* A given ordering (PERM_IN, 1-based pivot positions; host only): ICNTL(7) = 1. */
  if (perm_in) {
    m->id.ICNTL(7) = 1;
    m->id.perm_in = perm_in;
  }
  m->id.job = 1;
  dmumps_c(&m->id);
  m->id.perm_in = NULL; /* read by the analysis only; the caller frees it */
}

/* Initializes an instance and runs the analysis of the pattern (1-based coordinates,
 * unsymmetric, assembled). `ordering` is ICNTL(7) (7 = automatic choice), used when perm_in
 * is NULL; otherwise perm_in (n entries) is the pivot order, and must live through the call.
 * Returns NULL when out of memory; otherwise *info receives INFOG(1) (0 = success) and
 * *info2 INFOG(2). */
void *fds_mumps_analyse(int n, long long nnz, int *irn, int *jcn, int ordering, int *perm_in,
                        int *info, int *info2) {
  fds_mumps *m = (fds_mumps *)calloc(1, sizeof(fds_mumps));
  if (!m) return NULL;
#ifdef FDS_MPI
  m->key = next_key++;
#endif
  command(OP_ANALYSE, m->key, ordering);
  init_and_analyse(m, ordering, n, nnz, irn, jcn, perm_in);
  *info = m->id.INFOG(1);
  *info2 = m->id.INFOG(2);
  return m;
}

/* Numeric factorization with these values (same order as irn/jcn; the arrays given to
 * the analysis must still be alive). `extra_workspace` is ICNTL(14), the percentage added
 * to the estimated working space (raise it when INFOG(1) is -8 or -9). */
int fds_mumps_factor(void *h, double *a, int extra_workspace, int *info2) {
  fds_mumps *m = (fds_mumps *)h;
  m->id.a = a;
  m->id.ICNTL(14) = extra_workspace;
  m->id.job = 2;
  command(OP_FACTOR, m->key, extra_workspace);
  dmumps_c(&m->id);
  *info2 = m->id.INFOG(2);
  return m->id.INFOG(1);
}

/* Solves A x = b in place for nrhs columns of length n (column major). */
int fds_mumps_solve(void *h, double *rhs, int nrhs, int *info2) {
  fds_mumps *m = (fds_mumps *)h;
  m->id.rhs = rhs;
  m->id.nrhs = nrhs;
  m->id.lrhs = m->id.n;
  m->id.ICNTL(10) = 0; /* no iterative refinement: GMRES above refines when asked */
  m->id.job = 3;
  command(OP_SOLVE, m->key, nrhs);
  dmumps_c(&m->id);
  *info2 = m->id.INFOG(2);
  return m->id.INFOG(1);
}

/* Sizes of the last factorization: entries of the factors (INFOG(29), or its estimate
 * INFOG(20) before any factorization), total memory in MB (INFOG(22)), delayed pivots
 * (INFOG(13)), the ordering used (INFOG(7)), the largest memory of one rank in MB
 * (INFOG(21)) and the flops of the elimination (RINFOG(3)). Host only, not collective. */
void fds_mumps_stats(void *h, long long *entries, int *mem_mb, int *delayed, int *ordering,
                     int *mem_mb_max_rank, double *flops) {
  fds_mumps *m = (fds_mumps *)h;
  long long e = m->id.INFOG(29);
  if (e == 0) e = m->id.INFOG(20);
  /* Negative values count millions of entries. */
  *entries = e < 0 ? -e * 1000000LL : e;
  *mem_mb = m->id.INFOG(22);
  *delayed = m->id.INFOG(13);
  *ordering = m->id.INFOG(7);
  *mem_mb_max_rank = m->id.INFOG(21);
  *flops = m->id.rinfog[2];
}

void fds_mumps_free(void *h) {
  fds_mumps *m = (fds_mumps *)h;
  if (!m) return;
  command(OP_FREE, m->key, 0);
  m->id.job = -2;
  dmumps_c(&m->id);
  free(m);
}

#ifdef FDS_MPI
/* MPI_Init (threads: MUMPS is called from one thread at a time, under the Rust side's
 * lock) and this process's rank and the number of ranks. Returns an MPI error code. */
int fds_mpi_init(int *rank, int *size) {
  int provided = 0;
  int rc = MPI_Init_thread(NULL, NULL, MPI_THREAD_SERIALIZED, &provided);
  if (rc != MPI_SUCCESS) return rc;
  MPI_Comm_rank(MPI_COMM_WORLD, rank);
  MPI_Comm_size(MPI_COMM_WORLD, size);
  mpi_on = 1;
  return provided < MPI_THREAD_SERIALIZED ? -1 : 0;
}

/* Ranks other than 0: answer rank 0's commands until it says exit. Signals (mpirun
 * forwards SIGINT/SIGTERM to every rank) are left to rank 0, which stops at the end of
 * its step, writes its checkpoint and then sends exit; these ranks must stay to finish
 * that step's solve. Returns 0 after MPI_Finalize. */
int fds_mpi_serve(void) {
  signal(SIGINT, SIG_IGN);
  signal(SIGTERM, SIG_IGN);
  fds_mumps **twins = NULL;
  int cap = 0;
  for (;;) {
    int c[3];
    MPI_Bcast(c, 3, MPI_INT, 0, MPI_COMM_WORLD);
    int op = c[0], key = c[1];
    if (op == OP_EXIT) break;
    if (op == OP_ANALYSE) {
      if (key >= cap) {
        int ncap = cap ? 2 * cap : 64;
        while (ncap <= key) ncap *= 2;
        fds_mumps **t = (fds_mumps **)realloc(twins, (size_t)ncap * sizeof(*t));
        if (!t) MPI_Abort(MPI_COMM_WORLD, 2);
        memset(t + cap, 0, (size_t)(ncap - cap) * sizeof(*t));
        twins = t;
        cap = ncap;
      }
      fds_mumps *m = (fds_mumps *)calloc(1, sizeof(fds_mumps));
      if (!m) MPI_Abort(MPI_COMM_WORLD, 2);
      m->key = key;
      twins[key] = m;
      init_and_analyse(m, c[2], 0, 0, NULL, NULL, NULL);
      continue;
    }
    fds_mumps *m = key < cap ? twins[key] : NULL;
    if (!m) MPI_Abort(MPI_COMM_WORLD, 3); /* a command for an instance never made */
    if (op == OP_FACTOR) {
      m->id.job = 2;
    } else if (op == OP_SOLVE) {
      m->id.job = 3;
    } else {
      m->id.job = -2;
    }
    dmumps_c(&m->id);
    if (op == OP_FREE) {
      free(m);
      twins[key] = NULL;
    }
  }
  free(twins);
  MPI_Finalize();
  return 0;
}

/* Rank 0 at the end (success or error): the other ranks leave their loop; all finalize. */
void fds_mpi_finalize(void) {
  if (!mpi_on) return;
  command(OP_EXIT, 0, 0);
  mpi_on = 0;
  MPI_Finalize();
}

/* A panic on rank 0: end every rank now. */
void fds_mpi_abort(int code) { MPI_Abort(MPI_COMM_WORLD, code); }
#endif
