// llvmpipe (lavapipe) ends all loops of an invocation after 65535 iterations in all, silently (docs/loop_bounds.md);
// real GPUs have no such cap. A kernel calls loopBudgetSpent() after its walk: a loop of `two` (2) iterations that
// the compiler keeps runs once when that budget is gone, and the kernel then sets its loop-status word, so the host
// reports a short render instead of using it.
#ifndef SPLATREL_LOOP_GUARD_GLSL
#define SPLATREL_LOOP_GUARD_GLSL

bool loopBudgetSpent(uint two) {
  uint n = 0u;
  [[dont_unroll]] for (uint k = 0u; k < two; ++k) n += 1u;
  return n < two;
}

#endif
