/* FMI 2.0 co-simulation interface of ceps-ctrl's compiled plant (ceps_ctrl/fmu.py writes the rest).
 *
 * Compiled with CasADi's generated code of three functions and a model header (fmu_model.h)
 * that names them and holds the model's sizes, start values and settings:
 *   FMU_DISC  (x, xc, m_held, exo, w, mask, p, pc) -> (u, xc_next, meas, cy)
 *             sensors and the discrete law at a sample instant (ceps_ctrl.closed_loop; its
 *             plant outputs y left out: the FMU's are those at the end of a doStep);
 *   FMU_PAR   p -> pp: the step's terms that depend on the plant parameters alone, evaluated
 *             when the parameters change (at reset, and before a doStep after fmi2SetReal of one);
 *   FMU_STEP  (x, u, p, pp, h) -> (x_next, err): one Rosenbrock step with its error estimate;
 *   FMU_OUT   (x, u, p) -> y: the plant's outputs.
 *
 * Time is kept as sample index k (period FMU_TS) and the phase tau in [0, FMU_TS). A doStep of
 * length H, inputs held: at each sample instant (tau = 0) FMU_DISC samples the sensors (no noise:
 * w = 0; quantisation and sensor rates as in the parameter set) and runs the law, whose commands
 * are then held to the next sample; between instants the plant is integrated with the step
 * control of cl_driver.c (per segment [tau, tau_end]):
 *   hh = min(h, tau_end - t);  (x_new, err) = step(x, u, p, hh)
 *   E  = rms(err_i / (atol_i + rtol max(|x_i|, |x_new_i|)))
 *   accept if E <= 1 (and finite); h = hh * clamp(0.9 E^(-1/q), 0.2, 4)
 * with the step size carried over; atol_i = rtol * scale_i. With H = FMU_TS this is the
 * closed-loop simulator's own sequence of steps. The outputs after a step are the plant's at
 * its end with the held inputs, the sensors and law outputs those of the last sample.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_model.h"

/* ---- FMI 2.0 types (FMI 2.0 standard, section 2.1) ---- */
typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void* (*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void*);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
  const fmi2CallbackLogger logger;
  const fmi2CallbackAllocateMemory allocateMemory;
  const fmi2CallbackFreeMemory freeMemory;
  const fmi2StepFinished stepFinished;
  const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#if defined(_WIN32)
#define FMI2_EXPORT __declspec(dllexport)
#else
#define FMI2_EXPORT __attribute__((visibility("default")))
#endif

typedef long long int cl_int;

int FMU_DISC(const double** arg, double** res, cl_int* iw, double* w, int mem);
int FMU_DISC_WORK(cl_int* sz_arg, cl_int* sz_res, cl_int* sz_iw, cl_int* sz_w);
int FMU_PAR(const double** arg, double** res, cl_int* iw, double* w, int mem);
int FMU_PAR_WORK(cl_int* sz_arg, cl_int* sz_res, cl_int* sz_iw, cl_int* sz_w);
int FMU_STEP(const double** arg, double** res, cl_int* iw, double* w, int mem);
int FMU_STEP_WORK(cl_int* sz_arg, cl_int* sz_res, cl_int* sz_iw, cl_int* sz_w);
int FMU_OUT(const double** arg, double** res, cl_int* iw, double* w, int mem);
int FMU_OUT_WORK(cl_int* sz_arg, cl_int* sz_res, cl_int* sz_iw, cl_int* sz_w);

/* value references (all Real): inputs, outputs (plant, sensors, law), parameters (plant, law, rtol) */
#define VR_OUT FMU_NEXO
#define VR_MEAS (VR_OUT + FMU_NYOUT)
#define VR_CY (VR_MEAS + FMU_NCH)
#define VR_P (VR_CY + FMU_NCY)
#define VR_PC (VR_P + FMU_NP)
#define VR_RTOL (VR_PC + FMU_NPC)
#define VR_END (VR_RTOL + 1)

#define A1(n) ((n) > 0 ? (n) : 1)

