/* How far NAME.c's own cos and sin of the joint positions (NAME_sincos, templates/c/
 * _sincos.c.j2) are from the exact values, in units of the last place (ulp), in double and
 * float; glibc's libm alongside, measured the same way.
 *
 *     python bench/trig_accuracy.py [--float-stride 8]
 *
 * renders the routine for 8 joints in both precisions (trigd_sincos, trigf_sincos:
 * ctcgen.codegen.emit.standalone_sincos), compiles this file with them (gcc -O2 -std=c99,
 * libquadmath) and runs it. The reference is libquadmath's sinq and cosq (113-bit
 * binary128, within an ulp of binary128: 2^-60 of a double's ulp) of the same input; the
 * error is |got - exact| / ulp(exact), ulp(y) = 2^(floor(log2 |y|) - 52) (- 23 in float).
 *
 * double, |q| <= the routine's range (2^18 pi): 10^6 uniform random angles in
 * [-limit, limit] and 10^6 in [-8, 8]; and, where the reduction is hardest, the doubles
 * nearest n pi/2 and their neighbours, for every n = 1 .. 2^19. float, |q| <= 2^7 pi: every
 * FLOAT_STRIDE-th float in [0, limit] (1: all 1.1e9 of them; the routine is odd in sin and
 * even in cos, bit for bit) against double libm's sin and cos (within an ulp of a double:
 * 2^-29 of a float's ulp).
 *
 * Measured (gcc 12.2, glibc 2.36, x86-64; docs/performance.md): the own routine at most
 * 0.767 ulp in double (sin; cos 0.765) over the whole range and 0.500 at the angles nearest
 * n pi/2, 0.790 ulp in float (sin; cos 0.788); glibc's libm 0.515 and 0.561 ulp.
 */
#include <math.h>
#include <quadmath.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#define NQ 8
void trigd_trig(const double q[NQ], double t[2 * NQ]);
void trigf_trig(const float q[NQ], float t[2 * NQ]);

static double ulps(__float128 got, __float128 exact, int mantissa, int emin) {
  int e;
  if (exact == 0) return got == 0 ? 0.0 : HUGE_VAL;
  frexpq(fabsq(exact), &e); /* |exact| = f 2^e, f in [0.5, 1) */
  if (e - 1 < emin) e = emin + 1;
  return (double)(fabsq(got - exact) / ldexpq(1, e - mantissa));
}

static uint64_t state = 88172645463325252u;
static double uniform(void) { /* xorshift64: [0, 1) */
  state ^= state << 13;
  state ^= state >> 7;
  state ^= state << 17;
  return (double)(state >> 11) * 0x1p-53;
}

typedef struct { double own_sin, own_cos, libm_sin, libm_cos; long points; } worst_t;

static void take(worst_t *w, const double q[NQ], const double t[2 * NQ]) {
  int j;
  for (j = 0; j < NQ; ++j) {
    const __float128 s = sinq(q[j]), c = cosq(q[j]);
    w->own_sin = fmax(w->own_sin, ulps(t[NQ + j], s, 53, -1022));
    w->own_cos = fmax(w->own_cos, ulps(t[j], c, 53, -1022));
    w->libm_sin = fmax(w->libm_sin, ulps(sin(q[j]), s, 53, -1022));
    w->libm_cos = fmax(w->libm_cos, ulps(cos(q[j]), c, 53, -1022));
  }
  w->points += NQ;
}

static void print(const char *what, const worst_t *w) {
  printf("%-44s %10ld %8.3f %8.3f %8.3f %8.3f\n", what, w->points, w->own_sin, w->own_cos,
         w->libm_sin, w->libm_cos);
}

int main(int argc, char **argv) {
  const long stride = argc > 1 ? atol(argv[1]) : 8;
  const double dlimit = 0x1.921fb54442d18p+19; /* 2^18 pi */
  const float flimit = 0x1.921fb6p+7f;          /* 2^7 pi */
  double q[NQ], t[2 * NQ];
  worst_t w = {0, 0, 0, 0, 0};
  long k, n;
  int j;

  printf("%-44s %10s %8s %8s %8s %8s\n", "max error [ulp]", "points", "own sin", "own cos",
         "libm sin", "libm cos");
  for (k = 0; k < 1000000 / NQ; ++k) {
    for (j = 0; j < NQ; ++j) q[j] = (2 * uniform() - 1) * dlimit;
    trigd_trig(q, t);
    take(&w, q, t);
  }
  print("double, uniform in [-2^18 pi, 2^18 pi]", &w);
  w = (worst_t){0, 0, 0, 0, 0};
  for (k = 0; k < 1000000 / NQ; ++k) {
    for (j = 0; j < NQ; ++j) q[j] = (2 * uniform() - 1) * 8.0;
    trigd_trig(q, t);
    take(&w, q, t);
  }
  print("double, uniform in [-8, 8]", &w);
  w = (worst_t){0, 0, 0, 0, 0};
  j = 0;
  for (n = 1; n <= 1L << 19; ++n) { /* the doubles nearest n pi/2 (and -), and neighbours */
    const double x = (double)(n * (M_PIq / 2));
    q[j++] = x;
    q[j++] = -x;
    q[j++] = nextafter(x, 0.0);
    q[j++] = nextafter(x, HUGE_VAL);
    if (j == NQ) {
      trigd_trig(q, t);
      take(&w, q, t);
      j = 0;
    }
  }
  print("double, nearest n pi/2 +-1 ulp, n <= 2^19", &w);
  {
    float fq[NQ], ft[2 * NQ], x = 0.0f;
    double fs = 0, fc = 0, ls = 0, lc = 0;
    long points = 0;
    while (x <= flimit) {
      for (j = 0; j < NQ; ++j) {
        fq[j] = x;
        for (k = 0; k < stride; ++k) x = nextafterf(x, HUGE_VALF);
      }
      trigf_trig(fq, ft);
      for (j = 0; j < NQ; ++j) {
        const double s = sin((double)fq[j]), c = cos((double)fq[j]);
        if (fq[j] > flimit) continue;
        fs = fmax(fs, ulps(ft[NQ + j], s, 24, -126));
        fc = fmax(fc, ulps(ft[j], c, 24, -126));
        ls = fmax(ls, ulps(sinf(fq[j]), s, 24, -126));
        lc = fmax(lc, ulps(cosf(fq[j]), c, 24, -126));
        ++points;
      }
    }
    printf("float, every %ld%s float in [0, 2^7 pi]%*s %10ld %8.3f %8.3f %8.3f %8.3f\n", stride,
           stride == 1 ? "st" : "th", stride < 10 ? 6 : 5, "", points, fs, fc, ls, lc);
  }
  return 0;
}
