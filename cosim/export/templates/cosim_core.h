/* cosim_core.h: the model core shared by the FMI 2.0 and FMI 3.0 templates of cosim.export.
 *
 * Included after "config.h" (written by cosim/export/fmus.py for one Block), which defines
 * NX, NU, NP, NY, the start values START[NVR], MODEL_F / MODEL_FWD (the CasADi-generated
 * functions f(x, u, p) -> (xdot, y) and its forward derivative) and DEFAULT_RTOL / DEFAULT_ATOL.
 *
 * Value references (all Float64 / Real), one block each, in this order:
 *   0                time
 *   VR_X  .. +NX     states (local; set through their *_start parameters, or by an ME importer)
 *   VR_U  .. +NU     inputs
 *   VR_P  .. +NP     parameters of the block
 *   VR_X0 .. +NX     initial states <state>_start (parameters)
 *   VR_Y  .. +NY     outputs
 *   VR_DX .. +NX     state derivatives der(<state>)
 *   VR_ST .. +3      integrator statistics (local): internal steps, rejected steps, rhs evaluations
 *   VR_UR .. +NUD    references reference_<input> of the inputs carried as deviations (parameters)
 *   VR_YR .. +NYD    references reference_<output> of the outputs also given as deviations (parameters)
 *   VR_YD .. +NYD    the deviations delta_<output> = output - reference_<output> (outputs)
 * Any other value reference is an error (no read or write out of bounds).
 *
 * Deviation ports (NUD, NYD > 0; `cosim export --target fmpy`, docs/export.md): the input
 * UD_INDEX[j] is written and read as a deviation delta_<input> from its reference, and the model
 * sees reference + deviation; the output YD_INDEX[j] is also readable as delta_<output>.  With the
 * references at the consistent initial values, an importer that starts every connection at 0
 * hands each FMU its consistent initial inputs.  NUD = NYD = 0 leaves the FMU as it was.
 *
 * The co-simulation step (cs_do_step): 3-stage Radau IIA collocation (order 5, L-stable, so
 * stiff parts take steps set by accuracy, not stability), simplified Newton iterations with the
 * exact Jacobian df/dx (NX forward derivatives of the CasADi function) and a dense LU of the
 * 3NX x 3NX iteration matrix.  Step control by step doubling: a step h and two steps h/2 are
 * compared, err = ||x_h/2 - x_h|| / (2^5 - 1) in the weighted RMS norm with weights
 * atol + rtol |x|; the two half steps are kept when err <= 1, and the next step is
 * h * min(4, max(0.2, 0.9 err^(-1/6))).  The internal step size is part of the FMU state, so it
 * carries over from one doStep to the next (nothing restarts at a communication point).
 */
#ifndef COSIM_CORE_H
#define COSIM_CORE_H

#include <math.h>
#ifdef COSIM_DEBUG
#include <stdio.h>
#endif
#include <stdlib.h>
#include <string.h>

#define VR_TIME 0
#define VR_X 1
#define VR_U (VR_X + NX)
#define VR_P (VR_U + NU)
#define VR_X0 (VR_P + NP)
#define VR_Y (VR_X0 + NX)
#define VR_DX (VR_Y + NY)
#define VR_ST (VR_DX + NX)
#ifndef NUD
#define NUD 0
#endif
#ifndef NYD
#define NYD 0
#endif
#define VR_UR (VR_ST + 3)
#define VR_YR (VR_UR + NUD)
#define VR_YD (VR_YR + NYD)
#define NVR (VR_YD + NYD)
#define NS (3 * NX)
#define NVEC (NX > 0 ? NX : 1)
#define NSVEC (NS > 0 ? NS : 1)
typedef char cosim_start_size_check[(sizeof(START) / sizeof(START[0]) == NVR) ? 1 : -1];
#define STATE_MAGIC 0x636f73696d534154ULL /* "cosimSAT" */

typedef long long cs_int; /* casadi_int of the generated code (long long int) */