typedef struct {
  fmi2CallbackFunctions cb;
  char name[64];
  int logging;
  double x[FMU_NX], xc[A1(FMU_NXC)], mh[A1(FMU_NCH)], exo[A1(FMU_NEXO)];
  double u[FMU_NU], y[FMU_NY], meas[A1(FMU_NCH)], cy[A1(FMU_NCY)];
  double p[FMU_NP], pc[A1(FMU_NPC)], pp[A1(FMU_NPP)], rtol, h, tau;
  int pp_stale;                  /* p changed since pp was evaluated */
  long long k;                   /* samples taken */
  double wn[A1(FMU_NCH)], mask[A1(FMU_NCH)];
  double xc_next[A1(FMU_NXC)], xn[FMU_NX], err[FMU_NX], xacc[FMU_NX];
  const double** arg;
  double** res;
  cl_int* iw;
  double* w;
} Instance;

static void logmsg(Instance* s, fmi2Status st, const char* fmt, ...) {
  char buf[512];
  va_list ap;
  if (!s->cb.logger) return;
  va_start(ap, fmt);
  vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  s->cb.logger(s->cb.componentEnvironment, s->name, st, st == fmi2OK ? "log" : "error", "%s", buf);
}

static void* alloc(Instance* s, size_t n, size_t size) {
  return s->cb.allocateMemory ? s->cb.allocateMemory(n, size) : calloc(n, size);
}

static void release(const fmi2CallbackFunctions* cb, void* ptr) {
  if (!ptr) return;
  if (cb->freeMemory) cb->freeMemory(ptr); else free(ptr);
}

/* the plant's inputs from the exogenous inputs and the held commands (FMU_USRC: exo index, or
 * -1 - command index into u as held at the last sample) */
static void assemble_u(Instance* s) {
  int i;
  for (i = 0; i < FMU_NU; ++i)
    if (FMU_USRC[i] >= 0) s->u[i] = s->exo[FMU_USRC[i]];
}

static int outputs(Instance* s) {
  s->arg[0] = s->x; s->arg[1] = s->u; s->arg[2] = s->p;
  s->res[0] = s->y;
  return FMU_OUT(s->arg, s->res, s->iw, s->w, 0);
}

static void reset(Instance* s) {
  int i;
  memset(s->x, 0, sizeof s->x);
  memset(s->mh, 0, sizeof s->mh);
  memset(s->u, 0, sizeof s->u);
  memset(s->meas, 0, sizeof s->meas);
  memset(s->cy, 0, sizeof s->cy);
  memset(s->wn, 0, sizeof s->wn);
  for (i = 0; i < FMU_NXC; ++i) s->xc[i] = FMU_XC0[i];
  for (i = 0; i < FMU_NEXO; ++i) s->exo[i] = FMU_EXO0[i];
  for (i = 0; i < FMU_NP; ++i) s->p[i] = FMU_P0[i];
  for (i = 0; i < FMU_NPC; ++i) s->pc[i] = FMU_PC0[i];
  s->pp_stale = 1;
  s->rtol = FMU_RTOL0;
  s->h = FMU_TS;
  s->tau = 0.0;
  s->k = 0;
}

/* the parametric terms of the step for the current parameters */
static int parametric(Instance* s) {
  int flag;
  if (!s->pp_stale) return 0;
  s->arg[0] = s->p;
  s->res[0] = s->pp;
  flag = FMU_PAR(s->arg, s->res, s->iw, s->w, 0);
  if (!flag) s->pp_stale = 0;
  return flag;
}

/* sensors and law at the sample instant k */
static int sample(Instance* s) {
  int i, flag;
  for (i = 0; i < FMU_NCH; ++i) s->mask[i] = (s->k % FMU_EVERY[i]) == 0 ? 1.0 : 0.0;
  s->arg[0] = s->x; s->arg[1] = s->xc; s->arg[2] = s->mh; s->arg[3] = s->exo;
  s->arg[4] = s->wn; s->arg[5] = s->mask; s->arg[6] = s->p; s->arg[7] = s->pc;
  s->res[0] = s->u; s->res[1] = s->xc_next; s->res[2] = s->meas; s->res[3] = s->cy;
  flag = FMU_DISC(s->arg, s->res, s->iw, s->w, 0);
  if (flag) return flag;
  memcpy(s->xc, s->xc_next, sizeof(double) * FMU_NXC);
  memcpy(s->mh, s->meas, sizeof(double) * FMU_NCH);
  return 0;
}

