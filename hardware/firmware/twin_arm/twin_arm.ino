// Firmware of the benchmark arm: the line protocol of hardware/PROTOCOL.md.
// Board: Arduino Uno/Nano (ATmega328P) or any AccelStepper-capable board.
// Libraries: AccelStepper (Mike McCauley), Servo (Arduino).
// Wiring: see README.md beside this file.

#include <AccelStepper.h>
#include <Servo.h>

const char VERSION[] = "twin-arm 1.0";
const float STEPS_PER_MM = 80.0;      // GT2 belt, 20-tooth pulley, 1/16 microstepping
const float SLIDE_MAX_MM = 200.0;
const float YAW_LIMIT = 60.0, PITCH_LIMIT = 45.0;  // degrees
const int QUEUE_SIZE = 8;

const int PIN_STEP = 2, PIN_DIR = 5, PIN_ENABLE = 8, PIN_LIMIT = 9;
const int PIN_YAW = 10, PIN_PITCH = 11;
// Servo pulse map: microseconds at -90 and +90 degrees (calibrate per servo).
const int YAW_US_MIN = 544, YAW_US_MAX = 2400, PITCH_US_MIN = 544, PITCH_US_MAX = 2400;

AccelStepper slide(AccelStepper::DRIVER, PIN_STEP, PIN_DIR);
Servo yawServo, pitchServo;

struct Move { float s, y, p, feed; };
Move queue[QUEUE_SIZE];
int qHead = 0, qCount = 0;
bool homed = false, alarm = false, moving = false;
float yawNow = 0, pitchNow = 0, yawGoal = 0, pitchGoal = 0;
float servoSpeed = 120.0, servoAccel = 1200.0;  // deg/s, deg/s^2 ($111, $121)
float slideSpeed = 50.0, slideAccel = 400.0;     // mm/s, mm/s^2 ($110, $120)
unsigned long lastServoUs = 0;
char line[64];
int lineLen = 0;

int degToUs(float deg, int usMin, int usMax) {
  return usMin + (int)((deg + 90.0) / 180.0 * (usMax - usMin));
}

void applySpeeds(float feed) {
  slide.setMaxSpeed(slideSpeed * STEPS_PER_MM * feed);
  slide.setAcceleration(slideAccel * STEPS_PER_MM);
}

void startNext() {
  if (qCount == 0 || alarm) { moving = false; return; }
  Move &m = queue[qHead];
  applySpeeds(m.feed);
  slide.moveTo(lround(m.s * STEPS_PER_MM));
  yawGoal = m.y;
  pitchGoal = m.p;
  moving = true;
}

// Servos have no speed control of their own: step their command towards the goal.
void stepServos() {
  unsigned long now = micros();
  float dt = (now - lastServoUs) * 1e-6;
  if (dt < 0.002) return;
  lastServoUs = now;
  float maxStep = servoSpeed * dt;
  yawNow += constrain(yawGoal - yawNow, -maxStep, maxStep);
  pitchNow += constrain(pitchGoal - pitchNow, -maxStep, maxStep);
  yawServo.writeMicroseconds(degToUs(yawNow, YAW_US_MIN, YAW_US_MAX));
  pitchServo.writeMicroseconds(degToUs(pitchNow, PITCH_US_MIN, PITCH_US_MAX));
}

bool idle() {
  return slide.distanceToGo() == 0 && fabs(yawGoal - yawNow) < 0.05 && fabs(pitchGoal - pitchNow) < 0.05;
}

void service() {
  slide.run();
  stepServos();
  if (moving && idle()) {
    qHead = (qHead + 1) % QUEUE_SIZE;
    qCount--;
    startNext();
  }
}

void home() {
  digitalWrite(PIN_ENABLE, LOW);
  slide.setMaxSpeed(10 * STEPS_PER_MM);
  slide.move(-(long)((SLIDE_MAX_MM + 10) * STEPS_PER_MM));
  while (digitalRead(PIN_LIMIT) == HIGH && slide.distanceToGo() != 0) slide.run();
  slide.setCurrentPosition(0);
  yawGoal = pitchGoal = 0;
  while (!idle()) service();
  homed = true;
}

