/* A sparse Cholesky factorisation A = L L^T for the grain network's symmetric positive-definite
 * matrices, split in the two phases the second thermal pass needs:
 *
 *   gm_chol_analyse   once per sparsity pattern: elimination tree, the pattern of L, the rows of
 *                     L as lists of (column, position in that column), and where each entry of
 *                     A's lower triangle lands in L;
 *   gm_chol_factor_batch
 *                     per set of values on that pattern: a left-looking numeric factorisation
 *                     (no pivoting, the order given: the caller permutes the matrix into a
 *                     fill-reducing order first) into factor arrays the caller owns, up to 4
 *                     value sets in one sweep, interleaved (vector lanes);
 *   gm_chol_solve_with  L L^T x = b by two triangular sweeps.
 *
 * The pattern is given as compressed rows (CSR) of the full symmetric matrix, column indices
 * sorted, the diagonal present; for a symmetric matrix row j of the CSR is also column j, so
 * its entries with index >= j are the lower part of column j.
 *
 * Why not PETSc's or CHOLMOD's: on the network matrices of this project (about 5000 unknowns,
 * 5 non-zeros per row, a factor of about 30 000 entries) their numeric refactorisation costs
 * 1.7-3 ms per call, most of it outside the arithmetic (about 0.4 Mflop); this one does the
 * arithmetic alone.  Algorithms: the elimination tree by Liu's path-compressed ancestors, the
 * row patterns of L as reaches in that tree, the numeric phase column by column from the
 * columns that row j of L touches (the textbook left-looking scheme).  Written for this
 * project; part of gouge-melt, GPL-2.0-or-later.
 */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    int n;
    long nnz_l;          /* entries of L, diagonal included */
    long *Lp;            /* column starts of L (n + 1); the diagonal is the first entry of a column */
    int *Li;             /* row index of each entry, ascending within a column */
    long *Rp;            /* row starts of the strict lower part of L, by rows (n + 1) */
    int *Rk;             /* column of each of those entries */
    long *Rpos;          /* its position in Lp/Li/Lx */
} gm_chol;

void gm_chol_free(gm_chol *c)
{
    if (!c) return;
    free(c->Lp); free(c->Li); free(c->Rp); free(c->Rk); free(c->Rpos);
    free(c);
}

/* Returns the analysis of the pattern (Ap, Ai: CSR of the full symmetric matrix, n rows), or
 * NULL when memory runs out or a row has no diagonal entry. */
gm_chol *gm_chol_analyse(int n, const int *Ap, const int *Ai)
{
    gm_chol *c = calloc(1, sizeof(gm_chol));
    int *parent = malloc(sizeof(int) * (size_t)(n > 0 ? n : 1));
    int *anc = malloc(sizeof(int) * (size_t)(n > 0 ? n : 1));
    int *flag = malloc(sizeof(int) * (size_t)(n > 0 ? n : 1));
    long *next = NULL;
    if (!c || !parent || !anc || !flag) goto fail;
    c->n = n;
    /* the diagonal must be there: the numeric phase reads A(j, j) from row j */
    for (int j = 0; j < n; j++) {
        int found = 0;
        for (int p = Ap[j]; p < Ap[j + 1]; p++) if (Ai[p] == j) { found = 1; break; }
        if (!found) goto fail;
    }
    /* elimination tree from the entries above the diagonal: row k's entries i < k */
    for (int k = 0; k < n; k++) {
        parent[k] = -1;
        anc[k] = -1;
        for (int p = Ap[k]; p < Ap[k + 1]; p++) {
            int i = Ai[p];
            while (i != -1 && i < k) {
                int up = anc[i];
                anc[i] = k;                        /* path compression */
                if (up == -1) parent[i] = k;
                i = up;
            }
        }
    }
    /* the pattern of row k of L: the nodes met walking up the tree from each i < k of A's row k */
    c->Lp = calloc((size_t)n + 1, sizeof(long));
    c->Rp = calloc((size_t)n + 1, sizeof(long));
    if (!c->Lp || !c->Rp) goto fail;
    for (int k = 0; k < n; k++) flag[k] = -1;
    for (int k = 0; k < n; k++) {
        flag[k] = k;
        long cnt = 0;
        for (int p = Ap[k]; p < Ap[k + 1]; p++) {
            for (int i = Ai[p]; i < k && flag[i] != k; i = parent[i]) {
                flag[i] = k;
                c->Lp[i + 1]++;                    /* column i gets row k */
                cnt++;
            }
        }
        c->Rp[k + 1] = cnt;
    }
    for (int j = 0; j < n; j++) {
        c->Lp[j + 1] += c->Lp[j] + 1;              /* + the diagonal */
        c->Rp[j + 1] += c->Rp[j];
    }
    c->nnz_l = c->Lp[n];
    c->Li = malloc(sizeof(int) * (size_t)(c->nnz_l > 0 ? c->nnz_l : 1));
    c->Rk = malloc(sizeof(int) * (size_t)(c->Rp[n] > 0 ? c->Rp[n] : 1));
    c->Rpos = malloc(sizeof(long) * (size_t)(c->Rp[n] > 0 ? c->Rp[n] : 1));
    next = malloc(sizeof(long) * (size_t)(n > 0 ? n : 1));
    if (!c->Li || !c->Rk || !c->Rpos || !next) goto fail;
    for (int j = 0; j < n; j++) {
        c->Li[c->Lp[j]] = j;
        next[j] = c->Lp[j] + 1;
        flag[j] = -1;
    }
    /* rows in increasing order: each column's rows come out sorted */
    for (int k = 0; k < n; k++) {
        flag[k] = k;
        long r = c->Rp[k];
        for (int p = Ap[k]; p < Ap[k + 1]; p++) {
            for (int i = Ai[p]; i < k && flag[i] != k; i = parent[i]) {
                flag[i] = k;
                long pos = next[i]++;
                c->Li[pos] = k;
                c->Rk[r] = i;
                c->Rpos[r] = pos;
                r++;
            }
        }
    }
    free(parent); free(anc); free(flag); free(next);
    return c;
fail:
    free(parent); free(anc); free(flag); free(next);
    gm_chol_free(c);
    return NULL;
}