int MODEL_F(const double** arg, double** res, cs_int* iw, double* w, int mem);
int MODEL_F_WORK(cs_int* sz_arg, cs_int* sz_res, cs_int* sz_iw, cs_int* sz_w);
int MODEL_FWD(const double** arg, double** res, cs_int* iw, double* w, int mem);
int MODEL_FWD_WORK(cs_int* sz_arg, cs_int* sz_res, cs_int* sz_iw, cs_int* sz_w);

/* Everything a snapshot (get/set/serialise FMU state) must hold. */
typedef struct {
  unsigned long long magic;
  double v[NVR];
  double h_int; /* internal step size carried across doStep [s] */
  double rtol, atol;
  int dirty;    /* outputs and derivatives must be re-evaluated */
  int phase;    /* 0 instantiated, 1 initialization, 2 stepping/continuous time, 3 terminated */
  int jac_valid;   /* J holds df/dx from an earlier step (reused until Newton struggles) */
  unsigned jac_id; /* counts Jacobian evaluations; keys the cached factorisations */
  double J[NVEC * NVEC];
} cs_state;

typedef struct {
  cs_state s;
  /* work memory (not part of the state) */
  const double** arg;
  double** res;
  cs_int* iw;
  double* w;
  double LU[2][NSVEC * NSVEC]; /* factorisations of I - h (A x J) for two step sizes */
  int piv[2][NSVEC];
  double lu_h[2];
  unsigned lu_id[2];
  int lu_next;
  unsigned jac_count;
  const double* M; /* the factorisation in use */
  const int* P;
  double xdot_tmp[NVEC];
  double y_tmp[NY > 0 ? NY : 1];
  double u_eff[NU > 0 ? NU : 1]; /* the model's inputs: reference + deviation (NUD > 0) */
} cs_model;

static const double RADAU_A[3][3] = {
    {(88.0 - 7.0 * 2.449489742783178) / 360.0, (296.0 - 169.0 * 2.449489742783178) / 1800.0,
     (-2.0 + 3.0 * 2.449489742783178) / 225.0},
    {(296.0 + 169.0 * 2.449489742783178) / 1800.0, (88.0 + 7.0 * 2.449489742783178) / 360.0,
     (-2.0 - 3.0 * 2.449489742783178) / 225.0},
    {(16.0 - 2.449489742783178) / 36.0, (16.0 + 2.449489742783178) / 36.0, 1.0 / 9.0}};

static int cs_alloc(cs_model* m) {
  cs_int a1 = 0, r1 = 0, i1 = 0, w1 = 0, a2 = 0, r2 = 0, i2 = 0, w2 = 0;
  MODEL_F_WORK(&a1, &r1, &i1, &w1);
  MODEL_FWD_WORK(&a2, &r2, &i2, &w2);
  cs_int na = a1 > a2 ? a1 : a2, nr = r1 > r2 ? r1 : r2;
  cs_int ni = i1 > i2 ? i1 : i2, nw = w1 > w2 ? w1 : w2;
  m->arg = (const double**)calloc((size_t)na + 1, sizeof(double*));
  m->res = (double**)calloc((size_t)nr + 1, sizeof(double*));
  m->iw = (cs_int*)calloc((size_t)ni + 1, sizeof(cs_int));
  m->w = (double*)calloc((size_t)nw + 1, sizeof(double));
  return m->arg && m->res && m->iw && m->w ? 0 : 1;
}

static void cs_free_work(cs_model* m) {
  free(m->arg);
  free(m->res);
  free(m->iw);
  free(m->w);
}

static void cs_reset(cs_model* m) {
  memcpy(m->s.v, START, sizeof(m->s.v));
  m->s.magic = STATE_MAGIC;
  m->s.h_int = 0.0;
  m->s.rtol = DEFAULT_RTOL;
  m->s.atol = DEFAULT_ATOL;
  m->s.dirty = 1;
  m->s.phase = 0;
  m->s.jac_valid = 0;
  m->s.jac_id = 0;
}

