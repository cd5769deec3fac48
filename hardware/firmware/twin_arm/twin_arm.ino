// Firmware of the benchmark arm: the line protocol of hardware/PROTOCOL.md.
// Board: Arduino Uno/Nano (ATmega328P) or any AccelStepper-capable board.
// Libraries: AccelStepper (Mike McCauley), Servo (Arduino).
// Wiring: see README.md beside this file.

#include <AccelStepper.h>
#include <Servo.h>

const char VERSION[] = "twin-arm 1.0";
const float SLIDE_MAX_MM = 200.0;
const float YAW_LIMIT = 60.0, PITCH_LIMIT = 45.0;  // degrees
const int QUEUE_SIZE = 8;

const int PIN_STEP = 2, PIN_DIR = 5, PIN_ENABLE = 8, PIN_LIMIT = 9;
const int PIN_YAW = 10, PIN_PITCH = 11;

// The $ settings (PROTOCOL.md): the host uploads hardware/calibration.toml at
// connect; these power-on values are the reference build's.
struct Setting { int key; float value; };
Setting settings[] = {
  {100, 80.0}, {101, 1}, {102, 0.0}, {103, 10.0},            // slide: steps/mm, direction, home mm, homing mm/s
  {110, 50.0}, {111, 120.0}, {120, 400.0}, {121, 1200.0},    // speeds, accelerations
  {130, 1500}, {131, 10.0}, {132, 1}, {133, 900}, {134, 2100},  // yaw: us at 0, us/deg, direction, us min, max
  {140, 1500}, {141, 10.0}, {142, 1}, {143, 1000}, {144, 2000}, // pitch
};
const int N_SETTINGS = sizeof(settings) / sizeof(settings[0]);

float &setting(int key) {
  for (int i = 0; i < N_SETTINGS; i++) if (settings[i].key == key) return settings[i].value;
  return settings[0].value;  // not reached: keys are checked first
}
bool known(int key) {
  for (int i = 0; i < N_SETTINGS; i++) if (settings[i].key == key) return true;
  return false;
}

AccelStepper slide(AccelStepper::DRIVER, PIN_STEP, PIN_DIR);
Servo yawServo, pitchServo;

struct Move { float s, y, p, feed, t; };  // t > 0: a timed move (seconds), 0: untimed
Move queue[QUEUE_SIZE];
int qHead = 0, qCount = 0;
bool homed = false, alarm = false, moving = false;
float yawNow = 0, pitchNow = 0, yawGoal = 0, pitchGoal = 0;
float yawSpeed = 0, pitchSpeed = 0;  // deg/s of the current move
bool timed = false;
unsigned long lastServoUs = 0;
char line[64];
int lineLen = 0;

// The servo pulse for a joint angle; base is 130 (yaw) or 140 (pitch).
long degToUs(float deg, int base) {
  return lround(setting(base) + setting(base + 2) * setting(base + 1) * deg);
}
bool pulseOk(float deg, int base) {
  long us = degToUs(deg, base);
  return us >= setting(base + 3) && us <= setting(base + 4);
}
long mmToSteps(float mm) { return lround(setting(101) * (mm - setting(102)) * setting(100)); }
float stepsToMm(long steps) { return setting(102) + setting(101) * steps / setting(100); }

void applySpeeds(float feed) {
  slide.setMaxSpeed(setting(110) * setting(100) * feed);
  slide.setAcceleration(setting(120) * setting(100));
}

void startNext() {
  if (qCount == 0 || alarm) { moving = false; return; }
  Move &m = queue[qHead];
  applySpeeds(m.feed);
  slide.moveTo(mmToSteps(m.s));
  yawGoal = m.y;
  pitchGoal = m.p;
  timed = m.t > 0;
  if (timed) {
    // every joint at the constant speed that arrives after t seconds (a streamed
    // trajectory segment: no stop between segments)
    float steps = fabs((float)slide.distanceToGo());
    slide.setSpeed(min(steps / m.t, setting(110) * setting(100)) * (slide.distanceToGo() < 0 ? -1 : 1));
    yawSpeed = min(fabs(yawGoal - yawNow) / m.t, setting(111));
    pitchSpeed = min(fabs(pitchGoal - pitchNow) / m.t, setting(111));
  } else {
    yawSpeed = pitchSpeed = setting(111) * m.feed;
  }
  moving = true;
}