long gm_chol_nnz(const gm_chol *c) { return c->nnz_l; }

/* X = (L L^T)^-1 B for K right-hand sides, in place in xb (entry (i, r) at xb[i * K + r]),
 * with a factor Lx of gm_chol_factor_batch: L Y = B by columns of L (each entry read once for
 * the K sides), then L^T X = Y by rows, each row's sum in two partial sums (even and odd
 * entries: two chains of additions instead of one, whose latency bounds this sweep).  Each
 * side's arithmetic is the same for any K, so a side's answer does not depend on the sides
 * solved with it, to the last bit.  K is a constant in each instance (always inlined). */
static inline __attribute__((always_inline)) void solve_k(const gm_chol *c, const double *Lx, double *restrict xb,
                                                          const int K)
{
    const int n = c->n;
    const long *Lp = c->Lp;
    const int *Li = c->Li;
    for (int j = 0; j < n; j++) {                  /* L Y = B */
        const double d = Lx[Lp[j]];
        double y[4];
        for (int r = 0; r < K; r++) y[r] = xb[(long)j * K + r] = xb[(long)j * K + r] / d;
        for (long q = Lp[j] + 1; q < Lp[j + 1]; q++) {
            const double l = Lx[q];
            double *xi = xb + (long)Li[q] * K;
            for (int r = 0; r < K; r++) xi[r] -= l * y[r];
        }
    }
    for (int j = n - 1; j >= 0; j--) {             /* L^T X = Y */
        double s0[4], s1[4];
        for (int r = 0; r < K; r++) s0[r] = s1[r] = 0.0;
        long q = Lp[j] + 1;
        const long end = Lp[j + 1];
        for (; q + 1 < end; q += 2) {
            const double l0 = Lx[q], l1 = Lx[q + 1];
            const double *x0 = xb + (long)Li[q] * K, *x1 = xb + (long)Li[q + 1] * K;
            for (int r = 0; r < K; r++) {
                s0[r] += l0 * x0[r];
                s1[r] += l1 * x1[r];
            }
        }
        if (q < end) {
            const double l0 = Lx[q];
            const double *x0 = xb + (long)Li[q] * K;
            for (int r = 0; r < K; r++) s0[r] += l0 * x0[r];
        }
        const double d = Lx[Lp[j]];
        for (int r = 0; r < K; r++) xb[(long)j * K + r] = (xb[(long)j * K + r] - (s0[r] + s1[r])) / d;
    }
}