/* The inputs the model sees: the stored inputs, plus the reference of each deviation input. */
static const double* cs_inputs(cs_model* m) {
#if NUD > 0
  memcpy(m->u_eff, m->s.v + VR_U, sizeof(double) * NU);
  for (int j = 0; j < NUD; ++j) m->u_eff[UD_INDEX[j]] += m->s.v[VR_UR + j];
  return m->u_eff;
#else
  return m->s.v + VR_U;
#endif
}

/* f(x, u, p) at the given states; xdot and y may be NULL. */
static int cs_rhs(cs_model* m, const double* x, double* xdot, double* y) {
  m->arg[0] = x;
  m->arg[1] = cs_inputs(m);
  m->arg[2] = m->s.v + VR_P;
  m->res[0] = xdot ? xdot : m->xdot_tmp;
  m->res[1] = y ? y : m->y_tmp;
  m->s.v[VR_ST + 2] += 1.0;
  return MODEL_F(m->arg, m->res, m->iw, m->w, 0);
}

/* Forward derivative: seeds (dx, du, dp) -> (dxdot, dy) at the current point. */
static int cs_fwd(cs_model* m, const double* dx, const double* du, const double* dp, double* dxdot,
                  double* dy) {
  m->arg[0] = m->s.v + VR_X;
  m->arg[1] = cs_inputs(m);
  m->arg[2] = m->s.v + VR_P;
  m->arg[3] = dx;
  m->arg[4] = du;
  m->arg[5] = dp;
  m->res[0] = dxdot;
  m->res[1] = dy;
  return MODEL_FWD(m->arg, m->res, m->iw, m->w, 0);
}

/* Outputs and derivatives at the current states and inputs (non-finite values are returned as
 * they are: the importer may still be setting inputs; cs_finite checks them after a step). */
static int cs_evaluate(cs_model* m) {
  if (!m->s.dirty) return 0;
  if (cs_rhs(m, m->s.v + VR_X, m->s.v + VR_DX, m->s.v + VR_Y)) return 1;
  m->s.dirty = 0;
  return 0;
}

static int cs_finite(const cs_model* m) {
  for (int i = 0; i < NX; ++i)
    if (!isfinite(m->s.v[VR_X + i])) return 0;
  for (int i = 0; i < NY + NX; ++i) /* outputs, then derivatives */
    if (!isfinite(m->s.v[VR_Y + i])) return 0;
  return 1;
}

/* Which block a value reference is in. */
enum { K_TIME, K_X, K_U, K_P, K_X0, K_Y, K_DX, K_ST, K_UR, K_YR, K_YD, K_BAD };

static int cs_kind(unsigned int vr) {
  if (vr == VR_TIME) return K_TIME;
  if (vr >= NVR) return K_BAD;
  if (vr < VR_U) return K_X;
  if (vr < VR_P) return K_U;
  if (vr < VR_X0) return K_P;
  if (vr < VR_Y) return K_X0;
  if (vr < VR_DX) return K_Y;
  if (vr < VR_ST) return K_DX;
  if (vr < VR_UR) return K_ST;
  if (vr < VR_YR) return K_UR;
  if (vr < VR_YD) return K_YR;
  return K_YD;
}

/* Copy the *_start parameters into the states (end of initialization). */
static void cs_start_states(cs_model* m) {
  for (int i = 0; i < NX; ++i) m->s.v[VR_X + i] = m->s.v[VR_X0 + i];
  m->s.dirty = 1;
}

#if NX > 0
/* Jacobian df/dx at the current point, column by column (exact forward derivatives). */
static int cs_jacobian(cs_model* m, const double* x) {
  double seed[NX], col[NX], du[NU > 0 ? NU : 1], dp[NP > 0 ? NP : 1], dy[NY > 0 ? NY : 1];
  double saved[NX];
  memset(du, 0, sizeof(du));
  memset(dp, 0, sizeof(dp));
  memcpy(saved, m->s.v + VR_X, sizeof(saved));
  memcpy(m->s.v + VR_X, x, sizeof(saved));
  int flag = 0;
  for (int j = 0; j < NX && !flag; ++j) {
    memset(seed, 0, sizeof(seed));
    seed[j] = 1.0;
    flag = cs_fwd(m, seed, du, dp, col, dy);
    for (int i = 0; i < NX; ++i) m->s.J[i * NX + j] = col[i];
  }
  memcpy(m->s.v + VR_X, saved, sizeof(saved));
  m->s.v[VR_ST + 2] += NX;
  m->s.jac_valid = !flag;
  m->s.jac_id = ++m->jac_count; /* unique per instance, so a restored state never meets a stale LU */
  return flag;
}