// Servos have no speed control of their own: step their command towards the goal.
void stepServos() {
  unsigned long now = micros();
  float dt = (now - lastServoUs) * 1e-6;
  if (dt < 0.002) return;
  lastServoUs = now;
  yawNow += constrain(yawGoal - yawNow, -yawSpeed * dt, yawSpeed * dt);
  pitchNow += constrain(pitchGoal - pitchNow, -pitchSpeed * dt, pitchSpeed * dt);
  yawServo.writeMicroseconds(degToUs(yawNow, 130));
  pitchServo.writeMicroseconds(degToUs(pitchNow, 140));
}

bool idle() {
  return slide.distanceToGo() == 0 && fabs(yawGoal - yawNow) < 0.05 && fabs(pitchGoal - pitchNow) < 0.05;
}

void service() {
  if (timed) slide.runSpeedToPosition(); else slide.run();
  stepServos();
  if (moving && idle()) {
    qHead = (qHead + 1) % QUEUE_SIZE;
    qCount--;
    startNext();
  }
}

void home() {
  digitalWrite(PIN_ENABLE, LOW);
  slide.setMaxSpeed(setting(103) * setting(100));
  slide.move(-(long)(setting(101) * (SLIDE_MAX_MM + 10) * setting(100)));  // towards the switch
  while (digitalRead(PIN_LIMIT) == HIGH && slide.distanceToGo() != 0) slide.run();
  slide.setCurrentPosition(0);  // the switch is at home_mm ($102)
  yawGoal = pitchGoal = 0;
  timed = false;
  yawSpeed = pitchSpeed = setting(111);
  while (!idle()) service();
  homed = true;
}

void status() {
  const char *state = alarm ? "Alarm" : (moving ? "Run" : "Idle");
  Serial.print('<'); Serial.print(state);
  Serial.print("|S:"); Serial.print(stepsToMm(slide.currentPosition()), 4);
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
  if (strcmp(cmd, "$$") == 0) {
    for (int i = 0; i < N_SETTINGS; i++) {
      Serial.print('$'); Serial.print(settings[i].key); Serial.print('='); Serial.println(settings[i].value, 4);
    }
    Serial.println("ok"); return;
  }
  if (cmd[0] == '$') {
    float v;
    char *eq = strchr(cmd, '=');
    int key = atoi(cmd + 1);
    if (!known(key)) { Serial.println("error:1"); return; }
    bool sign = key == 101 || key == 132 || key == 142;
    if (!eq || !number(eq + 1, v) || (sign && v != 1 && v != -1) || (!sign && key != 102 && v <= 0)) {
      Serial.println("error:2"); return;
    }
    setting(key) = v;
    Serial.println("ok"); return;
  }
  if (alarm) { Serial.println("error:9"); return; }
  if (strcmp(cmd, "H") == 0) { home(); Serial.println("ok"); return; }
  if (strcmp(cmd, "M400") == 0) { while ((moving || qCount) && !alarm) service(); Serial.println(alarm ? "error:9" : "ok"); return; }
  if (cmd[0] == 'G' && cmd[1] == '1') {
    if (!homed) { Serial.println("error:9"); return; }
    Move m = {stepsToMm(slide.targetPosition()), yawGoal, pitchGoal, 1.0, 0.0};
    for (char *w = strtok(cmd + 2, " "); w; w = strtok(NULL, " ")) {
      float v;
      if (!number(w + 1, v)) { Serial.println("error:2"); return; }
      if (w[0] == 'S') m.s = v; else if (w[0] == 'Y') m.y = v; else if (w[0] == 'P') m.p = v;
      else if (w[0] == 'F') m.feed = constrain(v, 1, 100) / 100.0;
      else if (w[0] == 'T' && v >= 0) m.t = v;
      else { Serial.println("error:2"); return; }
    }
    if (m.s < 0 || m.s > SLIDE_MAX_MM || fabs(m.y) > YAW_LIMIT || fabs(m.p) > PITCH_LIMIT ||
        !pulseOk(m.y, 130) || !pulseOk(m.p, 140)) { Serial.println("error:3"); return; }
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