void status() {
  const char *state = alarm ? "Alarm" : (moving ? "Run" : "Idle");
  Serial.print('<'); Serial.print(state);
  Serial.print("|S:"); Serial.print(slide.currentPosition() / STEPS_PER_MM, 4);
  Serial.print("|Y:"); Serial.print(yawNow, 2);
  Serial.print("|P:"); Serial.print(pitchNow, 2);
  Serial.println('>');
}

bool number(const char *s, float &out) {
  char *end;
  out = strtod(s, &end);
  return end != s;
}

void handle(char *cmd) {
  if (strcmp(cmd, "V") == 0) { Serial.println(VERSION); Serial.println("ok"); return; }
  if (strcmp(cmd, "?") == 0) { status(); Serial.println("ok"); return; }
  if (strcmp(cmd, "!") == 0) {
    slide.stop(); slide.setCurrentPosition(slide.currentPosition());
    yawGoal = yawNow; pitchGoal = pitchNow; qCount = 0; moving = false; alarm = true;
    Serial.println("ok"); return;
  }
  if (strcmp(cmd, "X") == 0) { alarm = false; homed = false; Serial.println("ok"); return; }
  if (cmd[0] == '$') {
    float v;
    char *eq = strchr(cmd, '=');
    if (!eq || !number(eq + 1, v) || v <= 0) { Serial.println("error:2"); return; }
    int key = atoi(cmd + 1);
    if (key == 110) slideSpeed = v; else if (key == 111) servoSpeed = v;
    else if (key == 120) slideAccel = v; else if (key == 121) servoAccel = v;
    else { Serial.println("error:2"); return; }
    Serial.println("ok"); return;
  }
  if (alarm) { Serial.println("error:9"); return; }
  if (strcmp(cmd, "H") == 0) { home(); Serial.println("ok"); return; }
  if (strcmp(cmd, "M400") == 0) { while ((moving || qCount) && !alarm) service(); Serial.println(alarm ? "error:9" : "ok"); return; }
  if (cmd[0] == 'G' && cmd[1] == '1') {
    if (!homed) { Serial.println("error:9"); return; }
    Move m = {slide.targetPosition() / STEPS_PER_MM, yawGoal, pitchGoal, 1.0};
    for (char *w = strtok(cmd + 2, " "); w; w = strtok(NULL, " ")) {
      float v;
      if (!number(w + 1, v)) { Serial.println("error:2"); return; }
      if (w[0] == 'S') m.s = v; else if (w[0] == 'Y') m.y = v; else if (w[0] == 'P') m.p = v;
      else if (w[0] == 'F') m.feed = constrain(v, 1, 100) / 100.0;
      else { Serial.println("error:2"); return; }
    }
    if (m.s < 0 || m.s > SLIDE_MAX_MM || fabs(m.y) > YAW_LIMIT || fabs(m.p) > PITCH_LIMIT) { Serial.println("error:3"); return; }
    if (qCount >= QUEUE_SIZE) { Serial.println("error:4"); return; }
    queue[(qHead + qCount) % QUEUE_SIZE] = m;
    qCount++;
    if (!moving) startNext();
    Serial.println("ok"); return;
  }
  Serial.println("error:1");
}

void setup() {
  Serial.begin(115200);
  pinMode(PIN_ENABLE, OUTPUT);
  pinMode(PIN_LIMIT, INPUT_PULLUP);
  yawServo.attach(PIN_YAW);
  pitchServo.attach(PIN_PITCH);
  applySpeeds(1.0);
}

void loop() {
  service();
  while (Serial.available()) {
    char c = Serial.read();
    if (c == '\r') continue;
    if (c == '\n') { line[lineLen] = 0; if (lineLen) handle(line); lineLen = 0; }
    else if (lineLen < (int)sizeof(line) - 1) line[lineLen++] = c;
  }
}
