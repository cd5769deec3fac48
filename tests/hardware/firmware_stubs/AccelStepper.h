#pragma once
// A stepper that arrives at once: the protocol, not the motion, is under test.
struct AccelStepper {
  enum { DRIVER = 1 };
  long pos = 0, target = 0;
  AccelStepper(int, int, int) {}
  void setMaxSpeed(float) {}
  void setAcceleration(float) {}
  void moveTo(long t) { target = t; }
  void move(long d) { target = pos + d; }
  long distanceToGo() { return target - pos; }
  void setSpeed(float) {}
  bool runSpeedToPosition() { return run(); }
  bool run() { pos = target; return false; }
  void setCurrentPosition(long p) { pos = target = p; }
  long currentPosition() { return pos; }
  long targetPosition() { return target; }
  void stop() {}
};
