// V2F load cell: an HX711 amplifier on an Arduino-class board, streaming the line protocol that
// v2f/hw/loadcell.py reads (documented there):
//   device -> host   $LC,<seq>,<force_mN>,<flags>*<XX>\r\n   at the set rate (default 200 Hz)
//                    $LC,RESET*<XX>\r\n                       once after every power-on or watchdog reset
//                    $LC,TARE*<XX>\r\n                        after a tare
//   host -> device   T\n        tare (zero on the mean of the last 16 samples)
//                    R<hz>\n    set the rate, 1..1000 Hz (the HX711 itself gives 10 or 80 samples/s: at 80 SPS,
//                               rates above 80 Hz repeat the latest sample with a new sequence number)
// XX: XOR of the characters between '$' and '*', two upper-case hex digits. flags bit 0: the amplifier is
// saturated (the reading is not a force). seq counts 0..65535 and wraps; a jump to 0 without RESET is a fault.
//
// Wiring: HX711 DOUT -> pin 3, SCK -> pin 2, RATE pin high (80 SPS). Library: "HX711" by Bogdan Necula.
// Calibrate COUNTS_PER_NEWTON with a reference weight: hang m kg, read the raw average r, set r / (m * 9.81).

#include <HX711.h>
#include <avr/wdt.h>

const int PIN_DOUT = 3;
const int PIN_SCK = 2;
const float COUNTS_PER_NEWTON = 21500.0;   // replace with your cell's calibration
const long SATURATED = 8388607L;           // 24-bit full scale

HX711 amplifier;
long zero_counts = 0;
unsigned int seq = 0;
unsigned long period_us = 5000;            // 200 Hz
unsigned long next_us = 0;
long latest = 0;
long recent[16];
byte recent_next = 0;
byte recent_count = 0;
char command[16];
byte command_length = 0;

void send_line(const char *body) {
  byte sum = 0;
  for (const char *c = body; *c; ++c) sum ^= (byte)*c;
  char tail[8];
  snprintf(tail, sizeof(tail), "*%02X\r\n", sum);
  Serial.print('$');
  Serial.print(body);
  Serial.print(tail);
}

void handle_command() {
  command[command_length] = '\0';
  if (command[0] == 'T') {
    long long sum = 0;
    for (byte i = 0; i < recent_count; ++i) sum += recent[i];
    zero_counts = recent_count ? (long)(sum / recent_count) : latest;
    send_line("LC,TARE");
  } else if (command[0] == 'R') {
    long hz = atol(command + 1);
    if (hz >= 1 && hz <= 1000) period_us = 1000000UL / hz;
  }
  command_length = 0;
}

void setup() {
  wdt_disable();
  Serial.begin(115200);
  amplifier.begin(PIN_DOUT, PIN_SCK);
  send_line("LC,RESET");
  wdt_enable(WDTO_250MS);                  // a hung loop resets the board, and the host sees RESET
  next_us = micros();
}

void loop() {
  wdt_reset();
  if (amplifier.is_ready()) {
    latest = amplifier.read();
    recent[recent_next] = latest;
    recent_next = (recent_next + 1) % 16;
    if (recent_count < 16) ++recent_count;
  }
  while (Serial.available()) {
    char c = Serial.read();
    if (c == '\n' || c == '\r') {
      if (command_length) handle_command();
    } else if (command_length < sizeof(command) - 1) {
      command[command_length++] = c;
    }
  }
  if ((long)(micros() - next_us) >= 0) {
    next_us += period_us;
    bool saturated = latest >= SATURATED || latest <= -SATURATED;
    long millinewtons = (long)((latest - zero_counts) * 1000.0 / COUNTS_PER_NEWTON);
    char body[40];
    snprintf(body, sizeof(body), "LC,%u,%ld,%d", seq, millinewtons, saturated ? 1 : 0);
    send_line(body);
    seq = (seq + 1) & 0xFFFF;
  }
}