/* LU with partial pivoting of the iteration matrix I - h (A x J) (size NS). */
static int cs_factor(cs_model* m, double h) {
  for (int slot = 0; slot < 2; ++slot)
    if (m->lu_id[slot] == m->s.jac_id && m->lu_h[slot] == h) {
      m->M = m->LU[slot];
      m->P = m->piv[slot];
      return 0;
    }
  int slot = m->lu_next;
  m->lu_next = 1 - slot;
  m->lu_id[slot] = 0; /* invalid until factored */
  double* M = m->LU[slot];
  int* piv = m->piv[slot];
  m->M = M;
  m->P = piv;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      for (int i = 0; i < NX; ++i)
        for (int j = 0; j < NX; ++j)
          M[(a * NX + i) * NS + b * NX + j] = (a == b && i == j ? 1.0 : 0.0) - h * RADAU_A[a][b] * m->s.J[i * NX + j];
  for (int k = 0; k < NS; ++k) {
    int p = k;
    double best = fabs(M[k * NS + k]);
    for (int i = k + 1; i < NS; ++i)
      if (fabs(M[i * NS + k]) > best) best = fabs(M[i * NS + k]), p = i;
    if (best == 0.0) return 1;
    piv[k] = p;
    if (p != k)
      for (int j = 0; j < NS; ++j) {
        double t = M[k * NS + j];
        M[k * NS + j] = M[p * NS + j];
        M[p * NS + j] = t;
      }
    for (int i = k + 1; i < NS; ++i) {
      double l = M[i * NS + k] /= M[k * NS + k];
      if (l != 0.0)
        for (int j = k + 1; j < NS; ++j) M[i * NS + j] -= l * M[k * NS + j];
    }
  }
  m->lu_id[slot] = m->s.jac_id;
  m->lu_h[slot] = h;
  return 0;
}

static void cs_solve(const cs_model* m, double* b) {
  const double* M = m->M;
  for (int k = 0; k < NS; ++k) { /* P b (whole rows were swapped in cs_factor) */
    int p = m->P[k];
    if (p != k) {
      double t = b[k];
      b[k] = b[p];
      b[p] = t;
    }
  }
  for (int k = 0; k < NS; ++k)
    for (int i = k + 1; i < NS; ++i) b[i] -= M[i * NS + k] * b[k];
  for (int k = NS - 1; k >= 0; --k) {
    for (int j = k + 1; j < NS; ++j) b[k] -= M[k * NS + j] * b[j];
    b[k] /= M[k * NS + k];
  }
}

static double cs_norm(const cs_model* m, const double* d, const double* x) {
  double s = 0.0;
  for (int i = 0; i < NX; ++i) {
    double w = m->s.atol + m->s.rtol * fabs(x[i]);
    s += (d[i] / w) * (d[i] / w);
  }
  return sqrt(s / NX);
}

/* One Radau IIA step x0 -> x1 of size h (iteration matrix already factored for h).
 * Returns 0 on convergence, 1 if Newton fails (caller shrinks the step). */