/* the plant from phase tau to tau_end with the inputs held; 0, or 1 when the step control fails */
static int integrate(Instance* s, double tau_end) {
  double t = s->tau;
  cl_int tries = 0;
  const double expo = -1.0 / FMU_Q;
  memcpy(s->xacc, s->x, sizeof s->x);
  while (t < tau_end * (1.0 - 1e-12)) {
    double rest, hh, sq = 0.0, E;
    int clipped, i;
    if (tries >= FMU_MAX_STEPS || s->h < FMU_H_MIN) return 1;
    rest = tau_end - t;
    clipped = s->h >= rest;
    hh = clipped ? rest : s->h;
    s->arg[0] = s->xacc; s->arg[1] = s->u; s->arg[2] = s->p; s->arg[3] = s->pp; s->arg[4] = &hh;
    s->res[0] = s->xn; s->res[1] = s->err;
    FMU_STEP(s->arg, s->res, s->iw, s->w, 0);
    for (i = 0; i < FMU_NX; ++i) {
      double sc = s->rtol * FMU_SCALE[i] + s->rtol * fmax(fabs(s->xacc[i]), fabs(s->xn[i]));
      double e = s->err[i] / sc;
      sq += e * e;
    }
    E = sqrt(sq / FMU_NX);
    ++tries;
    if (E <= 1.0) {
      double fac = fmin(4.0, fmax(0.2, 0.9 * pow(E + 1e-300, expo)));
      memcpy(s->xacc, s->xn, sizeof s->x);
      t += hh;
      s->h = clipped ? fmax(s->h, hh * fac) : hh * fac;
    } else {
      double fac = isfinite(E) ? fmax(0.2, 0.9 * pow(E, expo)) : 0.2;
      s->h = hh * fac;
    }
  }
  memcpy(s->x, s->xacc, sizeof s->x);
  return 0;
}

/* ---- FMI 2.0 API ---- */
FMI2_EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
FMI2_EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

FMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
  (void)n; (void)cat;
  ((Instance*)c)->logging = on;
  return fmi2OK;
}

FMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                          fmi2String resources, const fmi2CallbackFunctions* cb,
                                          fmi2Boolean visible, fmi2Boolean logging) {
  Instance* s;
  cl_int a1, r1, i1, w1, a2, r2, i2, w2, a3, r3, i3, w3, a4, r4, i4, w4, na, nr, ni, nw;
  (void)resources; (void)visible;
  if (!cb) return NULL;
  if (type != fmi2CoSimulation || !guid || strcmp(guid, FMU_GUID) != 0) {
    if (cb->logger)
      cb->logger(cb->componentEnvironment, name, fmi2Error, "error",
                 "this FMU is co-simulation only, GUID %s", FMU_GUID);
    return NULL;
  }
  s = cb->allocateMemory ? (Instance*)cb->allocateMemory(1, sizeof(Instance))
                         : (Instance*)calloc(1, sizeof(Instance));
  if (!s) return NULL;
  memcpy((void*)&s->cb, cb, sizeof *cb);
  strncpy(s->name, name ? name : "", sizeof s->name - 1);
  s->logging = logging;
  FMU_DISC_WORK(&a1, &r1, &i1, &w1);
  FMU_STEP_WORK(&a2, &r2, &i2, &w2);
  FMU_OUT_WORK(&a3, &r3, &i3, &w3);
  FMU_PAR_WORK(&a4, &r4, &i4, &w4);
  na = a1 > a2 ? a1 : a2; na = na > a3 ? na : a3; na = na > a4 ? na : a4;
  nr = r1 > r2 ? r1 : r2; nr = nr > r3 ? nr : r3; nr = nr > r4 ? nr : r4;
  ni = i1 > i2 ? i1 : i2; ni = ni > i3 ? ni : i3; ni = ni > i4 ? ni : i4;
  nw = w1 > w2 ? w1 : w2; nw = nw > w3 ? nw : w3; nw = nw > w4 ? nw : w4;
  s->arg = (const double**)alloc(s, (size_t)A1(na), sizeof(double*));
  s->res = (double**)alloc(s, (size_t)A1(nr), sizeof(double*));
  s->iw = (cl_int*)alloc(s, (size_t)A1(ni), sizeof(cl_int));
  s->w = (double*)alloc(s, (size_t)A1(nw), sizeof(double));
  if (!s->arg || !s->res || !s->iw || !s->w) {
    logmsg(s, fmi2Error, "out of memory");
    return NULL;
  }
  reset(s);
  return s;
}