/* x = (L L^T)^-1 b, in place in xb, with a factor Lx of gm_chol_factor_batch. */
void gm_chol_solve_with(const gm_chol *c, const double *Lx, double *xb)
{
    solve_k(c, Lx, xb, 1);
}

/* Up to GM_LANES numeric factorisations of value sets Ax[m] on the analysed pattern (Ap, Ai as
 * given to gm_chol_analyse) into Lx[m] (gm_chol_nnz values each), in one sweep, their values
 * interleaved: entry q of matrix m at LxI[q * K + m], row i of the work vector at X[i * K + m]
 * (n K zeros, left zero).  Column by column: A(j:n, j) from row j (symmetric), minus every
 * column k < j with L(j, k) != 0, then the pivot's square root.  Each index read serves K
 * multiply-adds and the K lanes of the update loop vectorise; every lane does the arithmetic
 * of the scalar algorithm (K = 1) in the same order, so the factors do not depend on the
 * batch to the last bit.  status[m]: 0, or 1 + the column whose pivot is not positive (the
 * matrix is not positive definite; the factors are then unusable).  K is a constant in each
 * instance (always inlined from factor_lanes). */
#define GM_LANES 4
typedef double gm_v4 __attribute__((vector_size(4 * sizeof(double)), aligned(sizeof(double))));

static inline __attribute__((always_inline)) int factor_k(const gm_chol *c, const int *Ap, const int *Ai,
                                                          const double *const *Ax, double *const *Lx,
                                                          double *restrict X, double *restrict LxI, int *status,
                                                          const int K)
{
    const int n = c->n;
    const long *Lp = c->Lp, *Rp = c->Rp, *Rpos = c->Rpos;
    const int *Li = c->Li, *Rk = c->Rk;
    int bad = 0;
    for (int j = 0; j < n && !bad; j++) {
        for (int p = Ap[j]; p < Ap[j + 1]; p++)
            if (Ai[p] >= j)
                for (int m = 0; m < K; m++) X[(long)Ai[p] * K + m] = Ax[m][p];
        for (long r = Rp[j]; r < Rp[j + 1]; r++) {
            const long pos = Rpos[r], end = Lp[Rk[r] + 1];
            if (K == GM_LANES) {                   /* the four lanes as one vector */
                const gm_v4 ljk = *(const gm_v4 *)(LxI + pos * K);
                for (long q = pos; q < end; q++) {
                    gm_v4 *x = (gm_v4 *)(X + (long)Li[q] * K);
                    *x -= *(const gm_v4 *)(LxI + q * K) * ljk;
                }
                continue;
            }
            double ljk[GM_LANES];
            for (int m = 0; m < K; m++) ljk[m] = LxI[pos * K + m];
            for (long q = pos; q < end; q++) {
                double *restrict x = X + (long)Li[q] * K;
                const double *restrict l = LxI + q * K;
                for (int m = 0; m < K; m++) x[m] -= l[m] * ljk[m];
            }
        }
        double inv[GM_LANES];
        for (int m = 0; m < K; m++) {
            const double d = X[(long)j * K + m];
            if (!(d > 0.0)) {
                status[m] = j + 1;
                bad = 1;
                inv[m] = 0.0;
                continue;
            }
            const double ljj = sqrt(d);
            LxI[Lp[j] * K + m] = ljj;
            X[(long)j * K + m] = 0.0;
            inv[m] = 1.0 / ljj;
        }
        for (long q = Lp[j] + 1; q < Lp[j + 1]; q++) {
            double *x = X + (long)Li[q] * K;
            double *l = LxI + q * K;
            for (int m = 0; m < K; m++) {
                l[m] = x[m] * inv[m];
                x[m] = 0.0;
            }
        }
    }
    if (bad) {                                     /* leave the work vector zero */
        memset(X, 0, sizeof(double) * (size_t)n * K);
        return 1;
    }
    const long nnz = c->nnz_l;
    for (long q = 0; q < nnz; q++)
        for (int m = 0; m < K; m++) Lx[m][q] = LxI[q * K + m];
    return 0;
}

/* Two builds of the numeric phase, chosen when the library loads (GCC's target_clones): with
 * AVX2 where the processor has it (the four lanes in one 256-bit register: 18 % faster on the
 * network matrices), else the baseline's.  Neither contracts multiply-adds (AVX2 alone has no
 * FMA), so both give the same factors to the last bit. */
