#include <chrono>
#include <cstdio>
#include <immintrin.h>
int main() {
  const long N = 200000000;
  auto t0 = std::chrono::steady_clock::now();
  // 8 independent scalar integer add chains (1 cycle latency) + loop overhead
  long a0=1,a1=2,a2=3,a3=4,a4=5,a5=6,a6=7,a7=8;
  for (long i = 0; i < N; ++i) { asm volatile("add $1,%0\n add $1,%1\n add $1,%2\n add $1,%3\n add $1,%4\n add $1,%5\n add $1,%6\n add $1,%7" : "+r"(a0),"+r"(a1),"+r"(a2),"+r"(a3),"+r"(a4),"+r"(a5),"+r"(a6),"+r"(a7)); }
  auto t1 = std::chrono::steady_clock::now();
  __m512 z0=_mm512_set1_ps(1),z1=z0,z2=z0,z3=z0,z4=z0,z5=z0,z6=z0,z7=z0; const __m512 c=_mm512_set1_ps(1e-9f);
  for (long i = 0; i < N; ++i) { asm volatile("vaddps %8,%0,%0\n vaddps %8,%1,%1\n vaddps %8,%2,%2\n vaddps %8,%3,%3\n vaddps %8,%4,%4\n vaddps %8,%5,%5\n vaddps %8,%6,%6\n vaddps %8,%7,%7" : "+v"(z0),"+v"(z1),"+v"(z2),"+v"(z3),"+v"(z4),"+v"(z5),"+v"(z6),"+v"(z7) : "v"(c)); }
  auto t2 = std::chrono::steady_clock::now();
  __m128 s0=_mm_set1_ps(1),s1=s0,s2=s0,s3=s0,s4=s0,s5=s0,s6=s0,s7=s0; const __m128 d=_mm_set1_ps(1e-9f);
  for (long i = 0; i < N; ++i) { asm volatile("vaddss %8,%0,%0\n vaddss %8,%1,%1\n vaddss %8,%2,%2\n vaddss %8,%3,%3\n vaddss %8,%4,%4\n vaddss %8,%5,%5\n vaddss %8,%6,%6\n vaddss %8,%7,%7" : "+x"(s0),"+x"(s1),"+x"(s2),"+x"(s3),"+x"(s4),"+x"(s5),"+x"(s6),"+x"(s7) : "x"(d)); }
  auto t3 = std::chrono::steady_clock::now();
  auto ns = [](auto a, auto b){ return std::chrono::duration<double, std::nano>(b-a).count(); };
  printf("int add: %.3f ns/iter (10 instr)\nzmm add: %.3f ns/iter (10 instr)\nscalar fp add: %.3f ns/iter\n", ns(t0,t1)/N, ns(t1,t2)/N, ns(t2,t3)/N);
  printf("%ld %f %f\n", a0+a7, _mm512_reduce_add_ps(z0)+_mm512_reduce_add_ps(z7), _mm_cvtss_f32(s0)+_mm_cvtss_f32(s7));
}
