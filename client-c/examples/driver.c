/*
 * driver.c: the C side of the cross-language scenarios (client-c/tests/languages.rs): the
 * commands and answers of examples/driver.rs, run through libseaclient's C API.
 *
 *   cc -std=c11 driver.c $(pkg-config --cflags --libs sea-client) -lm -o driver
 */
#define _POSIX_C_SOURCE 200809L
#include <sea_client.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static SeaClient *client = NULL;

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

/* Prints s as a JSON string. */
static void json_string(const char *s) {
  putchar('"');
  for (const unsigned char *p = (const unsigned char *)s; *p; ++p) {
    if (*p == '"' || *p == '\\') {
      printf("\\%c", *p);
    } else if (*p < 0x20) {
      printf("\\u%04x", *p);
    } else {
      putchar(*p);
    }
  }
  putchar('"');
}

/* One answer line for command cmd. */
static void answer(const char *cmd, SeaStatus status) {
  printf("{\"cmd\":");
  json_string(cmd);
  if (status == SEA_OK) {
    printf(",\"ok\":true,\"client_id\":%llu}\n",
           (unsigned long long)(client ? sea_client_id(client) : 0));
  } else {
    printf(",\"ok\":false,\"kind\":");
    json_string(sea_status_name((uint32_t)status));
    printf(",\"message\":");
    json_string(sea_last_error_message());
    SeaRefusal r;
    if (status == SEA_REFUSED && sea_last_refusal(&r)) {
      printf(",\"result\":");
      json_string(sea_control_result_name(r.result));
      printf(",\"owner_client_id\":%llu,\"owner_pid\":%u",
             (unsigned long long)r.owner_client_id, r.owner_pid);
    }
    printf("}\n");
  }
  fflush(stdout);
}

/* The hold/watch loop of driver.rs. */
static SeaStatus hold(uint32_t i, double force, double seconds, int watch) {
  const double end = now_s() + seconds;
  double quiet_since = now_s();
  while (now_s() < end) {
    SeaStatus s = sea_stage_force(client, i, force);
    if (s == SEA_OK) s = sea_publish(client);
    if (!watch && s != SEA_OK) return s;
    bool came = false;
    s = sea_wait_cycle(client, 100000000ull, &came);
    if (s != SEA_OK) return s;
    const SeaTelemetryFrame *frame = NULL;
    s = sea_telemetry(client, &frame);
    if (s != SEA_OK) return s;
    if (frame != NULL) {
      quiet_since = now_s();
    } else if (watch && now_s() - quiet_since > 0.5) {
      /* A new daemon run answers DaemonRestarted; a dead one times out. */
      s = sea_refresh_info(client);
      if (s != SEA_OK) return s;
      quiet_since = now_s();
    }
  }
  return SEA_OK;
}

int main(void) {
  char line[512];
  while (fgets(line, sizeof line, stdin)) {
    char *words[8] = {0};
    int n = 0;
    for (char *w = strtok(line, " \t\r\n"); w && n < 8; w = strtok(NULL, " \t\r\n")) words[n++] = w;
    if (n == 0) continue;
    const char *cmd = words[0];
    if (strcmp(cmd, "quit") == 0) break;
    double v[7] = {NAN, NAN, NAN, NAN, NAN, NAN, NAN};
    for (int k = 1; k < n && k < 7; ++k) v[k] = strtod(words[k], NULL);
    const uint64_t mask = n > 1 ? strtoull(words[1], NULL, 10) : 0;
    const uint32_t index = n > 1 ? (uint32_t)strtoul(words[1], NULL, 10) : UINT32_MAX;
    SeaStatus s;
    if (strcmp(cmd, "connect") == 0) {
      if (client) sea_client_free(client);
      client = NULL;
      s = sea_connect(n > 1 ? words[1] : "", (uint64_t)(v[2] * 1e6), &client);
    } else if (strcmp(cmd, "claim") == 0) {
      s = sea_claim(client, mask);
    } else if (strcmp(cmd, "release") == 0) {
      s = sea_release(client, mask);
    } else if (strcmp(cmd, "enable") == 0) {
      s = sea_enable(client, mask);
    } else if (strcmp(cmd, "disable") == 0) {
      s = sea_disable(client, mask);
    } else if (strcmp(cmd, "clear") == 0) {
      s = sea_clear_faults(client, mask);
    } else if (strcmp(cmd, "force") == 0) {
      s = sea_stage_force(client, index, v[2]);
    } else if (strcmp(cmd, "impedance") == 0) {
      s = sea_stage_impedance(client, index, v[2], v[3], v[4], v[5], v[6]);
    } else if (strcmp(cmd, "bounds") == 0) {
      const SeaSetpointBounds b = {v[2], INFINITY, INFINITY, -INFINITY, INFINITY, INFINITY};
      s = sea_set_setpoint_bounds(client, index, &b);
    } else if (strcmp(cmd, "publish") == 0) {
      s = sea_publish(client);
    } else if (strcmp(cmd, "hold") == 0 || strcmp(cmd, "watch") == 0) {
      s = client ? hold(index, v[2], v[3], strcmp(cmd, "watch") == 0) : sea_claim(NULL, 0);
    } else {
      fprintf(stderr, "driver: unknown command %s\n", cmd);
      return 2;
    }
    answer(cmd, s);
  }
  sea_client_free(client);
  return 0;
}