__attribute__((target_clones("avx2", "default")))
static int factor_lanes(const gm_chol *c, const int *Ap, const int *Ai, int K, const double *const *Ax,
                        double *const *Lx, double *X, double *LxI, int *status)
{
    switch (K) {
    case 4: return factor_k(c, Ap, Ai, Ax, Lx, X, LxI, status, 4);
    case 3: return factor_k(c, Ap, Ai, Ax, Lx, X, LxI, status, 3);
    case 2: return factor_k(c, Ap, Ai, Ax, Lx, X, LxI, status, 2);
    default: return factor_k(c, Ap, Ai, Ax, Lx, X, LxI, status, 1);
    }
}

/* Doubles of work one thread of gm_chol_factor_batch needs: the interleaved work vector
 * (kept zero between calls) and the interleaved factor. */
long gm_chol_batch_work(const gm_chol *c) { return (long)GM_LANES * (c->n + c->nnz_l); }

/* Several factorisations of value sets on one pattern (the matrices of a sample's sub-steps),
 * GM_LANES at a time in one sweep (factor_k), on up to `threads` threads, each taking whole
 * batches of GM_LANES in turn.  Ax[m], Lx[m] as for factor_k; work: threads x
 * gm_chol_batch_work doubles whose first GM_LANES n of each share are zero (and are left so);
 * status[m]: 0 or 1 + the column whose pivot is not positive.  Returns the first non-zero
 * status. */
typedef struct {
    const gm_chol *c; const int *Ap, *Ai; const double *const *Ax; double *const *Lx; double *work;
    int *status; int first, last, stride;
} gm_job;

static void *gm_worker(void *arg)
{
    gm_job *j = arg;
    double *X = j->work, *LxI = j->work + (long)GM_LANES * j->c->n;
    for (int m = j->first; m < j->last; m += j->stride) {
        const int K = j->last - m < GM_LANES ? j->last - m : GM_LANES;
        factor_lanes(j->c, j->Ap, j->Ai, K, j->Ax + m, j->Lx + m, X, LxI, j->status + m);
    }
    return NULL;
}

int gm_chol_factor_batch(const gm_chol *c, const int *Ap, const int *Ai, int count, const double *const *Ax,
                         double *const *Lx, double *work, int *status, int threads)
{
    if (threads > count) threads = count;
    if (threads < 1) threads = 1;
    if (threads > 64) threads = 64;
    pthread_t tid[64];
    gm_job jobs[64];
    int running[64] = {0};
    const long stride = gm_chol_batch_work(c);
    for (int m = 0; m < count; m++) status[m] = 0;
    const int batches = (count + GM_LANES - 1) / GM_LANES;
    if (threads > batches) threads = batches;
    for (int t = 0; t < threads; t++)               /* batch b (GM_LANES matrices) to thread b % threads */
        jobs[t] = (gm_job){c, Ap, Ai, Ax, Lx, work + t * stride, status, t * GM_LANES, count,
                           threads * GM_LANES};
    for (int t = 1; t < threads; t++)
        running[t] = pthread_create(&tid[t], NULL, gm_worker, &jobs[t]) == 0;
    gm_worker(&jobs[0]);
    for (int t = 1; t < threads; t++) {
        if (running[t]) pthread_join(tid[t], NULL);
        else gm_worker(&jobs[t]);                  /* no thread: its share done here */
    }
    for (int m = 0; m < count; m++)
        if (status[m]) return status[m];
    return 0;
}

/* Multiply-adds of one numeric factorisation (the update loops of factor_k, per lane). */
double gm_chol_flops(const gm_chol *c)
{
    double f = 0.0;
    for (int j = 0; j < c->n; j++)
        for (long r = c->Rp[j]; r < c->Rp[j + 1]; r++) f += (double)(c->Lp[c->Rk[r] + 1] - c->Rpos[r]);
    return f;
}

/* Compressed rows from coordinates: the m entries (ri[k], ci[k]) of an n x n matrix, with up to
 * two value arrays va, vb (either may be NULL), into Ap (n + 1), Ai, Ax, Bx (room for m each):
 * columns sorted within each row, duplicates summed.  Returns the number of entries kept, or
 * -1 when an index is outside [0, n).  A counting sort by row, then each (short) row sorted
 * by insertion: linear in m for the few entries per row of a contact network. */