static int cs_radau(cs_model* m, const double* x0, double h, double* x1) {
  double Z[NS], F[NS], G[NS], X[NX];
  memset(Z, 0, sizeof(Z));
  double prev = 0.0;
  for (int it = 0; it < 8; ++it) {
    for (int a = 0; a < 3; ++a) {
      for (int i = 0; i < NX; ++i) X[i] = x0[i] + Z[a * NX + i];
      if (cs_rhs(m, X, F + a * NX, NULL)) return 1;
    }
    for (int a = 0; a < 3; ++a)
      for (int i = 0; i < NX; ++i) {
        double s = 0.0;
        for (int b = 0; b < 3; ++b) s += RADAU_A[a][b] * F[b * NX + i];
        G[a * NX + i] = h * s - Z[a * NX + i];
      }
    cs_solve(m, G);
    double nrm = 0.0;
    for (int a = 0; a < 3; ++a) {
      double na = cs_norm(m, G + a * NX, x0);
      nrm = na > nrm ? na : nrm;
    }
#ifdef COSIM_DEBUG
    fprintf(stderr, "  newton it=%d nrm=%g\n", it, nrm);
#endif
    for (int k = 0; k < NS; ++k) Z[k] += G[k];
    for (int k = 0; k < NS; ++k)
      if (!isfinite(Z[k])) return 1;
    if (nrm <= 0.03) {
      for (int i = 0; i < NX; ++i) x1[i] = x0[i] + Z[2 * NX + i];
      if (it >= 4) m->s.jac_valid = 0; /* slow convergence: fresh Jacobian next step */
      return 0;
    }
    if (it > 0 && nrm > prev) return 1; /* diverging */
    prev = nrm;
  }
  return 1;
}
#endif

#if defined(__GNUC__)
#define CS_UNUSED __attribute__((unused))
#else
#define CS_UNUSED
#endif

/* Advance the states from t to t + H with the inputs held; returns 0 on success. */
CS_UNUSED static int cs_do_step(cs_model* m, double t, double H) {
#if NX > 0
  double* x = m->s.v + VR_X;
  double xf[NX], xm[NX], xh[NX], d[NX];
  double tau = 0.0, h = m->s.h_int > 0.0 ? m->s.h_int : H;
  int fails = 0;
#ifdef COSIM_RESTART_EACH_STEP /* benchmarks only: forget the step size and the Jacobian at every doStep */
  h = H;
  m->s.jac_valid = 0;
#endif
  while (tau < H) {
    double rest = H - tau;
    double hs = h < rest ? h : rest;
    if (rest - hs < 1e-10 * H) hs = rest;
    if (!m->s.jac_valid && cs_jacobian(m, x)) return 1;
    int bad = cs_factor(m, hs) || cs_radau(m, x, hs, xf);
    bad = bad || cs_factor(m, 0.5 * hs) || cs_radau(m, x, 0.5 * hs, xm) || cs_radau(m, xm, 0.5 * hs, xh);
    if (bad) {
#ifdef COSIM_DEBUG
      fprintf(stderr, "t=%g hs=%g newton failed\n", t + tau, hs);
#endif
      if (++fails > 40 || hs < 1e-14 * (fabs(t) + H)) return 1;
      h = 0.25 * hs;
      m->s.jac_valid = 0;
      m->s.v[VR_ST + 1] += 1.0;
      continue;
    }
    for (int i = 0; i < NX; ++i) d[i] = xh[i] - xf[i];
    double err = cs_norm(m, d, xh) / 31.0;
#ifdef COSIM_DEBUG
    fprintf(stderr, "t=%g hs=%g err=%g\n", t + tau, hs, err);
#endif
    double fac = err > 0.0 ? 0.9 * pow(err, -1.0 / 6.0) : 4.0;
    fac = fac > 4.0 ? 4.0 : (fac < 0.2 ? 0.2 : fac);
    if (err <= 1.0) {
      memcpy(x, xh, sizeof(xh));
      tau = (hs == rest) ? H : tau + hs;
      m->s.v[VR_ST] += 1.0;
      if (hs == rest && fac > 1.0 && h > hs) fac = 1.0; /* a short last step says nothing about h */
      h = (hs == rest && h > hs) ? h : hs * fac;
      fails = 0;
    } else {
      m->s.v[VR_ST + 1] += 1.0;
      if (++fails > 40) return 1;
      h = hs * fac;
    }
  }
  m->s.h_int = h;
#else
  (void)H;
#endif
  m->s.v[VR_TIME] = t + H;
  m->s.dirty = 1;
  return cs_evaluate(m) || !cs_finite(m);
}

