/* Experiment (benchmarks/README.md, "Linear solvers and BLAS"): let IPOPT's runtime Pardiso loader use
 * Intel MKL PARDISO instead of MUMPS.
 *
 * IPOPT as shipped with CasADi loads the pardiso-project.org library at runtime
 * (linear_solver = "pardiso", option pardisolib = path). That API differs from MKL's: an extra
 * DPARM array, an extra SOLVER/ERROR pair in pardisoinit, and a few IPARM entries with other
 * meanings. This adapter exports the pardiso-project entry points IPOPT looks up and forwards
 * them to MKL's, loaded privately (RTLD_LOCAL, so MKL's BLAS does not replace the OpenBLAS
 * MUMPS uses) with the sequential threading layer.
 *
 * Build:  gcc -O2 -shared -fPIC -o /tmp/libpardiso_mkl_shim.so benchmarks/pardiso_mkl_shim.c -ldl
 * Use:    PREDGAIT_MKL_RT=/path/to/libmkl_rt.so.3 (from `pip download mkl`), IPOPT options
 *         linear_solver=pardiso, pardisolib=/tmp/libpardiso_mkl_shim.so
 * Result: slower than MUMPS on the child's N = 150 KKT systems, so not used by predgait. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

typedef void (*mkl_init_fn)(void *pt, const int *mtype, int *iparm);
typedef void (*mkl_solve_fn)(void *pt, const int *maxfct, const int *mnum, const int *mtype, const int *phase,
                             const int *n, const double *a, const int *ia, const int *ja, int *perm,
                             const int *nrhs, int *iparm, const int *msglvl, double *b, double *x, int *error);

static mkl_init_fn mkl_init;
static mkl_solve_fn mkl_solve;

/* IPARM entries whose pardiso-project meaning differs from MKL's: MKL gets its own value. */
static const int translated[] = {2, 10, 12, 20, 23, 24, 27, 28, 29, 34};
#define N_TRANSLATED ((int)(sizeof translated / sizeof translated[0]))

static int load_mkl(void) {
    if (mkl_solve) return 0;
    const char *path = getenv("PREDGAIT_MKL_RT");
    void *lib = dlopen(path ? path : "libmkl_rt.so.3", RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "pardiso_mkl_shim: %s\n", dlerror()); return -1; }
    int (*set_layer)(int) = (int (*)(int))dlsym(lib, "MKL_Set_Threading_Layer");
    if (set_layer) set_layer(1);   /* MKL_THREADING_SEQUENTIAL */
    mkl_init = (mkl_init_fn)dlsym(lib, "pardisoinit");
    mkl_solve = (mkl_solve_fn)dlsym(lib, "pardiso");
    return (mkl_init && mkl_solve) ? 0 : -1;
}

/* IPOPT checks for this symbol to accept a pardiso-project library of version >= 4. */
void pardiso_ipopt_newinterface(void) {}

void pardisoinit(void *pt, const int *mtype, const int *solver, int *iparm, double *dparm, int *error) {
    (void)solver; (void)dparm;
    if (load_mkl()) { *error = -10; return; }
    mkl_init(pt, mtype, iparm);
    *error = 0;
}

void pardiso(void **pt, const int *maxfct, const int *mnum, const int *mtype, const int *phase, const int *n,
             const double *a, const int *ia, const int *ja, int *perm, const int *nrhs, int *iparm,
             const int *msglvl, double *b, double *x, int *error, double *dparm) {
    (void)dparm;
    if (load_mkl()) { *error = -10; return; }
    int mkl[64];
    for (int i = 0; i < 64; i++) mkl[i] = iparm[i];
    for (int k = 0; k < N_TRANSLATED; k++) mkl[translated[k]] = 0;
    mkl[10] = iparm[10] ? 1 : 0;   /* scaling on/off */
    mkl[12] = iparm[12] ? 1 : 0;   /* weighted matching on/off */
    mkl[20] = 1;                   /* Bunch-Kaufman 1x1 and 2x2 pivoting */
    mkl_solve(pt, maxfct, mnum, mtype, phase, n, a, ia, ja, perm, nrhs, mkl, msglvl, b, x, error);
    for (int i = 0; i < 64; i++) {   /* outputs: inertia (21, 22), perturbed pivots (13), refinement (6) */
        int keep = 0;
        for (int k = 0; k < N_TRANSLATED; k++) keep |= translated[k] == i;
        if (!keep) iparm[i] = mkl[i];
    }
}
