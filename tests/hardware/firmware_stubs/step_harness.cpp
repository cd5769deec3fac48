// The sketch's step generator on a simulated clock: prints each step's time (us)
// and direction, for tests/hardware/test_firmware.py to check the profile.
// Usage: step_harness MODE TARGET MAX_SPEED ACCEL  (MODE: run | constant)
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#define HIGH 1
#define LOW 0
#define OUTPUT 1
static unsigned long clock_us = 0;
static int dir_level = 0, step_level = 0;
static long steps = 0;
inline void pinMode(int, int) {}
inline unsigned long micros() { return clock_us; }
inline void delayMicroseconds(unsigned int) {}
inline void digitalWrite(int pin, int level) {
  if (pin == 5) dir_level = level;
  if (pin == 2) {
    if (level == HIGH && step_level == LOW) {
      printf("%lu %d\n", clock_us, dir_level ? 1 : -1);
      steps++;
    }
    step_level = level;
  }
}
template <class A, class B> inline auto min(A a, B b) -> decltype(a + b) { return a < b ? a : b; }
#include "step_generator.h"

int main(int argc, char **argv) {
  if (argc != 5) return 2;
  bool constant = strcmp(argv[1], "constant") == 0;
  StepGenerator g(2, 5);
  g.setMaxSpeed(atof(argv[3]));
  g.setAcceleration(atof(argv[4]));
  g.setSpeed(atof(argv[3]));
  g.moveTo(atol(argv[2]));
  for (long i = 0; i < 2000000000L; i++) {  // 1 us ticks, at most 2000 s
    bool going = constant ? g.runSpeedToPosition() : g.run();
    if (!going) break;
    clock_us += 1;
  }
  printf("end %ld %ld\n", g.currentPosition(), g.distanceToGo());
  return 0;
}