FMI2_EXPORT void fmi2FreeInstance(fmi2Component c) {
  Instance* s = (Instance*)c;
  fmi2CallbackFunctions cb;
  if (!s) return;
  memcpy((void*)&cb, &s->cb, sizeof cb);
  release(&cb, (void*)s->arg); release(&cb, s->res); release(&cb, s->iw); release(&cb, s->w);
  release(&cb, s);
}

FMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol,
                                           fmi2Real t0, fmi2Boolean stop_defined, fmi2Real t_stop) {
  Instance* s = (Instance*)c;
  (void)tol_defined; (void)tol; (void)stop_defined; (void)t_stop;
  if (t0 != 0.0) {
    logmsg(s, fmi2Error, "the plant starts at rest at t = 0; start time %g is not supported", t0);
    return fmi2Error;
  }
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

FMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  Instance* s = (Instance*)c;
  assemble_u(s);
  return outputs(s) ? fmi2Error : fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

FMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c) { reset((Instance*)c); return fmi2OK; }

static double* variable(Instance* s, fmi2ValueReference vr) {
  if (vr < VR_OUT) return &s->exo[vr];
  if (vr < VR_MEAS) return &s->y[FMU_YOUT[vr - VR_OUT]];
  if (vr < VR_CY) return &s->meas[vr - VR_MEAS];
  if (vr < VR_P) return &s->cy[vr - VR_CY];
  if (vr < VR_PC) return &s->p[vr - VR_P];
  if (vr < VR_RTOL) return &s->pc[vr - VR_PC];
  if (vr < VR_END) return &s->rtol;
  return NULL;
}

FMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
  Instance* s = (Instance*)c;
  size_t i;
  for (i = 0; i < n; ++i) {
    double* v = variable(s, vr[i]);
    if (!v) { logmsg(s, fmi2Error, "no Real with value reference %u", vr[i]); return fmi2Error; }
    value[i] = *v;
  }
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
  Instance* s = (Instance*)c;
  size_t i;
  for (i = 0; i < n; ++i) {
    double* v;
    if ((vr[i] >= VR_OUT && vr[i] < VR_P) || vr[i] >= VR_END) {
      logmsg(s, fmi2Error, "value reference %u is not an input or a parameter", vr[i]);
      return fmi2Error;
    }
    v = variable(s, vr[i]);
    *v = value[i];
    if (vr[i] >= VR_P && vr[i] < VR_PC) s->pp_stale = 1;
  }
  assemble_u(s);
  return fmi2OK;
}

#define NO_VARIABLES(T, F)                                                                       \
  FMI2_EXPORT fmi2Status F(fmi2Component c, const fmi2ValueReference vr[], size_t n, T value[]) { \
    (void)vr; (void)value;                                                                       \
    if (n) { logmsg((Instance*)c, fmi2Error, "this FMU has Real variables only"); return fmi2Error; } \
    return fmi2OK;                                                                               \
  }
NO_VARIABLES(fmi2Integer, fmi2GetInteger)
NO_VARIABLES(fmi2Boolean, fmi2GetBoolean)
NO_VARIABLES(fmi2String, fmi2GetString)
NO_VARIABLES(const fmi2Integer, fmi2SetInteger)
NO_VARIABLES(const fmi2Boolean, fmi2SetBoolean)
NO_VARIABLES(const fmi2String, fmi2SetString)