long gm_coo_to_csr(int n, long m, const int *ri, const int *ci, const double *va, const double *vb, int *Ap,
                   int *Ai, double *Ax, double *Bx)
{
    for (int r = 0; r <= n; r++) Ap[r] = 0;
    for (long k = 0; k < m; k++) {
        if (ri[k] < 0 || ri[k] >= n || ci[k] < 0 || ci[k] >= n) return -1;
        Ap[ri[k] + 1]++;
    }
    for (int r = 0; r < n; r++) Ap[r + 1] += Ap[r];
    int *next = malloc(sizeof(int) * (size_t)(n > 0 ? n : 1));
    if (!next) return -1;
    for (int r = 0; r < n; r++) next[r] = Ap[r];
    for (long k = 0; k < m; k++) {
        const int p = next[ri[k]]++;
        Ai[p] = ci[k];
        Ax[p] = va ? va[k] : 0.0;
        Bx[p] = vb ? vb[k] : 0.0;
    }
    free(next);
    long w = 0;
    for (int r = 0; r < n; r++) {
        const int lo = Ap[r], hi = Ap[r + 1];
        for (int p = lo + 1; p < hi; p++) {        /* insertion sort of the row by column */
            const int c = Ai[p];
            const double a = Ax[p], b = Bx[p];
            int q = p - 1;
            while (q >= lo && Ai[q] > c) {
                Ai[q + 1] = Ai[q]; Ax[q + 1] = Ax[q]; Bx[q + 1] = Bx[q];
                q--;
            }
            Ai[q + 1] = c; Ax[q + 1] = a; Bx[q + 1] = b;
        }
        Ap[r] = (int)w;                            /* rows before r are compacted below lo */
        for (int p = lo; p < hi; p++) {
            if (w > Ap[r] && Ai[w - 1] == Ai[p]) {
                Ax[w - 1] += Ax[p];
                Bx[w - 1] += Bx[p];
            } else {
                Ai[w] = Ai[p]; Ax[w] = Ax[p]; Bx[w] = Bx[p];
                w++;
            }
        }
    }
    Ap[n] = (int)w;
    return w;
}

/* Where each of the m entries (ri[k], ci[k]) lands in a compressed-row pattern (Ap, Ai: columns
 * sorted within rows, every entry present, as gm_coo_to_csr makes it): slot[k], by a binary
 * search in its row.  Returns 0, or -1 when an entry is not in the pattern. */
int gm_coo_slots(long m, const int *ri, const int *ci, const int *Ap, const int *Ai, long *slot)
{
    for (long k = 0; k < m; k++) {
        int lo = Ap[ri[k]], hi = Ap[ri[k] + 1] - 1;
        const int c = ci[k];
        while (lo < hi) {
            const int mid = lo + (hi - lo) / 2;
            if (Ai[mid] < c) lo = mid + 1;
            else hi = mid;
        }
        if (lo > hi || Ai[lo] != c) return -1;
        slot[k] = lo;
    }
    return 0;
}

/* k right-hand sides at once: X = (L L^T)^-1 B in place in xb, entry (i, r) at xb[i * k + r];
 * each solution that of gm_chol_solve_with to the last bit (solve_k).  Returns 0, or -1 when
 * the copy buffer of k > 4 cannot be allocated (xb then unchanged). */
int gm_chol_solve_many(const gm_chol *c, const double *Lx, double *xb, int k)
{
    switch (k) {
    case 1: solve_k(c, Lx, xb, 1); return 0;
    case 2: solve_k(c, Lx, xb, 2); return 0;
    case 3: solve_k(c, Lx, xb, 3); return 0;
    case 4: solve_k(c, Lx, xb, 4); return 0;
    default: break;
    }
    /* more: in groups of 4 through a copy (a group's rows contiguous) */
    const int n = c->n;
    double *tmp = malloc(sizeof(double) * (size_t)n * 4);
    if (!tmp) return -1;
    for (int r0 = 0; r0 < k; r0 += 4) {
        const int kk = k - r0 < 4 ? k - r0 : 4;
        for (int i = 0; i < n; i++)
            for (int r = 0; r < kk; r++) tmp[(long)i * kk + r] = xb[(long)i * k + r0 + r];
        gm_chol_solve_many(c, Lx, tmp, kk);
        for (int i = 0; i < n; i++)
            for (int r = 0; r < kk; r++) xb[(long)i * k + r0 + r] = tmp[(long)i * kk + r];
    }
    free(tmp);
    return 0;
}
