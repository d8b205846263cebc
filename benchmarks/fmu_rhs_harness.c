/* The right-hand side of a model-exchange FMU timed from C (benchmarks/bench_performance.py):
 * fmi3SetContinuousStates + fmi3GetContinuousStateDerivatives in a loop, without Python around
 * them.  Usage: fmu_rhs_harness BINARY.so NX CALLS REPEATS; prints the best microseconds per
 * call over REPEATS loops of CALLS calls, and a checksum of the derivatives.  The parameters keep
 * their start values (the block's values). */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi3Functions.h"

static double seconds(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(int argc, char** argv) {
  if (argc != 5) return 2;
  void* lib = dlopen(argv[1], RTLD_NOW);
  if (!lib) {
    fprintf(stderr, "%s\n", dlerror());
    return 1;
  }
  size_t nx = (size_t)atoi(argv[2]);
  long calls = atol(argv[3]), repeats = atol(argv[4]);
  fmi3InstantiateModelExchangeTYPE* instantiate = dlsym(lib, "fmi3InstantiateModelExchange");
  fmi3EnterInitializationModeTYPE* enter = dlsym(lib, "fmi3EnterInitializationMode");
  fmi3ExitInitializationModeTYPE* leave = dlsym(lib, "fmi3ExitInitializationMode");
  fmi3SetContinuousStatesTYPE* set_x = dlsym(lib, "fmi3SetContinuousStates");
  fmi3GetContinuousStateDerivativesTYPE* get_dx = dlsym(lib, "fmi3GetContinuousStateDerivatives");
  if (!instantiate || !enter || !leave || !set_x || !get_dx) return 1;
  fmi3Instance c = instantiate("harness", "", "", fmi3False, fmi3False, NULL, NULL);
  if (!c || enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) > fmi3Warning || leave(c) > fmi3Warning) return 1;
  double* x = calloc(nx, sizeof(double));
  double* dx = calloc(nx, sizeof(double));
  double best = INFINITY, checksum = 0.0;
  for (size_t i = 0; i < nx; ++i) x[i] = 0.1 * sin((double)i);
  for (long r = 0; r < repeats; ++r) {
    double t0 = seconds();
    for (long k = 0; k < calls; ++k) {
      x[0] = 0.1 + 1e-9 * (double)(k & 1); /* a new state every call */
      if (set_x(c, x, nx) > fmi3Warning || get_dx(c, dx, nx) > fmi3Warning) return 1;
      checksum += dx[nx - 1];
    }
    double us = (seconds() - t0) / (double)calls * 1e6;
    if (us < best) best = us;
  }
  printf("%.4f %.17g\n", best, checksum);
  return 0;
}
