/* A thin C shim over MUMPS's double-precision sequential interface (Debian's
 * libmumps-seq-dev). DMUMPS_STRUC_C has hundreds of fields whose layout changes between
 * MUMPS versions; compiling this file against the installed dmumps_c.h keeps the Rust side
 * independent of that layout (no hand-copied struct, no bindgen/libclang). */
#include <stdlib.h>
#include <string.h>
#include "dmumps_c.h"

#define USE_COMM_WORLD -987654
#define ICNTL(i) icntl[(i) - 1]
#define INFOG(i) infog[(i) - 1]

typedef struct {
  DMUMPS_STRUC_C id;
} fds_mumps;

static void quiet(DMUMPS_STRUC_C *id) {
  id->ICNTL(1) = -1; /* error stream */
  id->ICNTL(2) = -1; /* diagnostics */
  id->ICNTL(3) = -1; /* global info */
  id->ICNTL(4) = 0;
}

/* Initializes an instance and runs the analysis of the pattern (1-based coordinates,
 * unsymmetric, assembled). `ordering` is ICNTL(7) (7 = automatic choice). Returns NULL when
 * out of memory; otherwise *info receives INFOG(1) (0 = success) and *info2 INFOG(2). */
void *fds_mumps_analyse(int n, long long nnz, int *irn, int *jcn, int ordering, int *info,
                        int *info2) {
  fds_mumps *m = (fds_mumps *)calloc(1, sizeof(fds_mumps));
  if (!m) return NULL;
  m->id.job = -1;
  m->id.par = 1;
  m->id.sym = 0;
  m->id.comm_fortran = USE_COMM_WORLD;
  dmumps_c(&m->id);
  if (m->id.INFOG(1) < 0) {
    *info = m->id.INFOG(1);
    *info2 = m->id.INFOG(2);
    return m;
  }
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
  m->id.job = 1;
  dmumps_c(&m->id);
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
  dmumps_c(&m->id);
  *info2 = m->id.INFOG(2);
  return m->id.INFOG(1);
}

/* Sizes of the last factorization: entries of the factors (INFOG(29), or its estimate
 * INFOG(20) before any factorization), total memory in MB (INFOG(22)), delayed pivots
 * (INFOG(13)) and the ordering used (INFOG(7)). */
void fds_mumps_stats(void *h, long long *entries, int *mem_mb, int *delayed, int *ordering) {
  fds_mumps *m = (fds_mumps *)h;
  long long e = m->id.INFOG(29);
  if (e == 0) e = m->id.INFOG(20);
  /* Negative values count millions of entries. */
  *entries = e < 0 ? -e * 1000000LL : e;
  *mem_mb = m->id.INFOG(22);
  *delayed = m->id.INFOG(13);
  *ordering = m->id.INFOG(7);
}

void fds_mumps_free(void *h) {
  fds_mumps *m = (fds_mumps *)h;
  if (!m) return;
  m->id.job = -2;
  dmumps_c(&m->id);
  free(m);
}