/* Directional derivative: seeds on knowns (states, inputs, parameters) -> unknowns
 * (outputs, derivatives, states).  Returns 0 on success, 1 for a bad value reference. */
static int cs_directional(cs_model* m, const unsigned int* unknowns, size_t n_unknowns,
                          const unsigned int* knowns, size_t n_knowns, const double* seed,
                          double* sens) {
  double dx[NVEC], du[NU > 0 ? NU : 1], dp[NP > 0 ? NP : 1], dxdot[NVEC], dy[NY > 0 ? NY : 1];
  memset(dx, 0, sizeof(dx));
  memset(du, 0, sizeof(du));
  memset(dp, 0, sizeof(dp));
  for (size_t k = 0; k < n_knowns; ++k) {
    unsigned int vr = knowns[k];
    switch (cs_kind(vr)) {
      case K_X: dx[vr - VR_X] = seed[k]; break;
      case K_U: du[vr - VR_U] += seed[k]; break;
      case K_P: dp[vr - VR_P] = seed[k]; break;
#if NUD > 0
      case K_UR: du[UD_INDEX[vr - VR_UR]] += seed[k]; break; /* the model sees reference + deviation */
#endif
      default: return 1;
    }
  }
  if (cs_fwd(m, dx, du, dp, dxdot, dy)) return 1;
  for (size_t k = 0; k < n_unknowns; ++k) {
    unsigned int vr = unknowns[k];
    switch (cs_kind(vr)) {
      case K_Y: sens[k] = dy[vr - VR_Y]; break;
#if NYD > 0
      case K_YD: sens[k] = dy[YD_INDEX[vr - VR_YD]]; break;
#endif
      case K_DX: sens[k] = dxdot[vr - VR_DX]; break;
      case K_X: sens[k] = dx[vr - VR_X]; break;
      default: return 1;
    }
  }
  return 0;
}

/* Read values; 0 ok, 1 bad reference, 2 evaluation failed. */
static int cs_get(cs_model* m, const unsigned int* vrs, size_t n, double* values) {
  for (size_t k = 0; k < n; ++k)
    if (vrs[k] >= NVR) return 1;
  if (m->s.phase >= 1 && cs_evaluate(m)) return 2;
  for (size_t k = 0; k < n; ++k) {
#if NYD > 0
    if (vrs[k] >= VR_YD) { /* a deviation output */
      unsigned int j = vrs[k] - VR_YD;
      values[k] = m->s.v[VR_Y + YD_INDEX[j]] - m->s.v[VR_YR + j];
      continue;
    }
#endif
    values[k] = m->s.v[vrs[k]];
  }
  return 0;
}

/* Write values; 0 ok, 1 bad or read-only reference.  `states_writable`: an ME importer may set
 * states (fmi2SetContinuousStates goes through here with 1). */
static int cs_set(cs_model* m, const unsigned int* vrs, size_t n, const double* values, int states_writable) {
  for (size_t k = 0; k < n; ++k) {
    int kind = cs_kind(vrs[k]);
    if (kind == K_U || (kind == K_P && m->s.phase < 3)) continue;
    if ((kind == K_X0 || kind == K_UR || kind == K_YR) && m->s.phase < 2) continue;
    if (kind == K_X && states_writable) continue;
    return 1;
  }
  for (size_t k = 0; k < n; ++k) m->s.v[vrs[k]] = values[k];
  m->s.dirty = 1;
  return 0;
}

/* FMU state snapshots and their serialisation (a fixed-size copy of cs_state). */
static void* cs_state_copy(const cs_model* m) {
  cs_state* s = (cs_state*)malloc(sizeof(cs_state));
  if (s) *s = m->s;
  return s;
}

static int cs_state_restore(cs_model* m, const void* state) {
  const cs_state* s = (const cs_state*)state;
  if (!s || s->magic != STATE_MAGIC) return 1;
  m->s = *s;
  return 0;
}

#endif /* COSIM_CORE_H */
