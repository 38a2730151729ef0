/* How far glibc's libmvec 4-lane cos and sin (used by the generated kernels on x86-64
 * with AVX2) are from libm's scalar cos and sin, in units of the last place.
 *
 *     gcc -O2 bench/trig_accuracy.c -o /tmp/trig_accuracy -lm && /tmp/trig_accuracy
 *
 * glibc documents no accuracy for its vector functions, so we measure it.
 */
#include <immintrin.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

__attribute__((target("avx2"))) __m256d _ZGVdN4v_cos(__m256d x);
__attribute__((target("avx2"))) __m256d _ZGVdN4v_sin(__m256d x);

static double ulps(double got, double want) {
  return fabs(got - want) / (nextafter(fabs(want), INFINITY) - fabs(want));
}

__attribute__((target("avx2"))) static double worst(int n, double range) {
  double x[4], s[4], c[4], w = 0.0;
  int k, j;
  srand(1);
  for (k = 0; k < n; ++k) {
    for (j = 0; j < 4; ++j) x[j] = ((double)rand() / RAND_MAX * 2.0 - 1.0) * range;
    const __m256d v = _mm256_loadu_pd(x);
    _mm256_storeu_pd(s, _ZGVdN4v_sin(v));
    _mm256_storeu_pd(c, _ZGVdN4v_cos(v));
    for (j = 0; j < 4; ++j) {
      w = fmax(w, fmax(ulps(s[j], sin(x[j])), ulps(c[j], cos(x[j]))));
    }
  }
  return w;
}

int main(void) {
  if (!__builtin_cpu_supports("avx2")) {
    puts("this processor has no AVX2: the kernels use libm's cos and sin");
    return 0;
  }
  printf("max difference from libm: %.2f ulp (4e6 angles in [-50, 50] rad)\n",
         worst(1000000, 50.0));
  return 0;
}
