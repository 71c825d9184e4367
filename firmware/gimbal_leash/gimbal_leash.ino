// Gimbal + leash load cell board: the microcontroller end of the line protocol documented in
// drivers/gimbal_leash_protocol.py (115200 8N1, NMEA-style sentences "$K,f1,f2*CS\r\n", CS =
// XOR of the characters between '$' and '*', two upper-case hex digits).
//
//   host -> board  $Q              who are you?            -> $I,gimbal_leash,1
//                  $G,<pan>,<tilt> set-point [mrad]; pan ccw about body z, tilt > 0 looks down
//   board -> host  $A,<ms>,<pan>,<tilt>  measured angles [mrad], 50 Hz (servo feedback pots)
//                  $L,<ms>,<counts>      raw HX711 reading (24-bit signed), each sample (80 Hz)
//                  $E,<code>,<text>      1 = load cell not responding, 2 = servo feedback lost
//
// Hardware (Arduino Uno/Nano class): pan and tilt servos with analog position feedback
// (signal on D9/D10, feedback on A0/A1), an HX711 load-cell amplifier (DOUT D3, SCK D2) set to
// 80 samples/s (its RATE pin high). The host does the calibration; the board sends raw counts.

#include <Servo.h>

const int PAN_PIN = 9, TILT_PIN = 10, PAN_FB = A0, TILT_FB = A1, HX_DOUT = 3, HX_SCK = 2;
// Servo angle = (mrad + OFFSET) / SCALE microseconds of pulse; feedback ADC -> mrad linearly.
// Measure these for the gimbal at hand (the protocol carries radians, not pulses).
const long PAN_US_CENTRE = 1500, TILT_US_CENTRE = 1500;
const float US_PER_MRAD = 0.3183;  // a 180-degree servo over 1000 us: 1000 / 3141.6
const float PAN_FB_MRAD_PER_ADC = 6.283, TILT_FB_MRAD_PER_ADC = 6.283;
const int PAN_FB_CENTRE = 512, TILT_FB_CENTRE = 512;
const unsigned long STATE_PERIOD_MS = 20, HX_TIMEOUT_MS = 200;

Servo pan, tilt;
char line[48];
byte len = 0;
unsigned long lastState = 0, lastSample = 0;
bool hxFault = false;

void send(const char *body) {
  byte cs = 0;
  for (const char *p = body; *p; ++p) cs ^= *p;
  char tail[6];
  snprintf(tail, sizeof tail, "*%02X\r\n", cs);
  Serial.print('$');
  Serial.print(body);
  Serial.print(tail);
}

void hello() { send("I,gimbal_leash,1"); }

bool checksumOk(char *s) {  // s = "K,...*CS" without '$'; cuts it at '*'
  char *star = strchr(s, '*');
  if (!star || strlen(star) < 3) return false;
  byte cs = 0;
  for (char *p = s; p < star; ++p) cs ^= *p;
  *star = 0;
  return cs == (byte)strtol(star + 1, NULL, 16);
}

void handle(char *s) {
  if (!checksumOk(s)) return;  // the host counts on the board ignoring corrupt commands
  if (s[0] == 'Q') {
    hello();
  } else if (s[0] == 'G' && s[1] == ',') {
    char *rest;
    long p = strtol(s + 2, &rest, 10);
    if (*rest != ',') return;
    long t = strtol(rest + 1, NULL, 10);
    pan.writeMicroseconds(PAN_US_CENTRE + (long)(p * US_PER_MRAD));
    tilt.writeMicroseconds(TILT_US_CENTRE + (long)(t * US_PER_MRAD));
  }
}

long readHx711() {  // 24 bits, MSB first, then one pulse for gain 128 on channel A
  long v = 0;
  for (byte i = 0; i < 24; ++i) {
    digitalWrite(HX_SCK, HIGH);
    v = (v << 1) | digitalRead(HX_DOUT);
    digitalWrite(HX_SCK, LOW);
  }
  digitalWrite(HX_SCK, HIGH);
  digitalWrite(HX_SCK, LOW);
  if (v & 0x800000L) v |= 0xFF000000L;  // sign-extend
  return v;
}

void setup() {
  Serial.begin(115200);
  pinMode(HX_SCK, OUTPUT);
  pinMode(HX_DOUT, INPUT);
  pan.attach(PAN_PIN);
  tilt.attach(TILT_PIN);
  pan.writeMicroseconds(PAN_US_CENTRE);
  tilt.writeMicroseconds(TILT_US_CENTRE);
  hello();
}

void loop() {
  while (Serial.available()) {
    char c = Serial.read();
    if (c == '$') {
      len = 0;
    } else if (c == '\n' || c == '\r') {
      line[len] = 0;
      if (len) handle(line);
      len = 0;
    } else if (len < sizeof line - 1) {
      line[len++] = c;
    }
  }
  unsigned long now = millis();
  char body[40];
  if (digitalRead(HX_DOUT) == LOW) {  // a new sample is ready
    snprintf(body, sizeof body, "L,%lu,%ld", now, readHx711());
    send(body);
    lastSample = now;
    hxFault = false;
  } else if (!hxFault && now - lastSample > HX_TIMEOUT_MS) {
    send("E,1,HX711 not ready");
    hxFault = true;
  }
  if (now - lastState >= STATE_PERIOD_MS) {
    lastState = now;
    long p = (long)((analogRead(PAN_FB) - PAN_FB_CENTRE) * PAN_FB_MRAD_PER_ADC);
    long t = (long)((analogRead(TILT_FB) - TILT_FB_CENTRE) * TILT_FB_MRAD_PER_ADC);
    snprintf(body, sizeof body, "A,%lu,%ld,%ld", now, p, t);
    send(body);
  }
}