static fmi2Status unsupported(fmi2Component c, const char* what) {
  logmsg((Instance*)c, fmi2Error, "%s is not supported by this FMU", what);
  return fmi2Error;
}

FMI2_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* st) { (void)st; return unsupported(c, "fmi2GetFMUstate"); }
FMI2_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) { (void)st; return unsupported(c, "fmi2SetFMUstate"); }
FMI2_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* st) { (void)st; return unsupported(c, "fmi2FreeFMUstate"); }
FMI2_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t* n) {
  (void)st; (void)n; return unsupported(c, "fmi2SerializedFMUstateSize");
}
FMI2_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[], size_t n) {
  (void)st; (void)b; (void)n; return unsupported(c, "fmi2SerializeFMUstate");
}
FMI2_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* st) {
  (void)st; (void)b; (void)n; return unsupported(c, "fmi2DeSerializeFMUstate");
}
FMI2_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                                    const fmi2ValueReference z[], size_t nz,
                                                    const fmi2Real dv[], fmi2Real dz[]) {
  (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
  return unsupported(c, "fmi2GetDirectionalDerivative");
}
FMI2_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                                   const fmi2Integer order[], const fmi2Real value[]) {
  (void)vr; (void)n; (void)order; (void)value;
  return unsupported(c, "fmi2SetRealInputDerivatives");
}
FMI2_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                                    const fmi2Integer order[], fmi2Real value[]) {
  (void)vr; (void)n; (void)order; (void)value;
  return unsupported(c, "fmi2GetRealOutputDerivatives");
}

FMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real H, fmi2Boolean no_prior) {
  Instance* s = (Instance*)c;
  double remaining = H;
  double now = (double)s->k * FMU_TS + s->tau;
  (void)no_prior;
  if (H < 0.0 || fabs(t - now) > 1e-9 * (1.0 + fabs(now))) {
    logmsg(s, fmi2Error, "doStep at t = %.9g s with step %g s; the FMU is at %.9g s", t, H, now);
    return fmi2Error;
  }
  if (parametric(s)) {
    logmsg(s, fmi2Error, "the step's parametric terms failed at t = %.6f s", now);
    return fmi2Error;
  }
  while (remaining > 1e-12 * FMU_TS) {
    double seg;
    if (s->tau == 0.0) {
      int flag = sample(s);
      if (flag) {
        logmsg(s, fmi2Error, "the sensors and law failed at t = %.6f s (generated code status %d)",
               (double)s->k * FMU_TS, flag);
        return fmi2Error;
      }
    }
    seg = FMU_TS - s->tau;
    if (seg > remaining) seg = remaining;
    if (integrate(s, s->tau + seg)) {
      logmsg(s, fmi2Error, "the integrator did not complete [%.6f, %.6f] s within %d steps",
             (double)s->k * FMU_TS + s->tau, (double)s->k * FMU_TS + s->tau + seg, FMU_MAX_STEPS);
      return fmi2Error;
    }
    remaining -= seg;
    s->tau += seg;
    if (s->tau >= FMU_TS * (1.0 - 1e-12)) {
      s->tau = 0.0;
      s->k += 1;
    }
  }
  return outputs(s) ? fmi2Error : fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }
FMI2_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status* v) {
  (void)k; (void)v; return unsupported(c, "fmi2GetStatus");
}
FMI2_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real* v) {
  Instance* s = (Instance*)c;
  if (k == fmi2LastSuccessfulTime) { *v = (double)s->k * FMU_TS + s->tau; return fmi2OK; }
  return unsupported(c, "fmi2GetRealStatus");
}
FMI2_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer* v) {
  (void)k; (void)v; return unsupported(c, "fmi2GetIntegerStatus");
}
FMI2_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean* v) {
  if (k == fmi2Terminated) { *v = 0; return fmi2OK; }
  return unsupported(c, "fmi2GetBooleanStatus");
}
FMI2_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String* v) {
  (void)k; (void)v; return unsupported(c, "fmi2GetStringStatus");
}
